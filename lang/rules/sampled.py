"""The `sampled` correlation: one constant rho per (node, operand pair), estimated once.

At each representative point x_j, draw n samples x_j + s * N(0, I), evaluate the unsmoothed
program, and take the Pearson correlation r_j of the node's two operands; store
rho = tanh(mean_j atanh(r_j)) with |r_j| clipped to 1 - 1e-6
(docs/smoothing.md#correlation-rhozeroaffinesampled). Points where an operand does not vary are
skipped. A select whose condition is a comparison also gets the correlation of each side
k = 1, 2 with the comparison's margin g (MARGIN_SIGN) under the pair (0, k): the condition,
operand 0, stands for its margin. Deterministic
under the config's seed.
"""
from __future__ import annotations

import numpy as np

from ..dag import Dag
from ..interp import run_nodes
from .moments import MARGIN_SIGN


def estimate_correlations(dag: Dag, sigmas: dict, config) -> dict[tuple, float]:
    rng = np.random.default_rng(config.seed)
    n = config.samples_per_point
    bound, count = {}, None
    for d in dag.inputs:
        pts = np.asarray(config.sample_points[d.name], dtype=np.float64)
        pts = pts.reshape(d.type.lanes, -1)
        count = pts.shape[1]
        s = sigmas.get(d.name, (0.0,) * d.type.lanes)
        for lane in range(d.type.lanes):
            base = np.repeat(pts[lane], n)
            bound[(d.name, lane)] = base + s[lane] * rng.standard_normal(base.shape)
    if count is None:
        return {}
    values = run_nodes(dag, bound, count * n)
    out: dict[tuple, float] = {}
    for nid, node in dag.nodes.items():
        float_args = [i for i, a in enumerate(node.args) if dag.nodes[a].kind == "f"]
        for x in range(len(float_args)):
            for y in range(x + 1, len(float_args)):
                i, j = float_args[x], float_args[y]
                a = np.broadcast_to(values[node.args[i]], (count * n,)).reshape(count, n)
                c = np.broadcast_to(values[node.args[j]], (count * n,)).reshape(count, n)
                out[(nid, i, j)] = out[(nid, j, i)] = _fisher_mean(a, c)
        cond = dag.nodes[node.args[0]] if node.op == "select" else None
        if cond is not None and cond.op in MARGIN_SIGN:
            lhs, rhs = (values[a] for a in cond.args)
            g = np.broadcast_to(MARGIN_SIGN[cond.op] * (lhs - rhs), (count * n,)).reshape(count, n)
            for k in (1, 2):
                side = np.broadcast_to(values[node.args[k]], (count * n,)).reshape(count, n)
                out[(nid, 0, k)] = out[(nid, k, 0)] = _fisher_mean(side, g)
    return out


def _fisher_mean(a: np.ndarray, c: np.ndarray) -> float:
    with np.errstate(all="ignore"):
        da, dc = a - a.mean(axis=1, keepdims=True), c - c.mean(axis=1, keepdims=True)
        r = (da * dc).sum(axis=1) / np.sqrt((da * da).sum(axis=1) * (dc * dc).sum(axis=1))
    r = r[np.isfinite(r)]
    if r.size == 0:
        return 0.0
    return float(np.tanh(np.mean(np.arctanh(np.clip(r, -1 + 1e-6, 1 - 1e-6)))))
