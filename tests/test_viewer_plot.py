"""The live view's time-error plot (tuner/viewer.py), without a browser: its log-axis ticks."""
from __future__ import annotations

import math
import re

from shd_tuner.viewer import _svg_plot, log_ticks


def test_log_ticks_step_1_2_5_and_stay_inside_the_axis():
    assert log_ticks(math.log10(0.8), math.log10(60)) == [1, 2, 5, 10, 20, 50]
    # too narrow for two 1-2-5 ticks: every digit
    assert log_ticks(math.log10(2.2), math.log10(4.5)) == [3, 4]
    # too wide for 1-2-5: the powers of ten
    assert log_ticks(-4.2, 0.3) == [1e-4, 1e-3, 1e-2, 1e-1, 1]


def test_the_plot_labels_both_axes_with_ticks_at_the_points_scale():
    pts = [{"kind": "ours", "key": f"ours-{i}", "label": f"ours {i}", "ms": ms, "error": e}
           for i, (ms, e) in enumerate([(3.0, 0.05), (12.0, 0.02), (40.0, 0.008)])]
    svg = _svg_plot(pts, "ours-1")
    labels = re.findall(r'<text class="tick"[^>]*>([^<]+)</text>', svg)
    assert {"5", "10", "20"} <= set(labels) and {"0.01", "0.02"} <= set(labels), labels


def test_the_legend_names_only_the_kinds_the_plot_shows():
    pts = [{"kind": k, "key": f"{k}-1", "label": k, "ms": ms, "error": 0.05 / ms}
           for k, ms in (("ours", 2.0), ("ss", 4.0))]
    legend = re.findall(r'<text class="legend"[^>]*>([^<]+)</text>', _svg_plot(pts, None))
    assert legend == ["ours", "supersampling"]
