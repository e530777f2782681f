"""The GLSL backend against the C render: the seven benchmark shaders on the plane, each plain,
all-gaussian, one tuned schedule (tests/golden/schedules) and SS4, drawn on the OpenGL at hand
(llvmpipe here) and by C, at one frame.

    .venv/bin/python bench/glsl_agreement.py -o results/glsl [--size 240x160]

Writes OUT/agreement.md and OUT/agreement.json: per case the RMSE after clamping to [0, 1],
the largest difference, how many pixels differ by more than 1e-3 and in which rows (the
top rows are the far field near the horizon), and the NaN count. Nothing is timed.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SHADERS = ("bricks", "checkerboard", "circles", "color_circles", "fire", "quadratic_sine",
           "zigzag")
KINDS = ("plain", "gaussian", "tuned", "ss4")
SCHEDULES = ROOT / "tests" / "golden" / "schedules"


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return f"{line.split(':', 1)[1].strip()}, {os.cpu_count()} cores"
    except OSError:
        pass
    return platform.machine()


def choice(kind: str, name: str):
    from shd_lang.rules.schedule import Schedule
    from shd_lang.variant import Choice

    if kind == "plain":
        return Choice.plain()
    if kind == "gaussian":
        return Choice.smooth("gaussian")
    if kind == "ss4":
        return Choice.supersample(4)
    path = SCHEDULES / f"{name}-plane-none.json"
    return Choice.smooth(Schedule.from_json(json.loads(path.read_text())))


def compare(name: str, kind: str, frame) -> dict:
    from shd_lang.scene import Scene, compile_scene
    from shd_lang.variant import variant
    from shd_render.frame import render, variant_seed

    bound = compile_scene(ROOT / "examples" / f"{name}.shd", Scene("plane", "none"))
    ch = choice(kind, name)
    v = variant(bound.dag, bound.binding, ch, variant_seed(ch, frame))
    c = render(v, frame, "c").image
    g = render(v, frame, "glsl").image
    d = np.abs(np.clip(g, 0, 1) - np.clip(c, 0, 1))
    px = d.max(axis=2) > 1e-3
    rows = np.flatnonzero(px.any(axis=1))
    return {"shader": name, "kind": kind, "rmse": float(np.sqrt(np.mean(d ** 2))),
            "max": float(d.max()), "pixels_over_1e-3": int(px.sum()),
            "rows": [int(rows.min()), int(rows.max())] if rows.size else None,
            "nan": int(np.isnan(g).sum())}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("-o", "--output", type=Path, required=True)
    p.add_argument("--size", default="240x160")
    args = p.parse_args(argv)
    from shd_backend_glsl import gl
    from shd_render.frame import Frame

    w, h = (int(x) for x in args.size.split("x"))
    frame = Frame(w, h, 0.4, 1)
    rows = []
    for name in SHADERS:
        for kind in KINDS:
            r = compare(name, kind, frame)
            rows.append(r)
            print(f"{name:15s} {kind:9s} RMSE {r['rmse']:.2e} max {r['max']:.2e} "
                  f"pixels>1e-3 {r['pixels_over_1e-3']:5d} NaN {r['nan']}", flush=True)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True).stdout.strip()
    meta = {"command": "python bench/glsl_agreement.py " + " ".join(argv or sys.argv[1:]),
            "commit": commit, "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
            "renderer": gl.renderer(), "machine": cpu_model(),
            "frame": {"width": w, "height": h, "time": 0.4, "path": 1}}
    args.output.mkdir(parents=True, exist_ok=True)
    (args.output / "agreement.json").write_text(json.dumps({**meta, "rows": rows}, indent=2) + "\n")
    met = sum(r["rmse"] <= 1e-4 and r["nan"] == 0 for r in rows)
    lines = ["# GLSL against C: the benchmark shaders on the plane", "",
             f"`{meta['command']}` at commit {commit}, {meta['date']}, on {meta['renderer']} "
             f"({meta['machine']}); "
             f"frame {w}x{h}, t = 0.4, path 1. RMSE after clamping both images to [0, 1]; "
             "pixels > 1e-3: how many pixels differ by more than 1e-3 in some channel, and the "
             "range of rows they are in (row 0 is the top, near the horizon). The tuned "
             "schedules are tests/golden/schedules/.", "",
             f"The target, RMSE <= 1e-4 and no NaN: met by {met} of {len(rows)}.", "",
             "| shader | variant | RMSE | max | pixels > 1e-3 | rows | NaN |",
             "|---|---|---:|---:|---:|---|---:|"]
    for r in rows:
        rr = "—" if r["rows"] is None else f"{r['rows'][0]}–{r['rows'][1]}"
        lines.append(f"| {r['shader']} | {r['kind']} | {r['rmse']:.2e} | {r['max']:.2e} | "
                     f"{r['pixels_over_1e-3']} | {rr} | {r['nan']} |")
    (args.output / "agreement.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {args.output / 'agreement.md'}: target met by {met} of {len(rows)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
