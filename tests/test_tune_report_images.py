"""report.html with its images and its time-error plot, and the plot itself: these need the
images extra (OpenImageIO writes the fake result's images) and the plot extra (matplotlib)."""
import json
import re

import numpy as np
import pytest

pytest.importorskip("OpenImageIO")
pytest.importorskip("matplotlib")

from report_pages import (PNG_MAGIC, XSS, all_images, block_matplotlib,  # noqa: E402
                          fake_frontier, measured, parse)
from shd_render.images import write_image  # noqa: E402
from shd_tuner.plot import plot_time_error  # noqa: E402
from shd_tuner.report import write_report  # noqa: E402


# ---------------------------------------------------------------------------------------------
# The plot

def test_plot_is_a_png_written_atomically(tmp_path):
    out = tmp_path / "plot" / "time_error.png"
    plot_time_error(fake_frontier(), out)
    assert out.read_bytes()[:8] == PNG_MAGIC
    assert [p.name for p in out.parent.iterdir()] == ["time_error.png"]  # no temp file left


def test_plot_with_nothing_measured(tmp_path):
    data = fake_frontier()
    data["plain"] = measured("plain", None, None, ok=False, reason="build error")
    data["ours"], data["dorn"], data["supersampling"] = [], [], []
    out = tmp_path / "empty.png"
    plot_time_error(data, out)
    assert out.read_bytes()[:8] == PNG_MAGIC


# ---------------------------------------------------------------------------------------------
# The report

@pytest.fixture
def result_dir(tmp_path):
    data = fake_frontier()
    (tmp_path / "frontier.json").write_text(json.dumps(data, indent=1))
    rng = np.random.default_rng(0)
    for rel in all_images(data):
        write_image(tmp_path / rel, rng.random((8, 12, 3)))
    for v in data["ours"] + data["dorn"]:
        p = tmp_path / v["schedule"]
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text("{}")
    return tmp_path


