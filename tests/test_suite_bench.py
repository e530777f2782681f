"""The benchmark-suite scripts: combinations, the runner, the headline metrics and the summary."""
import json
import math
import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))

import suite  # noqa: E402
import suite_metrics as m  # noqa: E402
import suite_summary  # noqa: E402
from shd_tuner.pareto import curve_time_at  # noqa: E402
from suite_common import Combo, finished, named_set  # noqa: E402

RESULTS = ROOT / "results" / "tune"


def test_combinations_parse_and_the_sets_have_the_right_size():
    c = Combo.parse("color_circles_bumps@saddle")
    assert (c.shader, c.parallax, c.geometry) == ("color_circles", "bumps", "saddle")
    assert c.name == "color_circles_bumps@saddle" and c.slug == "color_circles-saddle-bumps"
    assert c.source.is_file()
    assert len(named_set("plane")) == 21 and len(named_set("figure7")) == 14
    assert len(set(named_set("all"))) == 63
    assert {c.geometry for c in named_set("figure7")} == {"sphere", "saddle"}
    for bad in ("bricks@plane", "bricks_none", "bricks_none@cube", "wood_none@plane"):
        with pytest.raises(ValueError, match="SHADER_PARALLAX@GEOMETRY"):
            Combo.parse(bad)


def test_the_runner_selects_filters_and_dry_runs(tmp_path, capsys):
    args = suite.parse_args(["--set", "figure7", "--combo", "fire_none@plane", "--geometry",
                             "saddle", "--geometry", "plane"])
    picked = suite.select(args)
    assert len(picked) == 8 and picked[-1].name == "fire_none@plane"
    assert all(c.geometry in ("saddle", "plane") for c in picked)
    # a finished combination is listed as done
    done = tmp_path / "checkerboard-plane-none"
    done.mkdir()
    (done / "frontier.json").write_text("{}")
    rc = suite.main(["--combo", "checkerboard_none@plane", "--combo", "bricks_none@plane",
                     "--size-for", "bricks=240x160", "-o", str(tmp_path), "--dry-run"])
    out = capsys.readouterr().out
    assert rc == 0 and "1 already done, 1 to tune" in out
    assert "bricks_none@plane" in out and "240x160" in out
    assert not (tmp_path / "logs").exists()


@pytest.mark.parametrize("argv,msg", [
    (["--combo", "nope"], "not a combination"),
    (["--size-for", "bricks:240x160"], "SHADER=WxH"),
    (["--minutes", "0"], "--minutes"),
])
def test_the_runner_refuses_bad_options(argv, msg, tmp_path, capsys):
    assert suite.main([*argv, "-o", str(tmp_path / "o"), "--dry-run"]) == 2
    assert msg in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def _curve(points):
    return {"supersampling": [{"samples": n, "ok": True, "frame_ms": t, "error": e}
                              for n, t, e in points]}


def test_supersampling_time_is_interpolated_log_log():
    # T = 10 N and E = 0.2 / sqrt(N): log T is linear in log E, so the interpolation is exact
    pts = [(n, 10.0 * n, 0.2 / math.sqrt(n)) for n in (2, 4, 8, 16, 32)]
    curve = m.ss_curve(_curve(pts))
    for n in (3.0, 5.5, 11.0, 20.0):
        t, exact = curve_time_at(0.2 / math.sqrt(n), curve)
        assert exact and t == pytest.approx(10.0 * n, rel=1e-9)
    assert curve_time_at(0.5, curve) == (20.0, True)  # above the curve: SS2's time
    t, exact = curve_time_at(0.001, curve)
    assert (t, exact) == (320.0, False)  # below SS32: a lower bound, flagged


def _row(i, ms, err):
    return {"id": i, "ok": True, "frame_ms": ms, "error": err, "ratio": ms / 10.0}


def test_speedup_dorn_ratio_and_spread_follow_their_definitions():
    pts = [(n, 10.0 * n, 0.2 / math.sqrt(n)) for n in (2, 4, 8, 16, 32)]
    data = {**_curve(pts), "ours": [_row(1, 12.0, 0.12), _row(2, 30.0, 0.06),
                                    _row(3, 90.0, 0.03)],
            "dorn": [_row(7, 11.0, 0.15), _row(8, 40.0, 0.09)], "headline": {"ours_star": 3}}
    s8 = m.speedup(data, 8)  # E(SS8) = 0.0707: the fastest variant under it is #2 (0.06)
    assert s8["variant"] == 2 and not s8["bound"]
    assert s8["value"] == pytest.approx(10.0 * (0.2 / 0.06) ** 2 / 30.0)
    assert s8["strict"] == pytest.approx(80.0 / 30.0)
    assert m.speedup(data, 32)["value"] is None or m.speedup(data, 32)["bound"]
    d = m.dorn_ratio(data)  # Dorn* is #8 at 40 ms; our best no slower is #2
    assert d["dorn"] == 8 and d["ours"] == 2 and d["value"] == pytest.approx(0.06 / 0.09)
    assert m.dorn_beaten(data) == 0.5  # at 11 ms we have nothing; at 40 ms we win
    sp = m.spread([4.0, None, 8.0], "min")
    assert sp == {"median": 4.0, "worst": 0.0, "missing": 1, "count": 3}
    assert m.spread([0.5, None], "max")["worst"] == math.inf


