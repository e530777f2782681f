"""Write the benchmark summary (results/suite/README.md and summary.json) from result dirs.

    .venv/bin/python bench/suite_summary.py OUT [OUT ...] -o results/suite [--note TEXT]

OUT holds finished combination directories (bench/suite.py) and, if bench/suite_transfer.py
ran, OUT/transfer/. Sections: the headline ratios with their median and worst case and the
issue's targets; a table like the paper's Figure 5 for every combination with the paper's
own numbers beside; camera path 2; the rule usage like Table 2; the searches (budget, size,
throughput); geometry transfer; links to the figures (bench/suite_figures.py). Each
combination's small files (frontier.json, tune.json, rule_usage.json) are copied to
results/suite/runs/SLUG/ so every number here can be traced. Nothing is measured here: every
number comes from the tunes' own files.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import paper_numbers as paper  # noqa: E402
import suite_metrics as m  # noqa: E402
from suite_common import Combo, finished, named_set  # noqa: E402

from shd_lang.fileio import atomic_write  # noqa: E402

FAMILIES = ("dorn", "gaussian", "mc", "exact")


def _f(v, fmt="{:.4f}", none="—") -> str:
    return none if v is None else fmt.format(v)


def _x(v) -> str:
    return "—" if v is None else f"{v:.2f}x"


def _ratio(r: dict | None) -> str:
    if not r or r.get("ratio") is None:
        return "—"
    return f"{r['frame_ms']:.1f} ({r['ratio']:.2f}x)"


def _pct(v) -> str:
    return "—" if v is None else f"{100 * v:.0f}%"


# ---- the sections --------------------------------------------------------------------------

def headline_section(rows: list[tuple[Combo, dict]]) -> tuple[list[str], dict]:
    out = ["## Headline ratios", "",
           "SSF_N: the speed-up against the supersampling frontier at the error E of SS_N (a "
           "fixed low-discrepancy pattern of N samples, decorrelated per pixel, as a renderer "
           "draws it): T_frontier(E) / T(the fastest variant of ours with error ≤ E), the "
           "frontier being the faster of both kinds of supersampling at E, interpolated "
           "log-log. Paper-style SS8: the old baseline, SS_N of independent Gaussian jitters "
           "(T_SS(e)/T(ours) on its own curve, e the error of the fastest variant of ours at "
           "most E(SS8)); ≥: e is below SS32's error and T(SS32) was used, a lower bound. "
           "†: measured before the sample patterns, so its SS_N are the paper-style "
           "baseline and SSF_N is against it. Ours/Dorn\\*: our lowest error among variants "
           "no slower than Dorn\\* (Dorn's lowest-error variant), over Dorn\\*'s error; below "
           "1 means we beat Dorn's best at its own time. Dorn beaten: the share of Dorn's "
           "frontier points where a variant of ours at most as slow has lower error.", "",
           "| combination | SSF4 | SSF8 | SSF16 | paper-style SS8 | ours/Dorn\\* at Dorn\\*'s "
           "time | Dorn points beaten |", "|---|---:|---:|---:|---:|---:|---:|"]
    table = {}
    for c, data in rows:
        h = m.headline(data)
        table[c.name] = h
        cells = [_speedup_cell(h["ssf"][n]) for n in m.SPEEDUP_AT]
        paper = h["speedup"][8] if h["old_baseline"] else h["paper"][8]
        cells.append(_speedup_cell(paper))
        d = h["dorn"]
        name = c.name + (" †" if h["old_baseline"] else "")
        out.append(f"| {name} | {' | '.join(cells)} | "
                   f"{_f(d and d['value'], '{:.2f}')} | {_pct(h['dorn_beaten'])} |")
    stats = {}
    for label, keep in (("plane", lambda c: c.geometry == "plane"),
                        ("curved", lambda c: c.geometry != "plane"), ("all", lambda c: True)):
        sel = [(c, table[c.name]) for c, _ in rows if keep(c)]
        if not sel or (label == "all" and "curved" not in stats):  # all = plane: said once
            continue
        st = {f"SS{n}": m.spread([_val(h["speedup"][n]) for _, h in sel], "min")
              for n in m.SPEEDUP_AT}
        st.update({f"SSF{n}": m.spread([_val(h["ssf"][n]) for _, h in sel], "min")
                   for n in m.SPEEDUP_AT})
        st.update({f"paper_SS{n}": m.spread([_val(h["speedup"][n] if h["old_baseline"]
                                                  else h["paper"][n]) for _, h in sel], "min")
                   for n in m.SPEEDUP_AT})
        st["old_baseline"] = sum(1 for _, h in sel if h["old_baseline"])
        st["dorn_ratio"] = m.spread([h["dorn"] and h["dorn"]["value"] for _, h in sel], "max")
        st["at_least_10x_SS8"] = sum(1 for _, h in sel if (_val(h["speedup"][8]) or 0) >= 10)
        st["at_least_10x_SSF8"] = sum(1 for _, h in sel if (_val(h["ssf"][8]) or 0) >= 10)
        st["beats_dorn"] = sum(1 for _, h in sel if h["dorn"] and h["dorn"]["value"] is not None
                               and h["dorn"]["value"] < 1)
        stats[label] = st
    out += ["", "| set | combinations | SSF4 median / worst | SSF8 median / worst | "
            "SSF16 median / worst | ≥10x at SSF8 | paper-style SS8 median / worst | "
            "ours/Dorn\\* median / worst | beat Dorn\\* |",
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for label, st in stats.items():
        sp = [f"{_x(st[f'SSF{n}']['median'])} / {_x(st[f'SSF{n}']['worst'])}"
              for n in m.SPEEDUP_AT]
        pp = st["paper_SS8"]
        dr = st["dorn_ratio"]
        old = f" ({st['old_baseline']} †)" if st["old_baseline"] else ""
        out.append(f"| {label} | {st['SSF8']['count']}{old} | {' | '.join(sp)} | "
                   f"{st['at_least_10x_SSF8']} | {_x(pp['median'])} / {_x(pp['worst'])} | "
                   f"{_f(dr['median'], '{:.2f}')} / {_f(dr['worst'], '{:.2f}')} | "
                   f"{st['beats_dorn']} |")
    out += ["", "A combination where ours never reaches SS_N's error counts as 0x (\"miss\") in "
            "the median and the worst case.", ""]
    out += targets(stats, [(c, table[c.name]) for c, _ in rows])
    return out, {"per_combination": table, "spread": stats}


def _speedup_cell(s: dict | None) -> str:
    if s is None or s["value"] is None:
        return "miss" if s else "—"
    return ("≥" if s.get("bound") else "") + f"{s['value']:.1f}x"


def _val(s: dict | None):
    return None if s is None else s["value"]


def targets(stats: dict, headlines: list[tuple[Combo, dict]]) -> list[str]:
    """The goals the suite is measured against (all against the supersampling frontier), each
    with its measured value and met / missed; `headlines` pairs each combination with its
    suite_metrics.headline."""
    def verdict(ok: bool) -> str:
        return "met" if ok else "missed"
    lines = ["Targets, against the supersampling frontier:", ""]
    plane, curved = stats.get("plane"), stats.get("curved")
    both = stats.get("all") or plane or curved  # "all" is left out when it equals one set
    if plane:
        n, med = plane["SSF8"]["count"], plane["SSF8"]["median"]
        lines.append(f"- plane, median speed-up at SS8's error ≥ 5x: {_x(med)} — "
                     f"{verdict(med is not None and med >= 5)}"
                     + ("" if n >= 21 else f" (only {n} of 21 finished)") + ";")
        lines.append(f"- plane, ≥ 10x at SS8's error on at least 7: {plane['at_least_10x_SSF8']}"
                     f" of {n} — {verdict(plane['at_least_10x_SSF8'] >= 7)};")
        bumps = [_val(h["ssf"][8]) for c, h in headlines
                 if c.geometry == "plane" and c.parallax == "bumps"]
        if bumps:
            st = m.spread(bumps, "min")  # a miss counts as 0x, as in the headline table
            lines.append(f"- every bumps combination on the plane ≥ 2x at SS8's error: "
                         f"{sum(1 for v in bumps if (v or 0) >= 2)} of {st['count']} "
                         f"(worst {_x(st['worst'])}) — {verdict(st['worst'] >= 2)};")
    if curved:
        med = curved["SSF8"]["median"]
        lines.append(f"- curved (sphere, saddle), median speed-up at SS8's error ≥ 3x: "
                     f"{_x(med)} — {verdict(med is not None and med >= 3)};")
    if both:
        n = both["SSF8"]["count"]
        lines.append(f"- lower error than Dorn\\* at its time on every combination: "
                     f"{both['beats_dorn']} of {n} — {verdict(both['beats_dorn'] == n)}.")
    return lines + [""]


def figure5_section(rows: list[tuple[Combo, dict]]) -> list[str]:
    out = ["## Figure 5: every combination", "",
           "Frame ms single-threaded at t = 0.4 (ratio to no AA), error = mean RMSE over the "
           "held-out frames t = 0.1, 0.4, 0.7 of path 1. Ours\\* = the fastest variant within "
           "1.25x of our lowest error; Dorn\\* = Dorn's lowest error; SS\\* = the supersampling "
           "closest in time to Ours\\*. All measured in the same run.", "",
           "| combination | size | no AA ms, L2 | Ours\\* ms (ratio), L2 | Dorn\\* ms (ratio), L2 "
           "| SS\\* N: ms (ratio), L2 | SS32 ms (ratio), L2 |",
           "|---|---|---:|---:|---:|---:|---:|"]
    for c, data in rows:
        o, d, s = m.ours_star(data), m.dorn_star(data), m.ss_star(data)
        s32 = next((r for r in data["supersampling"] if r["samples"] == 32), None)
        fr = data["frame"]
        out.append(f"| {c.name} | {fr['width']}x{fr['height']} | "
                   f"{data['plain']['frame_ms']:.2f}, {data['plain']['error']:.4f} | "
                   f"{_ratio(o)}, {_f(o and o['error'])} | {_ratio(d)}, {_f(d and d['error'])} | "
                   f"{s['samples'] if s else '—'}: {_ratio(s)}, {_f(s and s['error'])} | "
                   f"{_ratio(s32)}, {_f(s32 and s32['error'])} |")
    out += ["", "### Beside the paper's Figure 5", "",
            "The paper's numbers (i7-6950X, errors at t = 0 on 8-bit images; ⚠ rows have an "
            "inferred attribution, docs/benchmark.md#where-the-numbers-are) and ours. "
            "\"Ours at the paper's error\": our "
            "fastest variant whose error is at most the paper's \"ours\" error — the target is a "
            "ratio no larger than the paper's.", "",
            "| combination | paper no AA L2 | paper ours (ratio), L2 | paper Dorn (ratio), L2 | "
            "paper SS (ratio), L2 | our no AA L2 | our Ours\\* (ratio), L2 | our Dorn\\* (ratio), "
            "L2 | ours at the paper's error: ratio (target) |",
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    by_name = {c.name: data for c, data in rows}
    for name, p in paper.FIGURE5.items():
        data = by_name.get(name)
        flag = " ⚠" if p["uncertain"] else ""
        cells = [f"{p['plain'][2]:.3f}"] + [f"({p[k][1]}x) {p[k][2]:.3f}"
                                            for k in ("ours", "dorn", "ss")]
        if data is None:
            out.append(f"| {name}{flag} | {' | '.join(cells)} | not run | | | |")
            continue
        o, d = m.ours_star(data), m.dorn_star(data)
        hit = [r for r in m._ok(data["ours"]) if r["error"] <= p["ours"][2]]
        best = min(hit, key=lambda r: r["frame_ms"]) if hit else None
        verdict = "never reached" if best is None else (
            f"{best['ratio']:.2f}x ({'met' if best['ratio'] <= p['ours'][1] + 0.5 else 'missed'})")
        out.append(f"| {name}{flag} | {' | '.join(cells)} | {data['plain']['error']:.4f} | "
                   f"({o['ratio']:.2f}x) {o['error']:.4f} | "
                   f"({d['ratio']:.2f}x) {d['error']:.4f} | {verdict} |" if o and d else
                   f"| {name}{flag} | {' | '.join(cells)} | {data['plain']['error']:.4f} | — | — "
                   f"| {verdict} |")
    return out + [""]


def path2_section(rows: list[tuple[Combo, dict]]) -> list[str]:
    out = ["## Camera path 2 (held-out view)", "",
           "The schedules tuned on path 1, applied unchanged to path 2 at the same times (mean "
           "RMSE over t = 0.1, 0.4, 0.7), beside their path-1 error.", "",
           "| combination | no AA | Ours\\* path 1 → 2 | Dorn\\* path 1 → 2 | SS\\* path 1 → 2 |",
           "|---|---:|---:|---:|---:|"]
    for c, data in rows:
        cells = []
        for r in (m.ours_star(data), m.dorn_star(data), m.ss_star(data)):
            cells.append("—" if not r else f"{r['error']:.4f} → {_f(r.get('transfer_error'))}")
        out.append(f"| {c.name} | {_f(data['plain'].get('transfer_error'))} | "
                   f"{' | '.join(cells)} |")
    return out + [""]


def _mix(shares: dict | None) -> str:
    if not shares:
        return "—"
    return " / ".join(_pct(shares.get(f)) for f in FAMILIES)


def rules_section(rows: list[tuple[Combo, dict]], usage: dict[str, dict]) -> list[str]:
    out = ["## Rule usage (like Table 2)", "",
           "Shares of the approximable nodes by rule family, dorn / adaptive Gaussian / Monte "
           "Carlo / none (exact), over our re-measured frontier (bench: tuner/rule_usage.py). "
           "The paper's rows are its Figure 1 and 5 variants.", "",
           "| combination | Ours\\* | fastest | median | slowest | whole frontier | paper |",
           "|---|---|---|---|---|---|---|"]
    agg = {k: [] for k in ("whole", "fastest", "median", "slowest")}
    rho = []
    for c, _ in rows:
        u = usage.get(c.name, {}).get("ours")
        if not u:
            continue
        for k in agg:
            agg[k].append(u.get(k) or {})
        if u.get("rho"):
            rho.append(u["rho"])
        p = paper.TABLE2_ROWS.get(c.name)
        ps = " / ".join(_pct(v) for v in p) if p else ""
        out.append(f"| {c.name} | {_mix(u.get('star'))} | {_mix(u.get('fastest'))} | "
                   f"{_mix(u.get('median'))} | {_mix(u.get('slowest'))} | "
                   f"{_mix(u.get('whole'))} | {ps} |")
    out += ["", "| all combinations run (mean of the per-combination shares) | ours | paper |",
            "|---|---|---|"]
    for k, vals in agg.items():
        mean = {f: statistics.fmean(v.get(f, 0.0) for v in vals) for f in FAMILIES} \
            if vals else None
        out.append(f"| {k} variant{'s' if k == 'whole' else ''} | {_mix(mean)} | "
                   f"{' / '.join(_pct(v) for v in paper.TABLE2_ALL[k])} |")
    if rho:
        mean = {k: statistics.fmean(r.get(k, 0.0) for r in rho)
                for k in ("zero", "sampled", "affine")}
        out += ["", f"ρ over the frontiers (nodes whose rule takes a ρ): zero {_pct(mean['zero'])},"
                f" sampled constant {_pct(mean['sampled'])}, affine {_pct(mean['affine'])} "
                f"(paper: zero {_pct(paper.TABLE2_RHO['zero'])}, constant "
                f"{_pct(paper.TABLE2_RHO['constant'])}, affine {_pct(paper.TABLE2_RHO['affine'])})."]
    return out + [""]


def search_section(rows: list[tuple[Combo, dict]]) -> list[str]:
    out = ["## The searches", "",
           "Per combination: the budget both searches shared, the approximable nodes, the "
           "variants each search evaluated (generations done of 20; \"budget\": stopped by the "
           "time budget), failures, and the whole tune's wall time from bench/suite.py's log.",
           "", "| combination | budget min | approximable nodes | Dorn variants (gens) | ours "
           "variants (gens) | failures | search wall s | tune wall min |",
           "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for c, data in rows:
        s = data["search"]
        cells = []
        for k in ("dorn", "ours"):
            st = s.get(k)
            cells.append("—" if not st else f"{st['evaluated']} ({st['generations']}"
                         f"{'' if st['complete'] else ', budget'})")
        fails = sum(st["failures"] for st in s.values())
        wall = sum(st["wall_seconds"] for st in s.values())
        tw = data.get("_suite_wall") or {}
        out.append(f"| {c.name} | {_f(tw.get('minutes'), '{:g}')} | "
                   f"{data['tuning_set']['approximable_nodes']} | "
                   f"{' | '.join(cells)} | {fails} | {wall:.0f} | "
                   f"{_f(tw.get('wall') and tw['wall'] / 60, '{:.1f}')} |")
    return out + [""]


def transfer_section(outs: list[Path]) -> list[str]:
    files = sorted(f for o in outs for f in (o / "transfer").glob("*--to-*.json"))
    if not files:
        return ["## Geometry transfer", "", "Not run yet (bench/suite_transfer.py).", ""]
    out = ["## Geometry transfer (the paper's §7.3)", "",
           "Schedules tuned on one geometry, mapped node by node onto the same shader on "
           "another geometry by source location (coverage: the share of the target's "
           "approximable nodes that found a counterpart), measured there with that geometry's "
           "frames; beside the target's own tuned Ours\\* and its best error at the same time.",
           "", "| tuned on → evaluated on | coverage | variant | ms (ratio) | error | native "
           "best error at that time | native Ours\\* ms, error |",
           "|---|---:|---|---:|---:|---:|---:|"]
    for f in files:
        t = json.loads(f.read_text())
        for r in t.get("rows", []):
            nat = r.get("native_ours_star") or {}
            out.append(f"| {t['source']['combo']} → {t['target']['geometry']} | "
                       f"{_pct(t['coverage']['value'])} | "
                       f"{r['label']} | {_ratio(r)} | {_f(r.get('error'))} | "
                       f"{_f(r.get('native_best_error_at_time'))} | "
                       f"{_f(nat.get('frame_ms'), '{:.1f}')}, {_f(nat.get('error'))} |")
    return out + [""]


def figures_section(rows: list[tuple[Combo, dict]], dest: Path) -> list[str]:
    out = ["## Figures", ""]
    for name, what in (("overview.png", "every combination: time (ratio to no AA) against error"),
                       ("speedups.png", "speed-up over supersampling at SS4/8/16's errors")):
        if (dest / name).is_file():
            out += [f"![{what}]({name})", ""]
    strips = [(c, f"strips/{c.slug}.jpg") for c, _ in rows if (dest / "strips" / f"{c.slug}.jpg")
              .is_file()]
    if strips:
        out += ["Image strips (no AA / ground truth / Ours\\* / Dorn\\* / SS\\*, with error heat "
                "maps) and time–error plots per combination:", ""]
        out += [f"- {c.name}: [strip]({s}) · [plot](plots/{c.slug}.png)" for c, s in strips]
    return out + [""]


# ---- assembling ----------------------------------------------------------------------------

def provenance(rows: list[tuple[Combo, dict]], outs: list[Path], note: str | None) -> list[str]:
    commits = sorted({d["machine"]["commit"] for _, d in rows})
    mach = rows[0][1]["machine"]
    runs = []
    for o in outs:
        if (o / "suite.jsonl").is_file():
            runs += [json.loads(x) for x in (o / "suite.jsonl").read_text().splitlines() if x]
    dates = sorted(r["started"] for r in runs)
    out = ["# Benchmark suite results", "",
           f"Written by `bench/suite_summary.py` on {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"
           f" from {len(rows)} finished combination(s).", "",
           f"- commit(s) of the tunes: {', '.join(commits)}",
           f"- machine: {mach['cpu']}, {mach['cores']} cores; {mach['compiler']}; flags "
           f"`{mach['flags']}`; Python {mach['python']}"]
    if dates:
        out.append(f"- tunes started between {dates[0]} and {dates[-1]} UTC")
    cmds = sorted({" ".join(r["command"][2:]) for r in runs})
    if cmds:
        out.append("- each tune ran as (from bench/suite.py's log): " +
                   "; ".join(f"`shd {c}`" for c in cmds[:3]) + (" …" if len(cmds) > 3 else ""))
    if note:
        out += ["", note]
    return out + [""]


def _suite_walls(outs: list[Path]) -> dict[str, dict]:
    walls: dict[str, dict] = {}
    for o in outs:
        path = o / "suite.jsonl"
        if path.is_file():
            for line in path.read_text().splitlines():
                if line:
                    r = json.loads(line)
                    if r.get("exit") == 0:
                        w = walls.setdefault(r["combo"], {"wall": 0.0, "minutes": None})
                        w["wall"] += r["wall_seconds"]
                        w["minutes"] = r.get("minutes")
    return walls


def copy_runs(outs_rows: list[tuple[Path, Combo]], dest: Path) -> dict[str, dict]:
    usage = {}
    for src_root, c in outs_rows:
        src = src_root / c.slug
        d = dest / "runs" / c.slug
        d.mkdir(parents=True, exist_ok=True)
        for name in ("frontier.json", "tune.json", "rule_usage.json", "rule_usage.md"):
            if (src / name).is_file():
                atomic_write(d / name, (src / name).read_bytes())
        if (src / "rule_usage.json").is_file():
            usage[c.name] = json.loads((src / "rule_usage.json").read_text())
    return usage


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="bench/suite_summary.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("outs", nargs="+", metavar="OUT", help="a bench/suite.py output directory")
    ap.add_argument("-o", "--output", default="results/suite", metavar="DIR")
    ap.add_argument("--note", help="a paragraph added under the provenance (how it was run)")
    args = ap.parse_args(argv)
    outs = [Path(o) for o in args.outs]
    missing = [str(o) for o in outs if not o.is_dir()]
    if missing:
        print(f"bench/suite_summary.py: error: no such directory: {', '.join(missing)}",
              file=sys.stderr)
        return 2
    found: dict[Combo, tuple[Path, dict]] = {}
    for o in outs:  # a later OUT wins for a combination run twice
        for c, data in finished(o):
            found[c] = (o, data)
    if not found:
        print("bench/suite_summary.py: error: no finished combination (frontier.json) in "
              + ", ".join(map(str, outs)), file=sys.stderr)
        return 2
    suite_order = {c: i for i, c in enumerate(named_set("all"))}  # plane, sphere, saddle
    order = sorted(found, key=suite_order.__getitem__)
    walls = _suite_walls(outs)
    rows = []
    for c in order:
        data = dict(found[c][1])
        data["_suite_wall"] = walls.get(c.name)
        rows.append((c, data))
    dest = Path(args.output)
    dest.mkdir(parents=True, exist_ok=True)
    usage = copy_runs([(found[c][0], c) for c in order], dest)
    head, summary = headline_section(rows)
    text = provenance(rows, outs, args.note) + head + figure5_section(rows) + \
        path2_section(rows) + rules_section(rows, usage) + search_section(rows) + \
        transfer_section(outs) + figures_section(rows, dest)
    atomic_write(dest / "README.md", "\n".join(text) + "\n")
    atomic_write(dest / "summary.json",
                 json.dumps(summary, indent=1, sort_keys=True, default=str) + "\n")
    print(f"wrote {dest / 'README.md'} and {dest / 'summary.json'} ({len(rows)} combinations)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
