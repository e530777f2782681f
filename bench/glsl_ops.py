"""The float32 accuracy of each transcendental op through the GLSL backend on the OpenGL at
hand (llvmpipe here): the op's GLSL (a builtin or the prelude's function) at float32 inputs,
against the double-precision definition (lang/ops.py) at the same inputs, in ulps of float32.

    .venv/bin/python bench/glsl_ops.py -o results/glsl [--points 65536]

Writes OUT/ops.md and OUT/ops.json: per op the argument range, the median, the 99.9th
percentile and the largest error in ulps (of the float32 nearest the true value, so 0.5 is a
correctly rounded result). Nothing is timed.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from glsl_agreement import ROOT, cpu_model  # noqa: E402

# op: (x range, y range or None, log-spaced); the ranges a shader's smoothing meets
CASES = {
    "sin": ((-100.0, 100.0), None, False), "cos": ((-100.0, 100.0), None, False),
    "tan": ((-1.5, 1.5), None, False), "asin": ((-1.0, 1.0), None, False),
    "acos": ((-1.0, 1.0), None, False), "atan": ((-100.0, 100.0), None, False),
    "atan2": ((-100.0, 100.0), (-100.0, 100.0), False),
    "exp": ((-80.0, 80.0), None, False), "exp2": ((-120.0, 120.0), None, False),
    "log": ((1e-6, 1e6), None, True), "log2": ((1e-6, 1e6), None, True),
    "sqrt": ((1e-6, 1e6), None, True), "inversesqrt": ((1e-6, 1e6), None, True),
    "pow": ((1e-3, 1e3), (-4.0, 4.0), True), "erfc": ((-9.0, 9.0), None, False),
    "expm1": ((-10.0, 10.0), None, False), "log1p": ((-0.9, 1000.0), None, False),
}


def op_dag(op: str):
    """main(x, y) = op(x) or op(x, y): the program of sin, with the op swapped in (internal
    ops such as erfc have no language spelling)."""
    from shd_lang.compile import compile_source
    from shd_lang.ops import OPS

    dag = compile_source("float main(float x, float y) { return atan(x, y); }")
    out = dag.outputs[0]
    node = dag.nodes[out]
    args = node.args if OPS[op].arity == 2 else node.args[:1]
    nodes = dict(dag.nodes)
    nodes[out] = dataclasses.replace(node, op=op, args=args)
    return dataclasses.replace(dag, nodes=nodes)


def ulps(got: np.ndarray, want: np.ndarray) -> np.ndarray:
    w32 = want.astype(np.float32)
    spacing = np.spacing(np.abs(w32)).astype(np.float64)
    return np.abs(got - want) / spacing


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("-o", "--output", type=Path, required=True)
    p.add_argument("--points", type=int, default=65536)
    args = p.parse_args(argv)
    from shd_backend_glsl import gl
    from shd_backend_glsl.api import run_points
    from shd_lang.binding import Binding
    from shd_lang.interp import evaluate
    from shd_lang.variant import variant

    rng = np.random.default_rng(2026)
    rows = []
    for op, (xr, yr, logs) in CASES.items():
        def draw(r):
            u = rng.random(args.points)
            v = (np.exp(np.log(r[0]) + u * (np.log(r[1]) - np.log(r[0]))) if logs and r[0] > 0
                 else r[0] + u * (r[1] - r[0]))
            return v.astype(np.float32).astype(np.float64)
        x = draw(xr)
        y = draw(yr) if yr else np.zeros(args.points)
        dag = op_dag(op)
        want = evaluate(dag, {"x": x, "y": y})[0]
        got = run_points(variant(dag, Binding(("x", "y"))), {"x": x, "y": y}, args.points)[0]
        ok = np.isfinite(want) & (np.abs(want) < 3e38)
        e = ulps(got[ok], want[ok])
        rows.append({"op": op, "x": list(xr), "y": list(yr) if yr else None,
                     "median_ulp": float(np.median(e)), "p999_ulp": float(np.quantile(e, 0.999)),
                     "max_ulp": float(e.max()), "nonfinite": int((~np.isfinite(got[ok])).sum())})
        r = rows[-1]
        print(f"{op:12s} median {r['median_ulp']:8.2f} p99.9 {r['p999_ulp']:10.2f} max "
              f"{r['max_ulp']:10.2f} ulp", flush=True)
    commit = __import__("subprocess").run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                                          capture_output=True, text=True).stdout.strip()
    meta = {"command": "python bench/glsl_ops.py " + " ".join(argv or sys.argv[1:]),
            "commit": commit, "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
            "renderer": gl.renderer(), "machine": cpu_model(), "points": args.points}
    args.output.mkdir(parents=True, exist_ok=True)
    (args.output / "ops.json").write_text(json.dumps({**meta, "rows": rows}, indent=2) + "\n")
    lines = ["# GLSL ops: float32 accuracy", "",
             f"`{meta['command']}` at commit {commit}, {meta['date']}, on {meta['renderer']} "
             f"({meta['machine']}); {args.points} float32 arguments per op, uniform (log-uniform "
             "where marked) over the range, against the double definition at the same "
             "arguments, in ulps of the float32 nearest the true value.", "",
             "| op | x | y | median ulp | 99.9% ulp | max ulp |", "|---|---|---|---:|---:|---:|"]
    for r in rows:
        log = " (log)" if CASES[r["op"]][2] else ""
        lines.append(f"| {r['op']} | {r['x'][0]:g} … {r['x'][1]:g}{log} | "
                     + (f"{r['y'][0]:g} … {r['y'][1]:g}" if r["y"] else "—")
                     + f" | {r['median_ulp']:.2f} | {r['p999_ulp']:.1f} | {r['max_ulp']:.1f} |")
    (args.output / "ops.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {args.output / 'ops.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
