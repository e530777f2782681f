"""Smoothed mean and standard deviation of a program under each rule, beside a numerical
ground truth (the convolution with the inputs' Gaussians) and each rule's error.

The ground truth is a quadrature when one input lane is random (the trapezoid rule on
±8 sigma with 1,000,001 points: across a jump its error is of the order of the spacing times
the jump, ~2e-6 on E[fract(x)], against 2.4e-5 with 40,001 points) and otherwise the ground
truth every other part of shd uses (shd_render.truth: two seeded estimates from the sample
pattern, whose half-difference, its own error, is printed).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shd_lang.dag import Dag
from shd_lang.diagnostics import ShdError
from shd_lang.interp import evaluate
from shd_lang.binding import Binding
from shd_lang.rules import registry
from shd_lang.rules.schedule import RuleChoice, Schedule
from shd_lang.variant import Choice, variant
from shd_render.truth import point_truth

from .session import MC_SHOWN, fmt

QUAD_POINTS = 1_000_001
QUAD_REACH = 8.0
CHUNK = 50_000  # samples evaluated at once (memory: one array per DAG node)


@dataclass
class Row:
    label: str
    mean: np.ndarray | None  # (lanes, points)
    std: np.ndarray | None
    error: str | None = None  # why the rule could not be applied


def smoothed(dag: Dag, schedule: Schedule, means: dict, sigmas: dict) -> tuple[np.ndarray, np.ndarray]:
    """(mean, std) lanes of the smoothed program at the given (possibly arrays of) means."""
    v = variant(dag, Binding.of_inputs(dag, sigmas), Choice.smooth(schedule), variance=True,
                sample_points={k: np.asarray(x, float).reshape(_lanes(dag, k), -1)
                               for k, x in means.items()})
    out = evaluate(v.dag, means)
    return out[:v.means], np.sqrt(np.maximum(out[v.means:], 0.0))


def _lanes(dag: Dag, name: str) -> int:
    return next(d.type.lanes for d in dag.inputs if d.name == name)


def rows(dag: Dag, means: dict, sigmas: dict, current: Schedule | None,
         only_current: bool = False, chosen: str = "gaussian") -> list[Row]:
    """A row per rule (uniform schedules), then `current` (a mixed choice) if given; with
    only_current, just the chosen rule's row."""
    out = []
    if only_current:
        if current is not None:
            return [_row("current", dag, current, means, sigmas)]
        rule = RuleChoice.parse(chosen)
        return [_row(chosen, dag, Schedule.uniform(rule), means, sigmas)]
    for rule in registry.UNIFORM_RULES:
        label = MC_SHOWN if rule == registry.MC else rule
        out.append(_row(label, dag, Schedule.uniform(label), means, sigmas))
    if current is not None:
        out.append(_row("current", dag, current, means, sigmas))
    return out


def _row(label, dag, sched, means, sigmas) -> Row:
    try:
        m, s = smoothed(dag, sched, means, sigmas)
    except ShdError as exc:
        return Row(label, None, None, exc.diagnostics[0].message)
    return Row(label, m, s)


@dataclass
class Truth:
    mean: np.ndarray  # (lanes, points)
    std: np.ndarray
    stderr: np.ndarray | None  # the estimate's own error (sampled truths only)
    how: str
    nan_share: float  # of `nan_of` that are NaN or infinite
    nan_of: str = "of the samples"


