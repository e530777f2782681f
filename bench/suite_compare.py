"""The headline ratios of re-tuned combinations beside an earlier suite's.

    .venv/bin/python bench/suite_compare.py out/suite22 --before results/suite/runs -o results/suite_levers

For every combination finished in OUT (a bench/suite.py output directory) that BEFORE (a
directory of SLUG/frontier.json, as results/suite/runs) also holds: SSF4, SSF8, SSF16 (the
speed-up against the supersampling frontier at SS_N's error, 0 where ours never reaches that
error), ours/Dorn\\* at Dorn\\*'s time (below 1: we beat Dorn's best), the lowest error of ours and
the frame time of Ours\\*, before and after (bench/suite_metrics.py defines them all). Writes
OUT_DIR/README.md, OUT_DIR/compare.json and (unless --no-runs) a copy of each new
frontier.json under OUT_DIR/runs/SLUG/; the README names both runs' commands and commits.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import suite_metrics as m  # noqa: E402


def ratios(data: dict) -> dict:
    h = m.headline(data)
    ssf = {n: (h["ssf"][n] or {}).get("value") for n in m.SPEEDUP_AT}
    ours = [r for r in data.get("ours", []) if r.get("ok") and r.get("error") is not None]
    star = m.ours_star(data)
    return {"ssf": ssf, "dorn": (h["dorn"] or {}).get("value"),
            "best_error": min((r["error"] for r in ours), default=None),
            "star_ms": None if star is None else star["frame_ms"],
            "plain_ms": data["plain"]["frame_ms"], "command": data.get("command"),
            "commit": (data.get("machine") or {}).get("commit")}


def fmt(x, spec=".2f", suffix="") -> str:
    return "miss" if x is None else f"{x:{spec}}{suffix}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="bench/suite_compare.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("out", type=Path, help="a bench/suite.py output directory (after)")
    ap.add_argument("--before", type=Path, default=Path("results/suite/runs"))
    ap.add_argument("-o", "--output", type=Path, default=Path("results/suite_levers"))
    ap.add_argument("--note", default="", help="a paragraph under the title")
    ap.add_argument("--no-runs", action="store_true",
                    help="do not copy the new frontier.json files (when the -o directory sits "
                         "beside a summary that already keeps them)")
    args = ap.parse_args(argv)
    rows = {}
    for f in sorted(args.out.glob("*/frontier.json")):
        before = args.before / f.parent.name / "frontier.json"
        if not before.is_file():
            continue
        rows[f.parent.name] = {"before": ratios(json.loads(before.read_text())),
                               "after": ratios(json.loads(f.read_text()))}
        if not args.no_runs:
            keep = args.output / "runs" / f.parent.name
            keep.mkdir(parents=True, exist_ok=True)
            (keep / "frontier.json").write_bytes(f.read_bytes())
    if not rows:
        print("bench/suite_compare.py: no combination finished in both", file=sys.stderr)
        return 2
    args.output.mkdir(parents=True, exist_ok=True)
    (args.output / "compare.json").write_text(json.dumps(rows, indent=1, sort_keys=True) + "\n")
    lines = ["# Re-tuned combinations beside the committed suite", ""]
    if args.note:
        lines += [args.note, ""]
    flags = " --no-runs" if args.no_runs else ""
    lines += [f"`python bench/suite_compare.py {args.out} --before {args.before} -o {args.output}{flags}`."
              " Each cell is before → after; SSF_N: the speed-up against the supersampling "
              "frontier at SS_N's error (miss: ours never reaches it); ours/Dorn\\*: our lowest "
              "error no slower than Dorn's lowest-error variant, over its error (below 1 wins).",
              "", "| combination | SSF4 | SSF8 | SSF16 | ours/Dorn\\* | lowest error of ours | "
              "Ours\\* ms / plain ms |", "|---|---:|---:|---:|---:|---:|---:|"]
    for name, r in rows.items():
        b, a = r["before"], r["after"]
        cells = [f"{fmt(b['ssf'][n], '.1f', 'x')} → {fmt(a['ssf'][n], '.1f', 'x')}"
                 for n in m.SPEEDUP_AT]
        cells.append(f"{fmt(b['dorn'])} → {fmt(a['dorn'])}")
        cells.append(f"{fmt(b['best_error'], '.4f')} → {fmt(a['best_error'], '.4f')}")
        cells.append(f"{fmt(b['star_ms'] and b['star_ms'] / b['plain_ms'], '.1f', 'x')} → "
                     f"{fmt(a['star_ms'] and a['star_ms'] / a['plain_ms'], '.1f', 'x')}")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += ["", "Commands:"]
    for name, r in rows.items():
        lines.append(f"- {name}: before `{r['before']['command']}` (commit "
                     f"{r['before']['commit']}); after `{r['after']['command']}` (commit "
                     f"{r['after']['commit']})")
    (args.output / "README.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {args.output / 'README.md'} ({len(rows)} combinations)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
