"""`shd tune` end to end on a tiny frame: every report file, resuming, refusing to overwrite,
and the command line's errors."""
import json
import statistics

import pytest

from helpers import CHECKER, TINY, copy_tune, tiny
from shd_cli import main

pytestmark = pytest.mark.xdist_group("tune_e2e")  # one worker: the module fixture `tuned`


@pytest.fixture(scope="module")
def tuned(tiny_tune_master, tmp_path_factory):
    return copy_tune(tiny_tune_master, tmp_path_factory.mktemp("tune") / "checker")


@pytest.mark.gcc
def test_frame_times_are_medians_of_interleaved_rounds_and_the_report_opens_with_crops(tuned):
    data = json.loads((tuned / "frontier.json").read_text())
    rows = [data["plain"], *data["supersampling"], *data["ours"]]
    for row in rows:
        runs = row["frame_ms_runs"]
        assert len(runs) == data["frame"]["repeats"]
        assert row["frame_ms"] == pytest.approx(statistics.median(runs))
        assert len(row["frame_ms_threads_runs"]) == len(runs)
    crops = data["crops"]
    assert set(crops["images"]) == {"plain", "ours_star", "ss_star", "truth"}
    x, y, w, h = crops["box"]
    assert w == h and 0 <= x <= data["frame"]["width"] - w and 0 <= y <= data["frame"]["height"] - h
    for path in crops["images"].values():
        assert (tuned / path).is_file()
    html = (tuned / "report.html").read_text()
    intro, crop, headline = (html.index(k) for k in ('class="intro"', "crop-plain.png",
                                                      "<h2>Headline"))
    assert intro < crop < headline
    assert "low-discrepancy pattern" in html[intro:crop]


def test_the_crop_is_where_the_plain_image_differs_most():
    import numpy as np

    from shd_tuner.crops import aliasing_box

    truth = np.zeros((30, 40, 3))
    plain = truth.copy()
    plain[12:18, 25:31] = 1.0  # a 6x6 patch of error
    assert aliasing_box(plain, truth, 6) == (25, 12)


@pytest.mark.gcc
def test_tune_writes_every_report_file(tuned):
    for name in ("tune.json", "archive.jsonl", "frontier.json", "time_error.png",
                 "rule_usage.json", "report.html"):
        assert (tuned / name).is_file(), name
    data = json.loads((tuned / "frontier.json").read_text())
    assert data["ours"] and data["dorn"] and len(data["supersampling"]) == 5
    assert data["plain"]["ok"] and data["plain"]["frame_ms"] > 0
    for row in data["ours"] + data["dorn"]:
        assert (tuned / row["schedule"]).is_file() and (tuned / row["image"]).is_file()
        assert set(row["errors"]) == {"0.1", "0.4", "0.7"} and set(row["transfer_errors"])
        assert row["ratio"] == pytest.approx(row["frame_ms"] / data["plain"]["frame_ms"])
    # the frontier is a frontier: faster members have higher error
    errs = [r["error"] for r in data["ours"]]
    assert errs == sorted(errs, reverse=True)
    for row in data["supersampling"]:
        assert (tuned / row["image"]).is_file()
    # both kinds of supersampling, N = 2..32: the pattern (the baseline) and paper-style
    assert [(r["samples"], r["pattern"]) for r in data["supersampling"]] == \
        [(n, "lattice") for n in (2, 4, 8, 16, 32)]
    assert [(r["samples"], r["pattern"]) for r in data["paper_supersampling"]] == \
        [(n, "random") for n in (2, 4, 8, 16, 32)]
    assert all(r["label"].endswith("paper-style") for r in data["paper_supersampling"])
    assert set(data["headline"]["paper_speedups"]) == {"2", "4", "8", "16", "32"}
    # each ground truth's own error is recorded, and whether it resolves the errors shown
    frame = data["frame"]
    assert set(frame["truth_rmse"]) == {f"p{p} t{t}" for p in (1, 2) for t in ("0.1", "0.4", "0.7")}
    assert all(0 < v < 0.05 for v in frame["truth_rmse"].values())
    assert frame["truth_resolves"] == (max(frame["truth_rmse"].values())
                                       <= frame["smallest_error"] / 5)
    assert 0 < data["tuning_set"]["truth_rmse"] < 0.05
    # the Dorn search used only exact and dorn, and it ran first (ours starts from its
    # frontier; with this population the 4 uniform individuals leave no room for that)
    recs = [json.loads(x) for x in (tuned / "archive.jsonl").read_text().splitlines()]
    for r in recs:
        if r["search"] == "dorn":
            assert set(r["genome"].split(",")) <= {"e", "d"}
    assert [r["search"] for r in recs] == sorted((r["search"] for r in recs),
                                                  key=lambda name: name != "dorn")
    html = (tuned / "report.html").read_text()
    assert "Failures" in html and "ours #" in html
    stats = data["search"]["ours"]
    assert stats["evaluated"] >= 4 and stats["per_minute"] > 0


@pytest.mark.gcc
def test_tune_resumes_without_redoing_work(tuned, capsys):
    before = (tuned / "archive.jsonl").read_text().splitlines()
    rc = main(["tune", CHECKER, "--scene", "plane", *TINY, "-o", str(tuned)])
    assert rc == 0
    assert (tuned / "archive.jsonl").read_text().splitlines() == before  # all replayed
    assert not (tuned / "measured").exists()  # frames are kept as PNG only, not as arrays
    data = json.loads((tuned / "frontier.json").read_text())
    assert all((tuned / r["image"]).is_file() for r in data["ours"] + data["supersampling"])
    state = json.loads((tuned / "tune.json").read_text())
    assert len(state["sessions"]) == 2 and state["sessions"][1]["new"]["ours"] == 0


