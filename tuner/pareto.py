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
