"""Summarise `shd tune` result directories as one markdown file (and copy their plots).

    .venv/bin/python bench/tune_summary.py DIR [DIR ...] -o results/tune_plane.md

For each directory: the command, commit and machine from its frontier.json; the search
statistics (variants, unique C programs, failures, wall time, variants per minute); the
plain shader, supersampling, our frontier and the Dorn frontier as re-measured on full
frames (frame time single-threaded, ratio to plain, mean error over the held-out times,
transfer error on path 2); and the headline rows (Ours*, Dorn*, SS*, matched-error
speed-ups). Numbers are printed as measured; nothing is computed that the tune did not store.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from shd_lang.fileio import atomic_write


def _f(v, fmt="{:.4f}") -> str:
    return "—" if v is None else fmt.format(v)


def _ratio(v) -> str:
    return "—" if v is None else f"{v:.2f} ({round(v)}x)"


def section(d: Path, plots: Path | None) -> list[str]:
    data = json.loads((d / "frontier.json").read_text())
    name = Path(data["shader"]).stem
    scene = data["scene"]
    m = data["machine"]
    fr = data["frame"]
    out = [f"## {name} on {scene['geometry']}/{scene['parallax']}", "",
           f"- command: `{data.get('command', '')}`",
           f"- commit {m['commit']}; {m['cpu']}, {m['cores']} cores; {m['compiler']}; "
           f"flags `{m['flags']}`; Python {m['python']}",
           f"- frames {fr['width']}x{fr['height']}, held-out times {fr['times']} on path 1 "
           f"(path 2: transfer), frame time at t = {fr['time_frame']}, ground truth "
           f"{fr['truth_samples']} samples; tuning set {data['tuning_set']['points']} points, "
           f"{data['tuning_set']['approximable_nodes']} approximable nodes", ""]
    out += ["| search | variants | unique C | failures | generations | wall s | variants/min |",
            "|---|---|---|---|---|---|---|"]
    for k, s in data["search"].items():
        out.append(f"| {k} | {s['evaluated']} | {s['unique']} | {s['failures']} | "
                   f"{s['generations']}{'' if s['complete'] else ' (budget)'} | "
                   f"{s['wall_seconds']:.0f} | {_f(s['per_minute'], '{:.0f}')} |")
    h = data["headline"]
    star = {("ours", h["ours_star"]), ("dorn", h["dorn_star"])}
    out += ["", "| variant | frame ms (1 thread) | ratio to plain | "
            f"ms ({data['threads']} threads) | mean error | transfer error | rules e/d/g/mc |",
            "|---|---|---|---|---|---|---|"]
    rows = [("plain", data["plain"], None), *[(r["label"], r, None) for r in data["supersampling"]]]
    rows += [(r["label"] + (" **\\***" if (k, r["id"]) in star else ""), r, r.get("genes"))
             for k in ("ours", "dorn") for r in data[k]]
    for label, r, genes in rows:
        mix = "/".join(str(genes[f]) for f in ("exact", "dorn", "gaussian", "mc")) if genes else ""
        if label == f"SS{h['ss_star']}":
            label += " **\\***"
        out.append(f"| {label} | {_f(r['frame_ms'], '{:.2f}')} | {_ratio(r['ratio'])} | "
                   f"{_f(r['frame_ms_threads'], '{:.2f}')} | {_f(r['error'])} | "
                   f"{_f(r['transfer_error'])} | {mix} |")
    sp = ", ".join(f"SS{n}: {_f(v, '{:.2f}x')}"
                   for n, v in sorted(h["speedups"].items(), key=lambda kv: int(kv[0])))
    out += ["", f"Matched-error speed-up over supersampling (T(SS_N) / T(fastest of ours with "
            f"error ≤ E(SS_N))): {sp}.", ""]
    if plots is not None:
        target = plots / f"{name}_{scene['geometry']}_{scene['parallax']}_time_error.png"
        atomic_write(target, (d / "time_error.png").read_bytes())
        out += [f"![time vs error]({target.name})", ""]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", nargs="+", type=Path)
    ap.add_argument("-o", "--output", type=Path, required=True)
    ap.add_argument("--note", action="append", default=[],
                    help="a paragraph to put under the title (how the tunes were run)")
    args = ap.parse_args()
    lines = ["# shd tune results", "",
             f"Written by `bench/tune_summary.py` from {len(args.dirs)} result directories; "
             "each section says how it was produced. Errors are RMSE in display units "
             "against the ground truth, averaged over the held-out frames; \\* marks Ours\\* "
             "(fastest within 1.25x of our lowest error), Dorn\\* (Dorn's lowest error) and "
             "SS\\* (supersampling closest in time to Ours\\*).", ""]
    for para in args.note:
        lines += [para, ""]
    for d in args.dirs:
        if not (d / "frontier.json").is_file():
            sys.exit(f"{d}: no frontier.json (not a finished shd tune directory)")
        lines += section(d, args.output.parent)
    atomic_write(args.output, "\n".join(lines) + "\n")
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