def truth(dag: Dag, means: dict, sigmas: dict, samples: int,
          quad_points: int = QUAD_POINTS) -> Truth:
    """The convolution of `dag` with the inputs' Gaussians, at P points (means may be arrays
    of P values per lane): a quadrature for one random lane, else the ground truth of
    shd_render.truth (two pattern estimates of `samples` each)."""
    lanes = [(d.name, i, s) for d in dag.inputs for i, s in enumerate(sigmas.get(d.name, ()))
             if s > 0]
    base = {d.name: np.atleast_1d(np.asarray(means[d.name], float)) for d in dag.inputs}
    base = {k: v.reshape(_lanes(dag, k), -1) for k, v in base.items()}
    points = max(v.shape[1] for v in base.values()) if base else 1
    if len(lanes) != 1:
        t = point_truth(dag, Binding.of_inputs(dag, sigmas), base, points, samples)
        bad = float(np.mean(~np.isfinite(t.image))) if t.image.size else 0.0
        return Truth(t.image, np.sqrt(np.maximum(t.variance, 0.0)), t.own_error,
                     f"2 x {samples} pattern samples", bad, "of the truth's values")
    z = np.linspace(-QUAD_REACH, QUAD_REACH, quad_points)
    w = np.exp(-0.5 * z * z)
    w[0] *= 0.5
    w[-1] *= 0.5
    w /= w.sum()
    how = f"quadrature, {quad_points} points on ±{QUAD_REACH:g} sigma"
    jitter = {lanes[0][:2]: z * lanes[0][2]}
    n = len(z)
    lanes_out = None
    s1 = s2 = None
    bad = 0
    for p in range(points):
        for lo in range(0, n, CHUNK):
            hi = min(n, lo + CHUNK)
            inputs = {}
            for name, v in base.items():
                col = v[:, min(p, v.shape[1] - 1)]
                inputs[name] = np.array([col[i] + jitter.get((name, i), np.zeros(n))[lo:hi]
                                         for i in range(len(col))])
            f = evaluate(dag, inputs, hi - lo)  # (lanes, chunk)
            if s1 is None:
                lanes_out = f.shape[0]
                s1, s2 = np.zeros((lanes_out, points)), np.zeros((lanes_out, points))
            bad += int((~np.isfinite(f)).sum())
            s1[:, p] += f @ w[lo:hi]
            s2[:, p] += (f * f) @ w[lo:hi]
    nan_share = bad / (lanes_out * n * points)
    mean = s1
    var = np.maximum(s2 - mean * mean, 0.0)
    return Truth(mean, np.sqrt(var), None, how, nan_share, "of the samples")


def vec(v) -> str:
    """One number, or a parenthesised list for a vector's lanes."""
    return fmt(v[0]) if len(v) == 1 else "(" + ", ".join(fmt(x) for x in v) + ")"


def _err(v: np.ndarray) -> str:
    def one(x):
        return "nan" if not np.isfinite(x) else f"{x:+.2e}"
    return one(v[0]) if len(v) == 1 else "(" + ", ".join(one(x) for x in v) + ")"


def table(rs: list[Row], t: Truth | None, marked: str) -> str:
    """The side-by-side table at one point (column 0 of every array)."""
    head = ["rule", "mean", "std", "mean error", "std error"]
    body = []
    for r in rs:
        label = r.label + (" *" if r.label == marked else "")
        if r.error:
            body.append([label, f"(not applicable: {r.error})", "", "", ""])
            continue
        m, s = r.mean[:, 0], r.std[:, 0]
        e1 = _err(m - t.mean[:, 0]) if t else ""
        e2 = _err(s - t.std[:, 0]) if t else ""
        body.append([label, vec(m), vec(s), e1, e2])
    if t is not None:
        body.append(["truth", vec(t.mean[:, 0]), vec(t.std[:, 0]),
                     "" if t.stderr is None else f"± {vec(t.stderr[:, 0])}", ""])
    widths = [max(len(row[i]) for row in [head] + body if not row[1].startswith("(not"))
              for i in range(5)]
    lines = []
    for row in [head] + body:
        if row[1].startswith("(not"):
            lines.append(f"{row[0]:<{widths[0]}}  {row[1]}")
        else:
            lines.append("  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip())
    if t is not None:
        note = f"truth: {t.how}"
        if t.nan_share:
            note += f"; warning: {100 * t.nan_share:.2g}% {t.nan_of} are NaN or infinite"
        lines.append(note)
    return "\n".join(lines)


def report(session, dag: Dag, means: dict, sigmas: dict) -> str:
    """The table for the session's rule choices: every rule (or only the chosen ones)."""
    rs = rows(dag, means, sigmas, session.schedule(dag) if session.custom() else None,
              only_current=not session.show_all, chosen=str(session.default))
    return table(rs, truth(dag, means, sigmas, session.truth_samples), session.marked())
