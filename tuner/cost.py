"""A static cost model of a variant, calibrated on the variants the tune has timed.

`work(dag)` is the per-point work of a lowered program in the ops' cost column (adds): every
node once, and a Monte-Carlo group's body once per draw. It is an upper bound of what runs
(a select's lazy branches skip some of it) and ignores the machine, so it is only used
scaled: `CostModel` fits time = scale * work to the measured variants (the median of their
ratios) and keeps the spread of those ratios, `slack`, the factor by which a prediction can
be off for the variants it has seen (the 90th percentile of max(r / median, median / r), at
least MIN_SLACK). The evaluator times for real only the variants that could reach the
frontier even if they were `slack` times faster than predicted (tuner/evaluate.py).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from shd_lang.dag import Dag
from shd_lang.ops import OPS

DRAW_COST = 16  # adds per draw of one random lane (the sample pattern and the scaling)
MIN_SLACK = 1.5
CALIBRATION = 12  # variants timed before the model is trusted


def work(dag: Dag) -> float:
    """The per-point work of `dag`, in adds (at least 1)."""
    total = 0.0
    for node in dag.nodes.values():
        op = OPS[node.op]
        if op.group:
            key, samples, _, flags, _ = node.attrs
            body = work(dag.regions[key])
            total += samples * (body + DRAW_COST * sum(1 for f in flags if f == "r"))
        elif node.op not in ("const", "input"):
            total += op.cost
    return max(total, 1.0)


@dataclass
class CostModel:
    ratios: list[float] = field(default_factory=list)  # measured seconds per unit of work

    def observe(self, work_units: float, seconds: float) -> None:
        if seconds > 0 and work_units > 0:
            self.ratios.append(seconds / work_units)

    @property
    def ready(self) -> bool:
        return len(self.ratios) >= CALIBRATION

    @property
    def scale(self) -> float:
        return float(np.median(self.ratios))

    @property
    def slack(self) -> float:
        r = np.asarray(self.ratios) / self.scale
        return max(MIN_SLACK, float(np.percentile(np.maximum(r, 1.0 / r), 90)))

    def predict(self, work_units: float) -> float:
        return self.scale * work_units
