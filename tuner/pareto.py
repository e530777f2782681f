"""Pareto frontiers over (time, error), both minimised
(docs/benchmark.md#the-genetic-search-in-brief, "Frontier").

Points are sorted by (time, error, id) with NaN as +inf; the first finite point is kept,
then every point whose error is strictly below the last kept one. Ranks come from peeling
frontiers off repeatedly: rank 0 is the frontier, rank 1 the frontier of the rest, and so on.
Points that are not finite in both objectives get the rank after all finite ones.
"""
from __future__ import annotations

import math
from typing import Sequence


def _key(p: tuple[float, float, int]) -> tuple[float, float, int]:
    t, e, i = p
    return (math.inf if math.isnan(t) else t, math.inf if math.isnan(e) else e, i)


def frontier(points: Sequence[tuple[float, float, int]]) -> list[int]:
    """The ids of the frontier members of (time, error, id) points, fastest first."""
    kept: list[int] = []
    best = math.inf
    for t, e, i in sorted(map(_key, points)):
        if not (math.isfinite(t) and math.isfinite(e)):
            continue
        if not kept or e < best:
            kept.append(i)
            best = e
    return kept


def ranks(points: Sequence[tuple[float, float, int]]) -> dict[int, int]:
    """Pareto rank of every id (0 = on the frontier)."""
    left = {p[2]: p for p in points}
    out: dict[int, int] = {}
    rank = 0
    while left:
        front = frontier(list(left.values()))
        if not front:
            for i in left:
                out[i] = rank
            break
        for i in front:
            out[i] = rank
            del left[i]
        rank += 1
    return out


def curve_time_at(error: float, curve: Sequence[tuple[float, float, int]]) \
        -> tuple[float, bool] | None:
    """The time a baseline's curve of (time, error, samples) points needs for `error`,
    log-log interpolated between the two points (by sample count) that bracket it, and
    whether that is exact (False: the error is below the whole curve, and the time of its
    most accurate point is a lower bound). None for an empty curve."""
    if not curve:
        return None
    pts = sorted(curve, key=lambda x: x[2])
    if error >= pts[0][1]:
        return pts[0][0], True
    for (t0, e0, _), (t1, e1, _) in zip(pts, pts[1:]):
        if e1 <= error <= e0:
            if e0 == e1:
                return t0, True
            w = (math.log(e0) - math.log(error)) / (math.log(e0) - math.log(e1))
            return math.exp(math.log(t0) + w * (math.log(t1) - math.log(t0))), True
    if error < min(e for _, e, _ in pts):
        return max(t for t, _, _ in pts), False
    ok = [t for t, e, _ in pts if e <= error]  # a non-monotone curve: the fastest good point
    return (min(ok), True) if ok else None


def frontier_time_at(error: float, curves: Sequence[Sequence[tuple[float, float, int]]]) \
        -> tuple[float, bool] | None:
    """The supersampling frontier's time for `error`: the fastest of the curves (each
    interpolated by curve_time_at) that reach it; if none does, the lowest of their bounds."""
    got = [r for r in (curve_time_at(error, c) for c in curves) if r is not None]
    exact = [t for t, ok in got if ok]
    if exact:
        return min(exact), True
    return (min(t for t, _ in got), False) if got else None
