"""C backend vs interpreter, and gcc compile time as programs grow (issue 4).

For a few programs (plain and smoothed), prints points per second of the numpy interpreter
and of the C backend (1 and 2 threads), measured side by side in one run (C: minimum of 5
runs after a warm-up, in an isolated worker; interpreter: minimum of 3 runs). Then compiles
generated programs of about 100, 1,000 and 10,000 DAG nodes (cache disabled) and prints gcc's
time per program and per node.

    .venv/bin/python bench/backend_speed.py [--points 100000]
"""
from __future__ import annotations

import argparse
import os
import platform
import subprocess
import time
from pathlib import Path

import numpy as np

from shd_backend_c.api import Job, MeasurePool, build, source, toolchain
from shd_lang.binding import Binding
from shd_lang.compile import compile_file, compile_source
from shd_lang.interp import evaluate
from shd_lang.scene import Scene, compile_scene
from shd_lang.variant import Choice, variant

ROOT = Path(__file__).resolve().parent.parent


def programs():
    """(name, variant): both programs under the pixel binding (x, y per point, sigma 0.5)."""
    rings = compile_file(ROOT / "examples" / "rings.shd")
    pixels = Binding.pixels()
    yield "rings (plain)", variant(rings, pixels)
    yield "rings (gaussian)", variant(rings, pixels, Choice.smooth("gaussian"))
    checker, _ = compile_scene(ROOT / "examples" / "checkerboard.shd", Scene("plane", "ripples"))
    yield "checkerboard+ripples@plane (plain)", variant(checker, pixels)
    yield "checkerboard+ripples@plane (gaussian)", variant(checker, pixels,
                                                           Choice.smooth("gaussian"))
    yield "checkerboard+ripples@plane (mc:8)", variant(checker, pixels, Choice.smooth("mc:8"))


def inputs_for(dag, n):
    rng = np.random.default_rng(0)
    return {d.name: (rng.uniform(0, 480, n) if d.name in ("x", "y") else np.full(n, 0.3 if d.name == "t" else 1.0))
            for d in dag.inputs}


def chain(nodes: int) -> str:
    lines = ["float main(float x, float y) {", "  float a = x; float b = y;"]
    for i in range(nodes // 4):
        lines.append(f"  a = sin(a * 1.{i % 97:02d} + b); b = b * 0.5 + fract(a);")
    lines += ["  return a + b;", "}"]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=int, default=100_000)
    n = ap.parse_args().points
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True).stdout.strip()
    print(f"# backend speed; commit {commit}; {platform.machine()}, {os.cpu_count()} cores; "
          f"{toolchain()['compiler']}; {n} points")
    print(f"{'program':42s} {'nodes':>6s} {'interp Mpt/s':>13s} {'C 1t Mpt/s':>11s} "
          f"{'C 2t Mpt/s':>11s} {'C/interp':>9s} {'2t/1t':>6s}")
    with MeasurePool(timeout=600) as pool:
        for name, v in programs():
            dag = v.dag
            pts = inputs_for(dag, n)
            best = min(_time(lambda: evaluate(dag, pts)) for _ in range(3))
            lib = build(source(v))
            var, uni = v.pack({k: (x[0] if (k, 0) in v.layout.uniform else x)
                               for k, x in pts.items()})
            rates = []
            for threads in (1, 2):
                m = pool.measure(Job(str(lib), v.layout, var, uni, repeats=5, warmup=1,
                                     threads=threads))
                rates.append(1.0 / m.seconds_per_point / 1e6)
            interp = n / best / 1e6
            print(f"{name:42s} {len(dag):6d} {interp:13.3f} {rates[0]:11.2f} {rates[1]:11.2f} "
                  f"{rates[0] / interp:9.0f} {rates[1] / rates[0]:6.2f}", flush=True)
    print(f"\n{'generated program':20s} {'nodes':>7s} {'C lines':>8s} {'gcc s':>7s} {'us/node':>8s}")
    os.environ["SHD_NO_CACHE"] = "1"
    for target in (100, 1000, 10000):
        dag = compile_source(chain(target), "chain.shd")
        text = source(variant(dag, Binding(("x", "y"))))
        t = _time(lambda: build(text))
        print(f"{'chain':20s} {len(dag):7d} {len(text.splitlines()):8d} {t:7.2f} {t / len(dag) * 1e6:8.1f}",
              flush=True)


def _time(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


if __name__ == "__main__":
    main()
