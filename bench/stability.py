"""The numerical-stability sweep: every op that has smoothing rules (from the registry) x every
applicable rule x a grid of hard cases (tests/rules/hardcases.py), in the interpreter (run-time
sigma and constant sigma) and in C, against the true smoothed moments by numerical
convolution.

    .venv/bin/python bench/stability.py --summary results/stability

Per (op, rule) it counts the points tried, those whose true mean / variance is finite, the
NaN or infinite results where the truth is finite (interpreter, constant-sigma interpreter
and C separately), NaN where the truth is infinite, interpreter/C disagreement beyond
rounding, means outside the op's range over the window (or variances above Popoviciu's
bound), and the accuracy distribution (|E - E_true| / scale, |sd - sd_true| / sd_true with
sd_true floored at 1e-8 of the scale). `--summary DIR` writes DIR/README.md and
DIR/summary.json (command, git commit, machine, date); hand-written notes between the
`<!-- notes -->` markers of an existing README are kept. `--json FILE` writes the raw
tallies and findings only (the baseline run of an older tree uses it; `--baseline FILE`
then adds its counts as the "before" columns).
"""
from __future__ import annotations

import argparse
import datetime as dt
import json
import math
import os
import platform
import shlex
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from shd_lang.fileio import atomic_write

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT / "tests" / "rules"), str(ROOT / "tests")]  # sweep; its cunits

import hardcases as H  # noqa: E402
import sweep as S  # noqa: E402

NOTES_BEGIN, NOTES_END = "<!-- notes -->", "<!-- /notes -->"
COUNT_KEYS = ("tried", "finite_e", "finite_v", "computed", "nan_interp", "nan_const", "nan_c",
              "nan_at_inf", "disagree", "range_bad")


def parse_args(argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="See the module docstring for what is counted.")
    ap.add_argument("--ops", help="comma-separated ops (default: every op with rules, and the "
                    "composite programs)")
    ap.add_argument("--no-c", action="store_true", help="interpreter only (no gcc)")
    ap.add_argument("--no-const", action="store_true", help="skip the constant-sigma form")
    ap.add_argument("--summary", type=Path, help="write DIR/README.md and DIR/summary.json")
    ap.add_argument("--json", type=Path, help="write the raw tallies and findings to FILE")
    ap.add_argument("--baseline", type=Path, help="a --json file of an earlier tree: its "
                    "counts become the 'before' columns")
    ap.add_argument("--cache", type=Path, default=ROOT / "out" / "stability",
                    help="where the truths are cached (default: out/stability)")
    ap.add_argument("--max-nodes", type=int, default=60000,
                    help="DAG nodes per C translation unit (default 60000)")
    return ap.parse_args(argv)


def select_sigs(ops: str | None) -> list[H.Sig]:
    sigs = H.all_sigs()
    if not ops:
        return sigs
    want = set(ops.split(","))
    unknown = want - {s.op for s in sigs}
    if unknown:
        raise SystemExit(f"stability.py: no signatures for {', '.join(sorted(unknown))}")
    return [s for s in sigs if s.op in want]


def check_registry_coverage(sigs: list[H.Sig]) -> list[str]:
    """Ops with smoothing rules (other than exact and mc, which every op has) that no
    signature tries: there must be none."""
    from shd_lang.rules import registry

    tried = {s.op for s in sigs}
    return [op for op in registry.LANGUAGE_OPS
            if op not in tried and set(registry.rules_for(op)) - {"mc"}]


