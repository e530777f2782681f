"""Does a tune's re-measured frame time agree with standalone `shd render` of the same variant?

    .venv/bin/python bench/timing_agreement.py out/suite19/*-plane-none -o results/timing_agreement

For each result directory: the plain shader, SS8, SS* and Ours* of its frontier.json, each
rendered by `shd render` (a separate process, as a user runs it: one run after a warm-up,
single thread) on the tune's timed frame, `--repeats` times in rounds (A B C D A B C D ...);
the median of those against frontier.json's frame_ms (the median of the tune's interleaved
rounds). Writes OUT/README.md (a table, the command, the commit and machine) and
OUT/agreement.json. Run it on an otherwise idle machine: it measures time.
"""
from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from shd_tuner.machine import machine

SHD = [sys.executable, "-m", "shd_cli"]
TIME = re.compile(r" in ([0-9.]+) ms \(c, 1 thread\)")


def rows_of(d: Path) -> tuple[dict, list[tuple[str, dict, list[str]]]]:
    data = json.loads((d / "frontier.json").read_text())
    h = data["headline"]
    out = [("plain", data["plain"], [])]
    ss = {r["samples"]: r for r in data["supersampling"]}
    for n in dict.fromkeys([8, h.get("ss_star")]):
        if n in ss and ss[n]["ok"]:
            out.append((f"SS{n}", ss[n], ["--supersample", str(n)]))
    star = next((r for r in data["ours"] if r["id"] == h.get("ours_star")), None)
    if star is not None:
        out.append((f"Ours* ({star['label']})", star, ["--schedule", str(d / star["schedule"])]))
    return data, out


def render_ms(data: dict, args: list[str], png: Path) -> float:
    f = data["frame"]
    cmd = [*SHD, "render", data["shader"], "--scene", data["scene"]["geometry"],
           "--parallax", data["scene"]["parallax"], "--size", f"{f['width']}x{f['height']}",
           "--time", str(f["time_frame"]), "--camera-path", str(f["paths"][0]), *args,
           "-o", str(png)]
    r = subprocess.run(cmd, capture_output=True, text=True, check=True)
    m = TIME.search(r.stdout)
    if not m:
        raise SystemExit(f"no time in the output of {' '.join(cmd)}:\n{r.stdout}{r.stderr}")
    return float(m.group(1))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("dirs", nargs="+", type=Path, help="shd tune result directories")
    p.add_argument("-o", "--output", type=Path, default=Path("results/timing_agreement"))
    p.add_argument("--repeats", type=int, default=5, help="rounds of shd render (default 5)")
    a = p.parse_args(argv)
    a.output.mkdir(parents=True, exist_ok=True)
    png = a.output / "scratch.png"
    jobs = []
    for d in a.dirs:
        data, rows = rows_of(d)
        jobs += [(d, data, name, row, args) for name, row, args in rows]
    for _, data, _, _, args in jobs:  # builds every library once, untimed
        render_ms(data, args, png)
    runs = {k: [] for k in range(len(jobs))}
    for r in range(a.repeats):
        for k, (_, data, _, _, args) in enumerate(jobs):
            runs[k].append(render_ms(data, args, png))
        print(f"round {r + 1}/{a.repeats} done", file=sys.stderr, flush=True)
    png.unlink(missing_ok=True)
    table, records = [], []
    for k, (d, data, name, row, _) in enumerate(jobs):
        med = float(np.median(runs[k]))
        tune_ms = row["frame_ms"]
        spread = row.get("frame_ms_runs") or []
        ratio = tune_ms / med
        records.append({"dir": str(d), "variant": name, "tune_ms": tune_ms,
                        "tune_runs": spread, "render_ms": med, "render_runs": runs[k],
                        "ratio": ratio})
        table.append(f"| {d.name} | {name} | {tune_ms:.2f} "
                     f"({min(spread, default=tune_ms):.2f}–{max(spread, default=tune_ms):.2f}) "
                     f"| {med:.2f} ({min(runs[k]):.2f}–{max(runs[k]):.2f}) | {ratio:.3f} |")
    ratios = np.array([r["ratio"] for r in records])
    worst = float(np.max(np.abs(ratios - 1.0)))
    mach = machine()
    (a.output / "agreement.json").write_text(json.dumps(
        {"machine": mach, "command": " ".join(sys.argv), "rows": records,
         "worst_relative_difference": worst}, indent=1) + "\n")
    md = [
        "# Re-measured frame time against standalone `shd render`", "",
        f"Command: `python bench/timing_agreement.py {' '.join(map(str, a.dirs))} -o "
        f"{a.output} --repeats {a.repeats}` at commit {mach['commit']}, "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, on {mach['cpu']} "
        f"({mach['cores']} cores), otherwise idle.", "",
        "tune ms: frontier.json's frame_ms, the median of the tune's interleaved rounds (their "
        "range in brackets). render ms: the median of `shd render`'s printed time over "
        f"{a.repeats} rounds of every variant in turn (range in brackets), one thread. "
        "ratio: tune / render.", "",
        "| result | variant | tune ms | render ms | ratio |", "|---|---|---:|---:|---:|",
        *table, "",
        f"Largest difference: {worst * 100:.1f}% (target: within 10%); ratio median "
        f"{np.median(ratios):.3f}, range {ratios.min():.3f}–{ratios.max():.3f}.", ""]
    (a.output / "README.md").write_text("\n".join(md))
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