@pytest.mark.gcc
@pytest.mark.slow
def test_more_generations_extend_the_search(tiny_tune):
    """A third generation extends the same search (the default run's tunes stop at two: each
    new variant costs a compile)."""
    before = (tiny_tune / "archive.jsonl").read_text().splitlines()
    rc = main(["tune", CHECKER, "--scene", "plane", *tiny(generations=3), "-o", str(tiny_tune)])
    assert rc == 0
    after = (tiny_tune / "archive.jsonl").read_text().splitlines()
    assert after[:len(before)] == before and len(after) > len(before)


@pytest.mark.gcc
def test_tune_refuses_a_directory_of_another_tune(tuned, capsys):
    rc = main(["tune", CHECKER, "--scene", "plane", "--parallax", "ripples", *TINY,
               "-o", str(tuned)])
    assert rc == 1
    assert "holds a tune of another program" in capsys.readouterr().err
    rc = main(["tune", CHECKER, "--scene", "plane", *tiny(population=6), "-o", str(tuned)])
    assert rc == 1
    assert "holds a tune with different population;" in capsys.readouterr().err


def test_tune_never_touches_a_foreign_directory(tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    rc = main(["tune", CHECKER, "--scene", "plane", *TINY, "-o", str(out)])
    err = capsys.readouterr().err
    assert rc == 1 and "not a shd tune directory" in err and "Traceback" not in err
    assert [p.name for p in out.iterdir()] == ["notes.txt"]


@pytest.mark.parametrize("args, code, message", [
    (["--size", "0x3"], 2, "--size"),
    (["--population", "2"], 2, "--population must be from 4 to 10000, got 2"),
    (["--minutes", "-1"], 2, "--minutes must be a positive number"),
    (["--dorn-share", "1.5"], 2, "--dorn-share"),
    (["--executor", "ftp://x"], 1, "tcp://"),
])
def test_tune_usage_errors(tmp_path, capsys, args, code, message):
    rc = main(["tune", CHECKER, "--quiet", *args, "-o", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == code and message in err and "Traceback" not in err


def test_tune_missing_shader(tmp_path, capsys):
    rc = main(["tune", str(tmp_path / "nope.shd"), "-o", str(tmp_path / "o")])
    assert rc == 1 and "no such file" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


@pytest.mark.gcc
@pytest.mark.parametrize("how", ["SIGTERM", "Ctrl-C", "SIGKILL"])
def test_a_terminated_tune_leaves_no_processes_and_resumes(tmp_path, how):
    """kill, Ctrl-C at a terminal (SIGINT to the whole process group) and kill -9: no
    traceback, no process left, and a resume keeps every variant measured before."""
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "killed"
    # 20 generations, so the tune cannot finish before the signal (it is sent in generation
    # 2); generations are not part of a tune's identity, so the resume below can stop at 1
    args = [*tiny(generations=20, repeats=1), "--no-dorn"]
    # a shell starts background jobs with SIGINT ignored and Python keeps it so (as a program
    # should); a terminal's Ctrl-C reaches a foreground tune, so give it the default action
    interactive = ("import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_DFL); "
                   "os.execv(sys.executable, [sys.executable, *sys.argv[1:]])")
    cmd = [sys.executable, "-c", interactive, "-m", "shd_cli", "tune", CHECKER,
           "--scene", "plane", *args, "-o", str(out)]
    proc = subprocess.Popen(cmd, start_new_session=True, stderr=subprocess.PIPE, text=True)
    archive = out / "archive.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if archive.exists() and archive.read_text().count("\n") >= 2:
            break
        time.sleep(0.05)
    assert proc.poll() is None, proc.stderr.read()
    if how == "Ctrl-C":
        os.killpg(proc.pid, signal.SIGINT)
    else:
        proc.send_signal(getattr(signal, how))
    _, err = proc.communicate(timeout=60)
    code, said = {"SIGTERM": (143, "terminated"), "Ctrl-C": (130, "interrupted"),
                  "SIGKILL": (-9, "")}[how]
    assert proc.returncode == code and said in err and "Traceback" not in err
    for _ in range(100):  # every worker of the tune (same process group) is gone
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.1)
    else:
        pytest.fail("processes of the terminated tune are still running")
    kept = archive.read_text().splitlines()
    assert len(kept) >= 2
    # resumed to the end of generation 1 (its variants replay: no new compile) and re-measured
    done = [*tiny(generations=1, repeats=1), "--no-dorn"]
    assert main(["tune", CHECKER, "--scene", "plane", *done, "-o", str(out)]) == 0
    assert archive.read_text().splitlines()[:len(kept)] == kept
    assert json.loads((out / "frontier.json").read_text())["ours"]


def test_a_compiler_bug_in_one_variant_is_a_recorded_failure():
    """An internal error while lowering one genome is a failed fitness with the reason,
    not the end of the tune."""
    from concurrent.futures import ThreadPoolExecutor

    from shd_tuner.evaluate import CEvaluator

    class Broken:
        def variant(self, genome):
            raise AssertionError("boom")

    with ThreadPoolExecutor(1) as ex:
        (fit,) = CEvaluator(problem=Broken(), executor=ex).evaluate([()])
    assert not fit.ok and "internal error in shd" in fit.reason and "boom" in fit.reason
