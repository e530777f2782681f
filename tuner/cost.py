"""A static cost model of a variant, calibrated on the variants the tune has timed.

`profile(dag)` counts what a lowered program computes per point: each op (a Monte-Carlo
group's body once per draw) and the random-lane draws; `work` weighs a profile with the ops'
cost column (adds). Both are upper bounds of what runs (a select's lazy branches skip some of
it) and ignore the machine, so they are only used fitted. `CostModel` has two fits:

- `scale`: time = scale * work, the median of the measured seconds per unit of work;
- `ops`: time = the profile weighted per op, the weights (non-negative) fitted to the
  measured variants by least squares on the relative error, pulled toward scale * the cost
  column (an op seldom seen keeps about its column's weight), once FIT_MIN variants are timed.

Each variant timed is first predicted by both fits as they were before it (an out-of-sample
prediction); `slack` is the 90th percentile of how far off the chosen fit was (max(r, 1/r) of
measured / predicted, at least MIN_SLACK), and the chosen fit is the one with the smaller
slack over the same variants. The evaluator times for real only the variants that could
reach the frontier even if they were `slack` times faster than predicted (tuner/evaluate.py).
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from shd_lang.dag import Dag
from shd_lang.ops import OPS

DRAW = "draw"  # a profile's count of random-lane draws
DRAW_COST = 16  # adds per draw of one random lane (the sample pattern and the scaling)
MIN_SLACK = 1.2
CALIBRATION = 12  # variants timed before the model is trusted
FIT_MIN = 40  # variants timed before the per-op fit is tried
PULL = 0.03  # how strongly the per-op weights are pulled toward the scaled cost column
RECENT = 200  # the slack is taken over this many of the latest predictions


def profile(dag: Dag, times: float = 1.0, into: Counter | None = None) -> Counter:
    """Per-point counts of each op of `dag` (inputs and constants excluded) and of draws."""
    out = Counter() if into is None else into
    for node in dag.nodes.values():
        op = OPS[node.op]
        if op.group:
            key, samples, _, flags, _ = node.attrs
            profile(dag.regions[key], times * samples, out)
            out[DRAW] += times * samples * sum(1 for f in flags if f == "r")
        elif node.op not in ("const", "input"):
            out[node.op] += times
    return out


def _cost(name: str) -> float:
    return DRAW_COST if name == DRAW else OPS[name].cost


def work(dag_or_profile: Dag | Mapping[str, float]) -> float:
    """The per-point work of a lowered program (or of its profile), in adds (at least 1)."""
    p = dag_or_profile if isinstance(dag_or_profile, Mapping) else profile(dag_or_profile)
    return max(sum(n * _cost(k) for k, n in p.items()), 1.0)


def _spread(ratios: list[float]) -> float:
    r = np.asarray(ratios[-RECENT:])
    return max(MIN_SLACK, float(np.percentile(np.maximum(r, 1.0 / r), 90)))


@dataclass
class CostModel:
    ratios: list[float] = field(default_factory=list)  # measured seconds per unit of work
    rows: list[tuple[Mapping[str, float], float]] = field(default_factory=list)  # (profile, s)
    # measured / predicted of each fit, predicted before the variant was observed
    online: dict[str, list[float]] = field(default_factory=lambda: {"scale": [], "ops": []})
    _weights: dict[str, float] | None = None  # the per-op fit, None until (re)fitted

    def observe(self, cost: float | Mapping[str, float], seconds: float) -> None:
        """A timed variant, given by its profile, or by its work alone (a variant from the
        archive, whose profile was not kept: it calibrates the scale fit only)."""
        prof = cost if isinstance(cost, Mapping) else None
        work_units = work(prof) if prof is not None else float(cost)
        if not (seconds > 0 and work_units > 0):
            return
        if prof is not None:
            if self.ready:
                ops = self._fit()
                if ops is not None:
                    self.online["ops"].append(seconds / self._weigh(ops, prof))
                    self.online["scale"].append(seconds / (self.scale * work_units))
            self.rows.append((dict(prof), seconds))
            self._weights = None
        self.ratios.append(seconds / work_units)

    @property
    def ready(self) -> bool:
        return len(self.ratios) >= CALIBRATION

    @property
    def scale(self) -> float:
        return float(np.median(self.ratios))

    @property
    def method(self) -> str:
        """The fit predictions use: `ops` once it has been closer than `scale` on the same
        variants (at least CALIBRATION of them), else `scale`."""
        ops, sc = self.online["ops"], self.online["scale"]
        return "ops" if len(ops) >= CALIBRATION and _spread(ops) < _spread(sc) else "scale"

    @property
    def slack(self) -> float:
        if self.method == "ops":
            return _spread(self.online["ops"])
        r = np.asarray(self.ratios) / self.scale  # in-sample: one number fitted to many
        return _spread(list(r))

    def predict(self, cost: float | Mapping[str, float]) -> float:
        """Seconds per point of a variant given by its profile (or by its work alone)."""
        if isinstance(cost, Mapping):
            if self.method == "ops":
                return self._weigh(self._fit(), cost)
            cost = work(cost)
        return self.scale * cost

    def _weigh(self, weights: dict[str, float], prof: Mapping[str, float]) -> float:
        s = self.scale
        return max(sum(n * weights.get(k, s * _cost(k)) for k, n in prof.items()), s)

    def _fit(self) -> dict[str, float] | None:
        """The per-op weights: minimise sum ((X w - t) / t)^2 + PULL^2 sum (w / w0 - 1)^2 over
        w >= 0, with w0 = scale * the cost column (least squares, the weights that come out
        negative fixed at 0 and the rest solved again, until none is)."""
        if len(self.rows) < FIT_MIN:
            return None
        if self._weights is None:
            names = sorted({k for p, _ in self.rows for k in p})
            w0 = np.array([self.scale * _cost(k) for k in names])
            X = np.array([[p.get(k, 0.0) for k in names] for p, _ in self.rows])
            t = np.array([s for _, s in self.rows])
            A = np.vstack([X * w0 / t[:, None], PULL * np.eye(len(names))])
            b = np.concatenate([np.ones(len(t)), np.full(len(names), PULL)])
            free = np.ones(len(names), dtype=bool)
            d = np.zeros(len(names))
            while free.any():
                d[:] = 0.0
                d[free] = np.linalg.lstsq(A[:, free], b, rcond=None)[0]
                if (d >= 0.0).all():
                    break
                free &= d > 0.0
            self._weights = dict(zip(names, w0 * np.maximum(d, 0.0)))
        return self._weights
