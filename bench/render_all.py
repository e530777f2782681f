"""Render all 63 benchmark programs (7 shaders x 3 parallax x 3 geometries) at 480x320 with
the C backend, plain, on both camera paths at t = 0.4, and report the frame time (one
thread, one run after a warm-up) and whether every value is finite.

    .venv/bin/python bench/render_all.py [--out results/render_all.md]
"""
from __future__ import annotations

import argparse
import subprocess
from pathlib import Path

import numpy as np

from shd_lang.fileio import atomic_write
from shd_lang.scene import GEOMETRIES, PARALLAX, Scene, compile_scene
from shd_lang.variant import variant
from shd_render.frame import Frame, render

ROOT = Path(__file__).resolve().parent.parent
SHADERS = ["bricks", "checkerboard", "circles", "color_circles", "fire", "quadratic_sine", "zigzag"]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=str(ROOT / "results" / "render_all.md"))
    args = ap.parse_args()
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True).stdout.strip()
    lines = ["# All 63 programs at 480x320 (plain, C, 1 thread, t = 0.4)", "",
             f"Commit `{commit}`; `python bench/render_all.py`. Frame time of one run after a "
             "warm-up, in this process (not the isolated protocol of the baselines).", "",
             "| program | path 1 ms | path 2 ms | finite | hit fraction (path 1) |",
             "|---|---:|---:|---|---:|"]
    bad = 0
    for shader in SHADERS:
        for geometry in GEOMETRIES:
            for parallax in PARALLAX:
                dag, binding = compile_scene(ROOT / "examples" / f"{shader}.shd",
                                             Scene(geometry, parallax))
                plain = variant(dag, binding)
                times, finite, cover = [], True, 0.0
                for path in (1, 2):
                    r = render(plain, Frame(480, 320, 0.4, path))
                    times.append(r.seconds * 1e3)
                    finite &= bool(np.isfinite(r.image).all())
                    if path == 1:
                        cover = float((np.abs(r.image).sum(axis=2) > 0).mean())
                bad += not finite
                name = f"{shader}_{parallax}@{geometry}"
                lines.append(f"| {name} | {times[0]:.2f} | {times[1]:.2f} | {'yes' if finite else 'NO'} "
                             f"| {cover:.3f} |")
                print(lines[-1], flush=True)
    lines += ["", f"{63 - bad} of 63 programs finite on every pixel of both paths."]
    atomic_write(Path(args.out), "\n".join(lines) + "\n")
    print(lines[-1])


if __name__ == "__main__":
    main()