def test_the_summary_is_written_from_result_directories(tmp_path):
    out = tmp_path / "suite"
    for name in ("checkerboard-plane-none", "bricks-plane-none"):
        src = RESULTS / name
        (out / name).mkdir(parents=True)
        for f in ("frontier.json", "tune.json", "rule_usage.json", "rule_usage.md"):
            shutil.copyfile(src / f, out / name / f)
    assert [c.name for c, _ in finished(out)] == ["bricks_none@plane", "checkerboard_none@plane"]
    dest = tmp_path / "results"
    assert suite_summary.main([str(out), "-o", str(dest), "--note", "how it ran"]) == 0
    text = (dest / "README.md").read_text()
    data = json.loads((RESULTS / "bricks-plane-none" / "frontier.json").read_text())
    star = m.ours_star(data)
    assert f"{star['frame_ms']:.1f} ({star['ratio']:.2f}x), {star['error']:.4f}" in text
    for heading in ("## Headline ratios", "## Figure 5", "Beside the paper's Figure 5",
                    "## Camera path 2", "## Rule usage", "## The searches", "how it ran",
                    "(only 2 of 21 finished)"):
        assert heading in text, heading
    # the goals, each with its measured value and verdict; no bumps combination ran here
    assert "plane, median speed-up at SS8's error ≥ 5x:" in text
    assert "every bumps combination" not in text and "curved (sphere, saddle)" not in text
    assert "lower error than Dorn\\* at its time on every combination:" in text
    assert "Not run yet" in text
    # a transfer result in the shape bench/suite_transfer.py writes it
    (out / "transfer").mkdir()
    (out / "transfer" / "bricks-plane-none--to-sphere.json").write_text(json.dumps({
        "source": {"combo": "bricks_none@plane", "geometry": "plane"},
        "target": {"combo": "bricks_none@sphere", "geometry": "sphere"},
        "coverage": {"matched": 30, "genes": 80, "value": 0.375},
        "rows": [{"label": f"Ours* #{star['id']}", "frame_ms": 250.0, "ratio": 1.5,
                  "error": 0.031, "native_best_error_at_time": 0.029,
                  "native_ours_star": {"id": 3, "frame_ms": 240.0, "error": 0.028}}]}))
    assert suite_summary.main([str(out), "-o", str(dest)]) == 0
    text = (dest / "README.md").read_text()
    assert (f"| bricks_none@plane → sphere | 38% | Ours* #{star['id']} | 250.0 (1.50x) | 0.0310 "
            "| 0.0290 | 240.0, 0.0280 |") in text
    summary = json.loads((dest / "summary.json").read_text())
    assert set(summary["per_combination"]) == {"bricks_none@plane", "checkerboard_none@plane"}
    assert (dest / "runs" / "bricks-plane-none" / "frontier.json").is_file()


def test_the_summary_refuses_missing_or_empty_directories(tmp_path, capsys):
    assert suite_summary.main([str(tmp_path / "nope"), "-o", str(tmp_path / "r")]) == 2
    assert "no such directory" in capsys.readouterr().err
    assert suite_summary.main([str(tmp_path), "-o", str(tmp_path / "r")]) == 2
    assert "no finished combination" in capsys.readouterr().err


@pytest.mark.gcc
def test_the_runner_tunes_records_and_then_skips(tmp_path, capsys):
    tiny = ["--", "--points", "200", "--truth-samples", "48", "--population", "4",
            "--generations", "1", "--repeats", "1", "--workers", "1"]
    argv = ["--combo", "checkerboard_none@plane", "--size", "40x24", "--minutes", "0.3",
            "-o", str(tmp_path), *tiny]
    assert suite.main(argv) == 0
    assert "done in" in capsys.readouterr().out
    data = json.loads((tmp_path / "checkerboard-plane-none" / "frontier.json").read_text())
    assert data["frame"]["width"] == 40 and data["ours"]
    log = [json.loads(x) for x in (tmp_path / "suite.jsonl").read_text().splitlines()]
    assert len(log) == 1 and log[0]["exit"] == 0 and log[0]["combo"] == "checkerboard_none@plane"
    assert "--points" in log[0]["command"]
    assert suite.main(argv) == 0
    assert "1 already done, 0 to tune" in capsys.readouterr().out