def run(args) -> dict:
    sigs = select_sigs(args.ops)
    missing = check_registry_coverage(sigs) if not args.ops else []
    if missing:
        raise SystemExit(f"stability.py: ops with rules but no hard cases: {', '.join(missing)}")
    cache = S.TruthCache(args.cache)
    tallies: dict = {}
    findings: list = []
    results = []
    start = time.perf_counter()
    total = len(sigs)
    print(f"stability: {total} signatures, {sum(len(s.cases) for s in sigs)} points", flush=True)
    for k, sig in enumerate(sigs, 1):
        t0 = time.perf_counter()
        res = S.run_sig(sig, cache, with_const=not args.no_const)
        cache.save()
        results.append(res)
        if args.no_c:
            S.tally_sig(res, None, tallies, findings)
        bad = sum(int(np.sum(~np.isfinite(v))) for v in res.interp.values())
        print(f"[{k:3d}/{total}] {sig.op:12s} {sig.name:36s} {len(res.cases):5d} points x "
              f"{len(res.rules):2d} rules  {time.perf_counter() - t0:5.1f} s  "
              f"(non-finite interp values: {bad})", flush=True)
    c_seconds = 0.0
    if not args.no_c:
        batches = S.c_batches(results, args.max_nodes)
        done = set()
        for k, batch in enumerate(batches, 1):
            t0 = time.perf_counter()
            nodes = sum(len(r.dag.nodes) for r in batch)
            outs = S.run_c_batch(batch)
            for r, o in zip(batch, outs):
                S.tally_sig(r, o, tallies, findings)
                done.add(id(r))
            dt_ = time.perf_counter() - t0
            c_seconds += dt_
            print(f"[C {k}/{len(batches)}] {len(batch)} programs, {nodes} nodes: built and run "
                  f"in {dt_:.1f} s", flush=True)
        for r in results:  # signatures that could not be lowered under any rule
            if id(r) not in done:
                S.tally_sig(r, None, tallies, findings)
    wall = time.perf_counter() - start
    return {"tallies": tallies, "findings": findings, "sigs": sigs, "results": results,
            "wall": wall, "c_seconds": c_seconds}


# ---- reporting ----------------------------------------------------------------------------------
def _q(xs, q):
    return float(np.quantile(xs, q)) if xs else math.nan  # errors are finite by construction


def tally_json(t: S.Tally) -> dict:
    d = {k: getattr(t, k) for k in COUNT_KEYS}
    d["lower_error"] = t.lower_error
    d["e_bins"], d["s_bins"] = list(t.e_bins), list(t.s_bins)
    for name, xs in (("e", t.e_errs), ("s", t.s_errs)):
        d[f"{name}_median"], d[f"{name}_p90"] = _q(xs, 0.5), _q(xs, 0.9)
        d[f"{name}_max"] = float(max(xs)) if xs else math.nan
    return d


def finding_json(f: S.Finding) -> dict:
    return {"kind": f.kind, "op": f.op, "sig": f.sig, "rule": f.rule, "case": f.case,
            "got": [float(x) if isinstance(x, (float, np.floating)) else str(x) for x in f.got],
            "truth": None if f.truth is None else [float(x) for x in f.truth]}


def _json_safe(x):
    if isinstance(x, float) and not math.isfinite(x):
        return repr(x)
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_json_safe(v) for v in x]
    return x


def grouped_findings(findings) -> list[dict]:
    """One record per (kind, op, shape, rule): the count and the first example."""
    groups: dict = {}
    for f in findings:
        key = (f.kind, f.op, f.sig, f.rule)
        if key not in groups:
            groups[key] = {"count": 0, "example": finding_json(f)}
        groups[key]["count"] += 1
    return [{"kind": k[0], "op": k[1], "sig": k[2], "rule": k[3], **v} for k, v in groups.items()]


def raw_json(out: dict) -> dict:
    return {"tallies": {f"{op}|{rule}": tally_json(t) for (op, rule), t in sorted(out["tallies"].items())},
            "findings": grouped_findings(out["findings"]),
            "points_per_op": points_per_op(out["sigs"])}


def points_per_op(sigs) -> dict:
    d: dict = {}
    for s in sigs:
        e = d.setdefault(s.op, {"signatures": 0, "points": 0})
        e["signatures"] += 1
        e["points"] += len(s.cases)
    return d


def git_commit() -> str:
    """HEAD, and the files the sweep runs that differ from it (the tree is shared)."""
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True,
                              text=True, timeout=30).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "lang", "backend_c",
                                "tests/rules", "bench/stability.py"], cwd=ROOT,
                               capture_output=True, text=True, timeout=30).stdout.split("\n")
    except (OSError, subprocess.TimeoutExpired):
        return "unknown"
    files = sorted(ln[3:] for ln in dirty if ln.strip())
    return head + (f" (uncommitted changes in the tree: {', '.join(files)})" if files else "")


def machine() -> dict:
    from shd_backend_c.api import toolchain
    from shd_tuner.machine import cpu_model

    return {"platform": platform.platform(), "cpu": cpu_model(), "cores": os.cpu_count(),
            "python": platform.python_version(), "numpy": np.__version__,
            "cc": toolchain()["compiler"]}


def _fmt(x: float) -> str:
    return "—" if not math.isfinite(x) else f"{x:.1e}"


def _keep_notes(path: Path) -> str:
    if path.exists():
        text = path.read_text()
        if NOTES_BEGIN in text and NOTES_END in text:
            return text[text.index(NOTES_BEGIN): text.index(NOTES_END) + len(NOTES_END)]
    return f"{NOTES_BEGIN}\n(no notes yet)\n{NOTES_END}"


