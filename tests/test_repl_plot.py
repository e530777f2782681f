"""The REPL's :plot, which draws with matplotlib (the plot extra)."""
import re

import pytest

pytest.importorskip("matplotlib")

from helpers import repl  # noqa: E402


def test_plot_writes_a_png(tmp_path):
    png = tmp_path / "fig" / "smooth.png"
    out, err, rc = repl(f"x ~ 0.3 ± 0.25\nfract(x * 2.0)\n:plot x -1 1 {png}\n")
    assert rc == 0, err
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    m = re.search(r"gaussian ([0-9.e+-]+)", out.splitlines()[-1])
    assert m and float(m.group(1)) < 0.01  # the gaussian fract curve follows the truth
    assert float(re.search(r"exact ([0-9.e+-]+)", out).group(1)) > 0.1
