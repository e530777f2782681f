"""`shd tune`'s progress bar counts what this run evaluates: a resumed search replays its
archive in moments, and the bar once showed that as "1091201 variant/s"."""
import re
import time

from shd_cli.tune import BarUI
from shd_tuner.search import Progress


def test_a_resumed_search_shows_the_rate_of_new_evaluations_only(capsys):
    ui = BarUI()
    ui.progress(Progress("ours", 0, 20, 0, 0, None, 0, 800))
    ui.progress(Progress("ours", 5, 20, 400, 0, 0.05, 7, 800))  # 400 replayed at once
    time.sleep(0.5)
    ui.progress(Progress("ours", 5, 20, 402, 2, 0.05, 7, 800))  # 2 new in half a second
    ui.close()
    err = capsys.readouterr().err
    rates = [float(r) for r in re.findall(r"([0-9.]+)variant/s", err)]
    assert rates and max(rates) < 20, (rates, err[-300:])  # about 4 a second, not ~1000s
    assert "402/800" in err
