"""The headline ratios of the benchmark summary, computed from one tune's frontier.json.

Definitions (all on the re-measured frontiers: frame time single-threaded at t = 0.4, error the
mean over the held-out frames of path 1):

- **Speed-up against the supersampling frontier at SS_N's error** (SSF4, SSF8, SSF16): at the
  error E of SS_N (the sample pattern), T_frontier(E) / T(the fastest variant of ours with
  error <= E); the frontier's time is the faster of both kinds of supersampling (pattern and
  paper-style) at E, each interpolated log-log (tuner.pareto.frontier_time_at).
- **Speed-up over SS at SS_N's error** (N = 4, 8, 16; of either kind separately): take the fastest variant of ours whose
  error is at most E(SS_N); the speed-up is T_SS(e) / T(variant), where T_SS(e) is the time
  supersampling needs for the variant's own error e, interpolated log-log between the two
  measured SS points that bracket e. Below SS32's error (outside the measured curve) T_SS is
  taken as T(SS32), which understates the speed-up; the row says so. None when no variant of
  ours reaches E(SS_N).
- **Error relative to Dorn at equal time:** Dorn\\* is Dorn's lowest-error variant (time T_D,
  error E_D); ours at T_D is the lowest error among our variants no slower than T_D. The ratio
  E_ours(T_D) / E_D is below 1 when we beat Dorn's best at its own time.
- **Dorn points beaten:** the share of Dorn's frontier points (t, e) for which a variant of ours
  with time <= t has error < e.
"""
from __future__ import annotations

import math
import statistics

from shd_tuner.pareto import curve_time_at, frontier_time_at

SPEEDUP_AT = (4, 8, 16)


def _ok(rows: list[dict]) -> list[dict]:
    return [r for r in rows if r.get("ok") and r.get("frame_ms") and r.get("error") is not None]


def ss_curve(data: dict, key: str = "supersampling") -> list[tuple[float, float, int]]:
    """(time ms, error, samples) of one kind of supersampling (`supersampling`: the sample
    pattern; `paper_supersampling`: independent jitters), by sample count."""
    return sorted(((r["frame_ms"], r["error"], r["samples"]) for r in _ok(data.get(key) or [])),
                  key=lambda x: x[2])


def ssf_speedup(data: dict, n: int) -> dict | None:
    """The speed-up against the supersampling frontier at the error E of the pattern's SS_n:
    T_frontier(E) / T(the fastest variant of ours with error <= E), the frontier being the
    faster of both kinds of supersampling at E, each curve interpolated log-log."""
    curve = ss_curve(data)
    target = next((e for _, e, s in curve if s == n), None)
    if target is None:
        return None
    good = [r for r in _ok(data["ours"]) if r["error"] <= target]
    if not good:
        return {"n": n, "target": target, "value": None, "variant": None}
    v = min(good, key=lambda r: r["frame_ms"])
    t_f, _ = frontier_time_at(target, [curve, ss_curve(data, "paper_supersampling")])
    return {"n": n, "target": target, "value": t_f / v["frame_ms"], "variant": v["id"]}


def speedup(data: dict, n: int, key: str = "supersampling") -> dict | None:
    """The speed-up over one kind of supersampling at the error of its SS_n (see the module
    doc)."""
    curve = ss_curve(data, key)
    target = next((e for _, e, s in curve if s == n), None)
    if target is None:
        return None
    good = [r for r in _ok(data["ours"]) if r["error"] <= target]
    if not good:
        return {"n": n, "target": target, "value": None, "variant": None, "bound": False}
    v = min(good, key=lambda r: r["frame_ms"])
    t_ss, exact = curve_time_at(v["error"], curve)
    return {"n": n, "target": target, "value": t_ss / v["frame_ms"], "variant": v["id"],
            "bound": not exact, "strict": next(t for t, _, s in curve if s == n) / v["frame_ms"]}


def best_at_time(rows: list[dict], t: float) -> dict | None:
    """The lowest-error row no slower than t."""
    ok = [r for r in _ok(rows) if r["frame_ms"] <= t]
    return min(ok, key=lambda r: r["error"]) if ok else None


def dorn_star(data: dict) -> dict | None:
    ok = _ok(data["dorn"])
    return min(ok, key=lambda r: r["error"]) if ok else None


def frontier_star(data: dict, search: str) -> dict | None:
    """The frontier row of the headline's pick for `search` (ours_star, dorn_star)."""
    want = data["headline"].get(f"{search}_star")
    return next((r for r in data.get(search, []) if r["id"] == want), None)


def ours_star(data: dict) -> dict | None:
    return frontier_star(data, "ours")


def ss_star(data: dict) -> dict | None:
    want = data["headline"].get("ss_star")
    return next((r for r in data["supersampling"] if r["samples"] == want), None)


def dorn_ratio(data: dict) -> dict | None:
    """Our error at Dorn*'s time over Dorn*'s error (below 1: we win)."""
    d = dorn_star(data)
    if d is None:
        return None
    o = best_at_time(data["ours"], d["frame_ms"])
    return {"dorn": d["id"], "dorn_ms": d["frame_ms"], "dorn_error": d["error"],
            "ours": None if o is None else o["id"],
            "ours_error": None if o is None else o["error"],
            "value": None if o is None else o["error"] / d["error"]}


def dorn_beaten(data: dict) -> float | None:
    pts = _ok(data["dorn"])
    if not pts:
        return None
    won = 0
    for d in pts:
        o = best_at_time(data["ours"], d["frame_ms"])
        won += o is not None and o["error"] < d["error"]
    return won / len(pts)


def headline(data: dict) -> dict:
    """Every ratio of one combination, as plain numbers (None where undefined)."""
    return {"speedup": {n: speedup(data, n) for n in SPEEDUP_AT},
            "ssf": {n: ssf_speedup(data, n) for n in SPEEDUP_AT},
            "paper": {n: speedup(data, n, "paper_supersampling") for n in SPEEDUP_AT},
            "old_baseline": old_baseline(data),
            "dorn": dorn_ratio(data), "dorn_beaten": dorn_beaten(data)}


def old_baseline(data: dict) -> bool:
    """Whether a result predates the sample patterns: its supersampling rows are independent
    jitters (no `pattern` recorded), so its SS_N are the paper-style baseline."""
    rows = data.get("supersampling") or []
    return bool(rows) and all("pattern" not in r for r in rows)


def spread(values: list[float | None], worst: str) -> dict:
    """Median and worst case over combinations; a missing value (None) counts as the worst
    possible (0 for a speed-up, +inf for an error ratio) and is counted."""
    bad = 0.0 if worst == "min" else math.inf
    vals = [bad if v is None else v for v in values]
    if not vals:
        return {"median": None, "worst": None, "missing": 0, "count": 0}
    return {"median": statistics.median(vals), "worst": (min if worst == "min" else max)(vals),
            "missing": sum(v is None for v in values), "count": len(vals)}
