"""The reference interpreter: evaluates a DAG with numpy, in double precision, vectorized
over many evaluation points at once. Its results define what every op means.

Inputs are bound per parameter as arrays of shape (N,) for scalars or (lanes, N) for
vectors (a scalar or a length-`lanes` sequence broadcasts to all N points).
"""
from __future__ import annotations

from typing import Mapping

import numpy as np

from .binding import bind_values
from .dag import Dag
from .ops import OPS
from .patterns import draws


def run_nodes(dag: Dag, bound: dict, n: int) -> dict[str, object]:
    """Every node's value at n points; `bound` maps (input name, lane) to arrays."""
    values: dict[str, object] = {}
    with np.errstate(all="ignore"):
        for nid, node in dag.nodes.items():
            if node.op == "const":
                values[nid] = np.full(n, node.value)
            elif node.op == "input":
                if node.attrs == ("#point", 0) and node.attrs not in bound:
                    values[nid] = np.arange(n, dtype=np.float64)
                else:
                    values[nid] = bound[node.attrs]
            elif OPS[node.op].group:
                values[nid] = _run_mc(dag, node, [values[a] for a in node.args], n)
            elif OPS[node.op].moment:
                group = values[node.args[0]]
                values[nid] = group[OPS[node.op].moment][node.attrs[0]]
            else:
                values[nid] = OPS[node.op].fn(*(values[a] for a in node.args))
    return values


def mc_bindings(dag: Dag, node, args: list) -> tuple[Dag, dict, int]:
    """A Monte-Carlo group's body, its inputs bound to `samples` draws per point (point-major:
    sample s of point i is entry i * samples + s), and `samples`."""
    key, samples, seed, flags, pattern = node.attrs
    points = args[-1]
    z = draws(pattern, key, seed, points, samples,
              tuple(j for j, f in enumerate(flags) if f == "r"))
    bound = {}
    k = lane = 0
    for j, flag in enumerate(flags):
        mean = args[k]
        if flag == "r":
            var = args[k + 1]
            x = mean[:, None] + np.sqrt(np.maximum(var, 0.0))[:, None] * z[:, :, lane]
            lane += 1
            bound[("#in", j)] = x.ravel()
            k += 2
        else:
            bound[("#det", j)] = np.repeat(mean, samples)
            k += 1
    return dag.regions[key], bound, samples


def _run_mc(dag: Dag, node, args: list, n: int):
    """A Monte-Carlo group: its body on `samples` draws of each input, per point."""
    body, bound, samples = mc_bindings(dag, node, args)
    vals = run_nodes(body, bound, n * samples)
    means, variances = [], []
    for o in body.outputs:
        v = np.broadcast_to(vals[o], (n * samples,)).reshape(n, samples)
        m, var = mc_moments(v)
        means.append(m)
        variances.append(var)
    return {"mean": means, "var": variances}


def mc_moments(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sample mean and variance per row, computed about the row's first sample (if finite):
    E = c + mean(d), Var = mean(d^2) - mean(d)^2 with d = v - c, so that values near the
    double range do not overflow in v^2 and large means do not cancel (the C backend's
    shd_mc_var does the same). Var is clamped at 0; inf - inf (an infinite spread) is inf,
    unless the mean is NaN too."""
    with np.errstate(all="ignore"):
        c = v[:, 0]
        c = np.where(np.isfinite(c), c, 0.0)
        d = v - c[:, None]
        md = d.mean(axis=1)
        m = c + md
        raw = (d * d).mean(axis=1) - md * md
        var = np.where(raw >= 0.0, raw, np.where(np.isnan(raw) & ~np.isnan(m), np.inf,
                                                 np.where(np.isnan(raw), raw, 0.0)))
    return m, var


def evaluate(dag: Dag, inputs: Mapping[str, object], n: int | None = None) -> np.ndarray:
    """Evaluate the DAG's output lanes at N points: an array of shape (lanes, N)."""
    bound, n = bind_values(dag, inputs, n)
    values = run_nodes(dag, bound, n)
    if not dag.outputs:
        return np.zeros((0, n))
    return np.stack([np.broadcast_to(values[o], (n,)) for o in dag.outputs]).astype(np.float64)