def test_report_contents(result_dir):
    data = fake_frontier()
    out = write_report(result_dir)
    assert out == result_dir / "report.html"
    src, page = parse(out)
    text = "".join(page.text)

    # every variant, every failure reason (escaped), nothing external, no script
    for v in [data["plain"], *data["supersampling"], *data["ours"], *data["dorn"]]:
        assert v["label"] in text
    assert "runtime error: signal 11 (SIGSEGV)" in text
    assert "timed out after 480 s" in text  # a failed re-measurement is a failure too
    assert XSS not in src and "<script" not in src
    assert "build error: &lt;script&gt;alert(&#x27;x&#x27;)&lt;/script&gt; &amp; co" in src
    assert f"build error: {XSS} & co" in text
    assert "Fake CPU &lt;X&gt; @ 3.0GHz &amp; friends" in src
    assert "script" not in page.tags and "link" not in page.tags

    # images and schedules by relative path, and they resolve inside the directory
    links = [s for s in page.srcs + page.hrefs]
    assert "time_error.png" in page.srcs
    for s in links:
        assert "://" not in s and not s.startswith("/"), s
        assert (result_dir / s).is_file(), s
    # truth, plain, the three stars, and every frontier variant
    shown = [data["truth_images"]["0.4"], data["plain"]["image"], "images/ss8.png"]
    shown += [v["image"] for v in data["ours"] + data["dorn"]]
    assert sorted(page.srcs) == sorted(shown + ["time_error.png"])
    assert page.srcs[:6] == ["time_error.png", "images/truth-t0.4.png", "images/plain.png",
                             "images/ours-12.png", "images/dorn-40.png", "images/ss8.png"]
    assert "schedules/ours-12.json" in page.hrefs and "schedules/dorn-40.json" in page.hrefs

    # nulls are dashes
    assert "None" not in text and not re.search(r"\bnull\b", text)
    assert "nan" not in text.lower().replace("nan count", "")
    rows = {r[0]: r for r in page.table("variants")[1:]}
    head = page.table("variants")[0]
    assert head[:4] == ["label", "frame ms (1 thread)", "frame ms (2 threads)", "ratio to plain"]
    assert head[4:7] == ["error t = 0.1", "error t = 0.4", "error t = 0.7"]
    r31 = rows["ours #31"]
    assert r31[head.index("transfer error (path 2)")] == "—"
    assert r31[head.index("mean error")] == "0.0360"
    ss32 = next(r for k, r in rows.items() if k.startswith("SS32"))
    assert ss32[1:4] == ["—", "—", "—"] and ss32[head.index("mean error")] == "—"
    assert rows["ours #12"][head.index("ratio to plain")] == "3.41 (3x)"
    assert rows["plain"][head.index("ratio to plain")] == "1.00 (1x)"
    assert rows["ours #27"][head.index("NaN count")] == "3"
    assert rows["ours #12"][head.index("schedule")] == "JSON"
    assert rows["plain"][head.index("schedule")] == "—"
    order = [r[0].split(" (")[0] for r in page.table("variants")[1:]]
    assert order == ["plain", "SS2", "SS4", "SS8", "SS16", "SS32",
                     "ours #3", "ours #12", "ours #27", "ours #31", "dorn #5", "dorn #40"]

    # headline rows and speed-ups are displayed as given
    hl = {r[0]: r for r in page.table("headline")[1:]}
    assert hl["Ours*"][1] == "ours #12" and hl["Dorn*"][1] == "dorn #40"
    assert hl["SS*"][1] == "SS8"
    head = page.table("speedups")[0]
    assert head[-2:] == ["speed-up", "paper-style speed-up"]
    sp = {r[0]: r[-2] for r in page.table("speedups")[1:]}
    assert sp == {"2": "1.4×", "4": "2.6×", "8": "11.2×", "16": "—", "32": "—"}
    assert {r[-1] for r in page.table("speedups")[1:]} == {"—"}  # no paper-style rows given

    # header and search statistics
    assert "480 × 320" in text and "abc1234" in text and "-std=c11 -O2" in text
    assert data["command"] in text
    search = {r[0]: r for r in page.table("search")[1:]}
    assert search["ours (all rules)"][1:] == ["40", "23 (20 + 3 extra)", "800", "640", "3",
                                              "8 min 32 s", "93.7"]

    # failures: the search failures and the failed re-measurement
    failures = page.table("failures")[1:]
    assert [(r[0], r[1]) for r in failures] == [("ours", "17"), ("dorn", "9"),
                                                ("supersampling", "SS32")]

    # rule usage: the files and the tables
    usage = json.loads((result_dir / "rule_usage.json").read_text())
    assert set(usage) == {"ours", "dorn"}
    assert usage["ours"]["picked"] == {"fastest": "ours #3", "median": "ours #12",
                                       "slowest": "ours #31"}
    assert usage["dorn"]["whole"]["gaussian"] == 0.0 and usage["dorn"]["whole"]["mc"] == 0.0
    assert usage["ours"]["star"] == pytest.approx(
        {"dorn": 0.15, "gaussian": 0.5, "mc": 0.15, "exact": 0.2})
    assert "| Ours* (ours #12) | 15% | 50% | 15% | 20% |" in (
        result_dir / "rule_usage.md").read_text()
    usage_rows = [r for c, rows in page.tables if c == "usage" for r in rows]
    assert ["Ours* (ours #12)", "15%", "50%", "15%", "20%"] in usage_rows

    assert (result_dir / "time_error.png").read_bytes()[:8] == PNG_MAGIC
    assert not [p for p in result_dir.iterdir() if p.name.startswith(".shd-")]


def test_report_without_matplotlib_still_written(result_dir, monkeypatch):
    block_matplotlib(monkeypatch)
    src, page = parse(write_report(result_dir))
    assert "no plot: the time–error plot needs matplotlib" in "".join(page.text)
    assert "time_error.png" not in page.srcs
    assert (result_dir / "rule_usage.json").is_file()