def write_summary(out: dict, args, command: str, directory: Path) -> None:
    directory.mkdir(parents=True, exist_ok=True)
    tallies = out["tallies"]
    base = {}
    if args.baseline and args.baseline.exists():
        base = json.loads(args.baseline.read_text())["tallies"]
    meta = {"command": command, "commit": git_commit(), "machine": machine(),
            "date": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
            "wall_seconds": round(out["wall"], 1), "c_seconds": round(out["c_seconds"], 1),
            "baseline": str(args.baseline) if base else None}
    raw = raw_json(out)
    summary = {**meta, "points_per_op": raw["points_per_op"], "tallies": raw["tallies"],
               "remaining_findings": raw["findings"],
               "baseline_tallies": base or None}
    atomic_write(directory / "summary.json",
                 json.dumps(_json_safe(summary), indent=1, sort_keys=True) + "\n")
    by_op: dict = {}
    for (op, rule), t in tallies.items():
        by_op.setdefault(op, {})[rule] = t
    ppo = raw["points_per_op"]
    lines = [
        "# Numerical stability of every rule and op",
        "",
        "Generated by `bench/stability.py` (hard cases: `tests/rules/hardcases.py`; machinery: "
        "`tests/rules/sweep.py`; truths: `tests/rules/quad.py`).",
        "",
        f"- command: `{command}`",
        f"- commit: {meta['commit']}",
        f"- machine: {meta['machine']['cpu']}, {meta['machine']['cores']} cores, "
        f"{meta['machine']['platform']}; Python {meta['machine']['python']}, numpy "
        f"{meta['machine']['numpy']}, {meta['machine']['cc']}",
        f"- date: {meta['date']}; wall time {meta['wall_seconds']:.0f} s "
        f"(of which C build and run {meta['c_seconds']:.0f} s)",
        "",
        _keep_notes(directory / "README.md"),
        "",
        "## Hard cases tried per op",
        "",
        "A point is one hard case (means, sigmas, uniforms) of one program shape; every point "
        "is evaluated under every rule of the op, in the interpreter with run-time sigma, in the "
        "interpreter with constant sigma (points without correlation) and in C.",
        "",
        "| op | shapes | points | rules | point x rule evaluations (each of interp, C) |",
        "|---|---|---|---|---|",
    ]
    total_pts = total_eval = 0
    for op in sorted(ppo):
        rules = by_op.get(op, {})
        ev = sum(t.tried for t in rules.values())
        total_pts += ppo[op]["points"]
        total_eval += ev
        lines.append(f"| {op} | {ppo[op]['signatures']} | {ppo[op]['points']} | {len(rules)} | {ev} |")
    lines += [f"| **all** | {sum(v['signatures'] for v in ppo.values())} | {total_pts} | | {total_eval} |", ""]
    lines += [
        "## NaN / inf where the truth is finite, per op and rule",
        "",
        "finite E / Var: points whose true mean / variance is finite (a variance counts only "
        "where the mean is finite). interp, const, C: points where that backend gave NaN or "
        "inf for a finite true mean or variance. NaN@inf: NaN where the true mean is infinite. "
        "disagree: interpreter vs C beyond rounding (rtol 1e-11, atol 1e-12; Monte Carlo "
        "1e-10 of the squared scale). range: mean outside the op's range over mean +- 8.5 sd, "
        "or variance above (range/2)^2 (1% of the range allowed: the range is taken at the quadrature nodes)." + (" before: the same counts on the baseline tree "
        "(interp / const / C)." if base else ""),
        "",
        "| op | rule | tried | finite E | finite Var | interp | const | C | NaN@inf | disagree | range |"
        + (" before (interp/const/C) |" if base else ""),
        "|---|---|---|---|---|---|---|---|---|---|---|" + ("---|" if base else ""),
    ]
    for op in sorted(by_op):
        for rule in sorted(by_op[op]):
            t = by_op[op][rule]
            row = (f"| {op} | {rule} | {t.tried} | {t.finite_e} | {t.finite_v} | {t.nan_interp} | "
                   f"{t.nan_const} | {t.nan_c} | {t.nan_at_inf} | {t.disagree} | {t.range_bad} |")
            if base:
                b = base.get(f"{op}|{rule}")
                row += (f" {b['nan_interp']}/{b['nan_const']}/{b['nan_c']} |" if b else " — |")
            if t.lower_error:
                row += f" lowering error: {t.lower_error}"
            lines.append(row)
    tot = {k: sum(getattr(t, k) for t in tallies.values()) for k in COUNT_KEYS}
    lines += ["", f"Totals: {tot['tried']} point x rule evaluations, NaN/inf where finite: "
              f"interp {tot['nan_interp']}, const {tot['nan_const']}, C {tot['nan_c']}; "
              f"NaN where infinite {tot['nan_at_inf']}; disagreements {tot['disagree']}; "
              f"out of range {tot['range_bad']}."]
    if base:
        bt = {k: sum(v[k] for v in base.values()) for k in COUNT_KEYS}
        lines.append(f"Baseline totals: {bt['tried']} evaluations, NaN/inf where finite: interp "
                     f"{bt['nan_interp']}, const {bt['nan_const']}, C {bt['nan_c']}; NaN where "
                     f"infinite {bt['nan_at_inf']}; disagreements {bt['disagree']}.")
    lines += [
        "",
        "## Accuracy",
        "",
        "Over the points with a computed, finite truth where the rule's result is finite. E: "
        "|E - E_true| / max(|E_true|, sqrt(E2_true)); sd: |sd - sd_true| / max(sd_true, 1e-8 "
        "scale) (only where mean +- sigma z is resolved in long double). Bins: "
        + ", ".join(S.BIN_NAMES) + ".",
        "",
        "| op | rule | points | E median | E p90 | E max | E bins | sd median | sd p90 | sd max | sd bins |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for op in sorted(by_op):
        for rule in sorted(by_op[op]):
            t = by_op[op][rule]
            if not t.computed:
                continue
            lines.append(
                f"| {op} | {rule} | {t.computed} | {_fmt(_q(t.e_errs, .5))} | {_fmt(_q(t.e_errs, .9))} | "
                f"{_fmt(max(t.e_errs) if t.e_errs else math.nan)} | {'/'.join(map(str, t.e_bins))} | "
                f"{_fmt(_q(t.s_errs, .5))} | {_fmt(_q(t.s_errs, .9))} | "
                f"{_fmt(max(t.s_errs) if t.s_errs else math.nan)} | {'/'.join(map(str, t.s_bins))} |")
    rest = [f for f in out["findings"] if f.kind != "disagree"]
    dis = [f for f in out["findings"] if f.kind == "disagree"]
    lines += ["", "## Remaining findings", ""]
    if not rest:
        lines.append("No NaN or infinity where the truth is finite, and no NaN where it is infinite.")
    else:
        seen = set()
        for f in rest:
            key = (f.kind, f.sig, f.rule)
            if key in seen:
                continue
            seen.add(key)
            n = sum(1 for g in rest if (g.kind, g.sig, g.rule) == key)
            lines.append(f"- {n} x {f.line()}")
    if dis:
        lines += ["", f"Interpreter/C disagreements ({len(dis)}):", ""]
        seen = set()
        for f in dis:
            key = (f.sig, f.rule)
            if key in seen:
                continue
            seen.add(key)
            n = sum(1 for g in dis if (g.sig, g.rule) == key)
            lines.append(f"- {n} x {f.line()}")
    atomic_write(directory / "README.md", "\n".join(lines) + "\n")


def print_totals(out: dict) -> None:
    tallies = out["tallies"]
    tot = {k: sum(getattr(t, k) for t in tallies.values()) for k in COUNT_KEYS}
    print(f"stability: {tot['tried']} point x rule evaluations in {out['wall']:.0f} s; NaN/inf "
          f"where finite: interp {tot['nan_interp']}, const {tot['nan_const']}, C {tot['nan_c']}; "
          f"NaN where infinite {tot['nan_at_inf']}; interp/C disagreements {tot['disagree']}")
    worst = sorted(((t.nan_interp + t.nan_const + t.nan_c, op, rule) for (op, rule), t in tallies.items()),
                   reverse=True)[:10]
    for n, op, rule in worst:
        if n:
            print(f"  {op} [{rule}]: {n}")


def main(argv=None) -> int:
    args = parse_args(argv)
    command = "python bench/stability.py " + " ".join(shlex.quote(a) for a in (argv or sys.argv[1:]))
    out = run(args)
    print_totals(out)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(args.json,
                     json.dumps(_json_safe(raw_json(out)), indent=1, sort_keys=True) + "\n")
    if args.summary:
        write_summary(out, args, command, args.summary)
        print(f"wrote {args.summary / 'README.md'} and {args.summary / 'summary.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
