"""The plane baselines of issue 5: for the 7 base shaders on the plane (parallax none, path 1,
t = 0, 480x320): plain render time (1 and 2 threads, C, minimum of 7 runs after a warm-up, in
isolated worker processes), RMSE of the plain shader and of supersampling with 2..32
samples against the ground truth (two estimates of 1024 samples), and the time to compute the
ground truth; plus a contact sheet of all 21 plane shaders, plain vs ground truth.

    .venv/bin/python bench/plane_baselines.py [--out results] [--contact-samples 1000]

Writes OUT/plane_baselines.md, OUT/plane_baselines.json and OUT/plane_contact_sheet.png.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import time
from pathlib import Path

import numpy as np

from shd_backend_c.api import Job, MeasurePool, load, toolchain
from shd_lang.fileio import atomic_write
from shd_lang.scene import PARALLAX, Scene, compile_scene
from shd_lang.variant import Choice, variant
from shd_render.image_error import rmse
from shd_render.frame import Frame, frame_values, render, variant_seed
from shd_render.images import write_image
from shd_render.truth import ground_truth
from shd_tuner.machine import cpu_model

ROOT = Path(__file__).resolve().parent.parent
SHADERS = ["bricks", "checkerboard", "circles", "color_circles", "fire", "quadratic_sine", "zigzag"]
SS = (2, 4, 8, 16, 32)


def frame_time(pool: MeasurePool, v, frame: Frame, threads: int) -> float:
    prog = load(v)
    var, uni = v.pack(frame_values(frame))
    m = pool.measure(Job(str(prog.path), v.layout, var, uni, repeats=7, warmup=1,
                         threads=threads))
    if not m.ok:
        raise RuntimeError(m.reason)
    return m.seconds_per_point * frame.width * frame.height


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=str(ROOT / "results"))
    ap.add_argument("--contact-samples", type=int, default=1000)
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    frame = Frame(480, 320, 0.0, 1)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True).stdout.strip()
    rows = []
    with MeasurePool(timeout=600) as pool:
        for shader in SHADERS:
            dag, binding = compile_scene(ROOT / "examples" / f"{shader}.shd", Scene("plane", "none"))
            truth = ground_truth(dag, binding, frame, threads=os.cpu_count() or 1)
            gt = truth.image
            plain = variant(dag, binding)
            row = {"shader": shader, "gt_seconds": truth.seconds, "gt_cached": truth.cached,
                   "plain_ms_1t": frame_time(pool, plain, frame, 1) * 1e3,
                   "plain_ms_2t": frame_time(pool, plain, frame, 2) * 1e3,
                   "plain_rmse": rmse(render(plain, frame).image, gt).rmse, "ss": {}}
            for n in SS:
                choice = Choice.supersample(n)
                ss = variant(dag, binding, choice, variant_seed(choice, frame))
                row["ss"][n] = {"rmse": rmse(render(ss, frame).image, gt).rmse,
                                "ms_1t": frame_time(pool, ss, frame, 1) * 1e3}
            rows.append(row)
            print(f"{shader:15s} plain {row['plain_ms_1t']:7.2f} ms (2 threads {row['plain_ms_2t']:6.2f})"
                  f"  rmse {row['plain_rmse']:.4f}  " + "  ".join(
                      f"ss{n} {row['ss'][n]['rmse']:.4f}" for n in SS)
                  + f"  gt {truth.seconds:.1f} s{' (cached)' if truth.cached else ''}", flush=True)
    machine = {"cpu": cpu_model(), "cores": os.cpu_count(), **toolchain(),
               "python": platform.python_version()}
    meta = {"commit": commit, "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
            "command": "python bench/plane_baselines.py", "machine": machine,
            "frame": "plane, parallax none, path 1, t = 0, 480x320; ground truth 2 x 1024 samples"}
    atomic_write(out / "plane_baselines.json", json.dumps({"meta": meta, "rows": rows}, indent=1))
    lines = ["# Plane baselines (issue 5)", "",
             f"Commit `{commit}`, {meta['date']}, `{meta['command']}`.",
             f"Machine: {machine['cpu']}, {machine['cores']} cores; {machine['compiler']}; "
             f"flags `{machine['flags']}`.", f"Frame: {meta['frame']}.", "",
             "Times: C, minimum of 7 runs after a warm-up, in an isolated worker process. "
             "RMSE: clamped to [0, 1], against the ground truth (noise floor about 0.01).", "",
             "| shader | plain ms (1 thr) | plain ms (2 thr) | plain RMSE | " +
             " | ".join(f"SS{n} RMSE (ms)" for n in SS) + " | ground truth s |",
             "|---|---:|---:|---:|" + "---:|" * len(SS) + "---:|"]
    for r in rows:
        gt = "cached" if r["gt_cached"] else f"{r['gt_seconds']:.1f}"
        lines.append(f"| {r['shader']} | {r['plain_ms_1t']:.2f} | {r['plain_ms_2t']:.2f} | "
                     f"{r['plain_rmse']:.4f} | " + " | ".join(
                         f"{r['ss'][n]['rmse']:.4f} ({r['ss'][n]['ms_1t']:.0f})" for n in SS)
                     + f" | {gt} |")
    atomic_write(out / "plane_baselines.md", "\n".join(lines) + "\n")
    contact_sheet(out / "plane_contact_sheet.png", frame, args.contact_samples)
    print(f"wrote {out}/plane_baselines.md, .json and plane_contact_sheet.png")


def contact_sheet(path: Path, frame: Frame, samples: int) -> None:
    """21 rows (shader x parallax), each: plain | ground truth, at half size."""
    tiles = []
    for shader in SHADERS:
        for parallax in PARALLAX:
            dag, binding = compile_scene(ROOT / "examples" / f"{shader}.shd", Scene("plane", parallax))
            plain = render(variant(dag, binding), frame).image
            gt = ground_truth(dag, binding, frame, samples, threads=os.cpu_count() or 1).image
            pair = np.concatenate([plain, np.ones((frame.height, 4, 3)), gt], axis=1)
            tiles.append(pair[::2, ::2])
            print(f"contact sheet: {shader} {parallax}", flush=True)
    gap = np.ones((4, tiles[0].shape[1], 3))
    rows = [np.concatenate([t, gap], axis=0) for t in tiles]
    left = np.concatenate(rows[0::3] , axis=0)
    mid = np.concatenate(rows[1::3], axis=0)
    right = np.concatenate(rows[2::3], axis=0)
    sep = np.ones((left.shape[0], 8, 3))
    write_image(path, np.concatenate([left, sep, mid, sep, right], axis=1))


if __name__ == "__main__":
    main()
