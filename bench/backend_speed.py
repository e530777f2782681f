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

from shd_backend_c.build import build, compiler_version
from shd_backend_c.emit import emit
from shd_backend_c.measure import Job, MeasurePool
from shd_lang.compile import compile_file, compile_source
from shd_lang.interp import evaluate
from shd_lang.rules.lower import LowerConfig, lower
from shd_lang.rules.schedule import Schedule
from shd_lang.scene import Scene, compile_scene

ROOT = Path(__file__).resolve().parent.parent


def programs():
    rings = compile_file(ROOT / "examples" / "rings.shd")
    yield "rings (plain)", rings, ["x", "y"]
    sig = {"x": 0.5, "y": 0.5}
    yield "rings (gaussian)", lower(rings, Schedule.uniform("gaussian"), sig, LowerConfig(want_variance=False)).dag, ["x", "y"]
    checker = compile_scene(ROOT / "examples" / "checkerboard.shd", Scene("plane", "ripples"))
    yield "checkerboard+ripples@plane (plain)", checker, ["x", "y"]
    yield "checkerboard+ripples@plane (gaussian)", lower(
        checker, Schedule.uniform("gaussian"), sig, LowerConfig(want_variance=False)).dag, ["x", "y"]
    yield "checkerboard+ripples@plane (mc:8)", lower(
        checker, Schedule.uniform("mc:8"), sig, LowerConfig(want_variance=False)).dag, ["x", "y"]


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
          f"{compiler_version()}; {n} points")
    print(f"{'program':42s} {'nodes':>6s} {'interp Mpt/s':>13s} {'C 1t Mpt/s':>11s} "
          f"{'C 2t Mpt/s':>11s} {'C/interp':>9s} {'2t/1t':>6s}")
    with MeasurePool(timeout=600) as pool:
        for name, dag, varying in programs():
            pts = inputs_for(dag, n)
            best = min(_time(lambda: evaluate(dag, pts)) for _ in range(3))
            source, layout = emit(dag, varying)
            lib = build(source)
            var = np.stack([pts[k] for k, _ in layout.varying])
            uni = np.array([pts[k][0] for k, _ in layout.uniform])
            rates = []
            for threads in (1, 2):
                m = pool.measure(Job(str(lib), layout, var, uni, repeats=5, warmup=1, threads=threads))
                rates.append(1.0 / m.seconds_per_point / 1e6)
            interp = n / best / 1e6
            print(f"{name:42s} {len(dag):6d} {interp:13.3f} {rates[0]:11.2f} {rates[1]:11.2f} "
                  f"{rates[0] / interp:9.0f} {rates[1] / rates[0]:6.2f}", flush=True)
    print(f"\n{'generated program':20s} {'nodes':>7s} {'C lines':>8s} {'gcc s':>7s} {'us/node':>8s}")
    os.environ["SHD_NO_CACHE"] = "1"
    for target in (100, 1000, 10000):
        dag = compile_source(chain(target), "chain.shd")
        source, _ = emit(dag)
        t = _time(lambda: build(source))
        print(f"{'chain':20s} {len(dag):7d} {len(source.splitlines()):8d} {t:7.2f} {t / len(dag) * 1e6:8.1f}",
              flush=True)


def _time(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


if __name__ == "__main__":
    main()
