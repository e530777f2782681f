"""Evaluating a variant at any set of points, on the C backend or the interpreter, in blocks
of points so that memory stays bounded at any size and sample count (render, ground truth,
tuning points, `shd eval`)."""
from __future__ import annotations

from typing import Mapping

import numpy as np

from shd_backend_c.api import load
from shd_backend_glsl.api import run_points
from shd_lang.binding import bind_values
from shd_lang.interp import run_nodes
from shd_lang.variant import Variant

def values_for(v: Variant, values: Mapping[str, object]) -> dict[str, object]:
    """The entries of `values` that the variant's program takes."""
    return {d.name: values[d.name] for d in v.dag.inputs}


C_BLOCK = 1 << 24  # sample evaluations per C call when running in blocks
INTERP_CHUNK = 1 << 18  # values per node the interpreter holds at once (samples included)


def run(v: Variant, values: Mapping[str, object], n: int, backend: str = "c",
        threads: int = 1) -> np.ndarray:
    """The variant's output lanes (lanes, n) at n points (`values` by input name, uniforms as
    numbers), in blocks of points: memory stays bounded at any size and sample count, and
    Ctrl-C and kill act between blocks. Each point keeps its index, which its Monte-Carlo
    draws depend on, so the result equals one evaluation of all."""
    values = values_for(v, values)
    if backend == "interp":
        return interp_chunked(v, values, n)
    if backend == "glsl":  # float32 on OpenGL (shd_backend_glsl); one draw per 4 lanes
        return run_points(v, values, n)
    prog = load(v)
    var, uni = v.pack(values, n)
    out = np.empty((v.layout.outputs, n))
    step = max(1024, C_BLOCK // v.samples)
    for lo in range(0, n, step):
        hi = min(n, lo + step)
        out[:, lo:hi] = prog.run(var[:, lo:hi], uni, lo, threads)
    return out


def interp_chunked(v: Variant, values: Mapping[str, object], n: int) -> np.ndarray:
    """The interpreter's output lanes (lanes, n), a block of points at a time (see `run`)."""
    dag = v.dag
    bound, n = bind_values(dag, values, n)
    step = max(1, INTERP_CHUNK // v.samples)
    out = np.empty((len(dag.outputs), n))
    for lo in range(0, n, step):
        hi = min(n, lo + step)
        part = {k: a[lo:hi] for k, a in bound.items()}
        part[("#point", 0)] = np.arange(lo, hi, dtype=np.float64)
        node_values = run_nodes(dag, part, hi - lo)
        for i, o in enumerate(dag.outputs):
            out[i, lo:hi] = np.broadcast_to(node_values[o], (hi - lo,))
    return out
