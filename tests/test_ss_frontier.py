"""The supersampling frontier (tuner/pareto.py) and the headline speed-ups against it
(tuner/tune.py headline, bench/suite_metrics.py ssf_speedup)."""
import math
import sys
from pathlib import Path

import pytest

from shd_tuner.pareto import curve_time_at, frontier_time_at
from shd_tuner.tune import headline

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))
import suite_metrics  # noqa: E402


def _rows(points, pattern):
    return [{"ok": True, "samples": n, "frame_ms": t, "error": e, "pattern": pattern}
            for n, t, e in points]


PATTERN = _rows([(2, 20.0, 0.08), (4, 40.0, 0.05), (8, 80.0, 0.03), (16, 160.0, 0.02)], "lattice")
PAPER = _rows([(2, 60.0, 0.10), (4, 120.0, 0.07), (8, 240.0, 0.05), (16, 480.0, 0.035)], "random")
OURS = [{"ok": True, "id": 1, "frame_ms": 10.0, "error": 0.06},
        {"ok": True, "id": 2, "frame_ms": 30.0, "error": 0.04}]


def _curve(rows):
    return [(r["frame_ms"], r["error"], r["samples"]) for r in rows]


def test_a_curve_is_interpolated_log_log_and_bounded_below_its_last_point():
    c = _curve(PATTERN)
    t, exact = curve_time_at(0.04, c)  # between SS4 (40 ms, 0.05) and SS8 (80 ms, 0.03)
    w = math.log(0.05 / 0.04) / math.log(0.05 / 0.03)
    assert exact and t == pytest.approx(40.0 * 2.0 ** w)
    assert curve_time_at(0.5, c) == (20.0, True)  # above the curve: its fastest point
    assert curve_time_at(0.001, c) == (160.0, False)  # below: a lower bound
    assert curve_time_at(0.04, []) is None


def test_the_frontier_takes_the_faster_kind_at_each_error():
    a, b = _curve(PATTERN), _curve(PAPER)
    assert frontier_time_at(0.05, [a, b]) == (40.0, True)
    # a paper-style curve that is faster at some error wins there
    fast = [(10.0, 0.05, 2), (15.0, 0.045, 4)]
    assert frontier_time_at(0.045, [a, fast]) == (15.0, True)
    assert frontier_time_at(0.001, [a, b]) == (160.0, False)


def test_headline_speedups_are_against_the_frontier_and_paper_style_alone():
    h = headline(OURS, [], PATTERN, PAPER)
    # at SS4's error 0.05 ours needs 30 ms (error 0.04); the frontier there is SS4, 40 ms
    assert h["speedups"]["4"] == pytest.approx(40.0 / 30.0)
    assert h["speedups"]["2"] == pytest.approx(20.0 / 10.0)
    assert h["speedups"]["8"] is None  # ours never reaches 0.03
    # paper-style SS4 (120 ms at 0.07): ours at 0.07 takes 10 ms
    assert h["paper_speedups"]["4"] == pytest.approx(12.0)
    data = {"supersampling": PATTERN, "paper_supersampling": PAPER, "ours": OURS}
    assert suite_metrics.ssf_speedup(data, 4)["value"] == pytest.approx(40.0 / 30.0)
    assert suite_metrics.ssf_speedup(data, 8)["value"] is None
    assert not suite_metrics.old_baseline(data)
    old = {"supersampling": [{k: v for k, v in r.items() if k != "pattern"} for r in PAPER]}
    assert suite_metrics.old_baseline(old)
