"""Presampling (lang/presample.py): a smoothed program averaged over pattern samples of part
of the footprint. It estimates the same band-limited value as smoothing the whole footprint
(checked against closed forms), keeps its variance by the law of total variance, nests the
schedule's own Monte-Carlo groups, runs the same in the C backend as in the interpreter, and
round-trips through a schedule's JSON and the CLI."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from helpers import shd
from shd_backend_c import api as backend
from shd_lang.binding import Binding
from shd_lang.compile import compile_source
from shd_lang.interp import evaluate
from shd_lang.presample import split_sigmas
from shd_lang.rules.schedule import ChoiceError, Schedule
from shd_lang.variant import Choice, variant

SIN = "float main(float x) { return sin(3.0 * x); }"
BINDING = Binding(("x",), (("x", (0.4,)),))
XS = np.linspace(-1.0, 1.0, 9)


def smoothed_sin(mu, s):
    """E and Var of sin(3X), X ~ N(mu, s^2)."""
    k2 = 9.0 * s * s
    mean = math.exp(-k2 / 2.0) * np.sin(3.0 * mu)
    second = 0.5 * (1.0 - math.exp(-2.0 * k2) * np.cos(6.0 * mu))
    return mean, second - mean * mean


def run(src, schedule, variance=False, binding=BINDING, xs=XS):
    v = variant(compile_source(src), binding, Choice.smooth(schedule), seed=5, variance=variance)
    out = evaluate(v.dag, {"x": xs})
    return v, out


def test_the_split_keeps_the_footprints_variance():
    inner, outer = split_sigmas({"x": (0.4, 0.0)}, 0.25)
    assert inner["x"][0] ** 2 + outer["x"][0] ** 2 == pytest.approx(0.16)
    assert outer["x"] == (0.2, 0.0)


@pytest.mark.parametrize("share", [0.25, 0.5, 0.75])
def test_presampled_gaussian_sin_estimates_the_whole_footprints_smoothing(share):
    """sin's Gaussian rule is exact at any sigma, so averaging it over samples at sigma_s
    estimates E sin(3X) at the full sigma: the lattice's 1024 points leave < 1e-3 of error; the
    variance lane is the total variance (smoothed variance averaged, plus the means' spread)."""
    _, out = run(SIN, Schedule.uniform("gaussian").with_presample((1024, share)), variance=True)
    mean, var = smoothed_sin(XS, 0.4)
    assert np.max(np.abs(out[0] - mean)) < 1e-3
    assert np.max(np.abs(out[1] - var)) < 1e-3


def test_presampling_the_plain_program_is_supersampling_at_the_samples_sigma():
    """exact under presampling is the plain program averaged over samples at sigma_s only:
    the smoothing of the footprint's other part is not done, and the estimate is of
    sin's smoothing at sigma_s (what the share means)."""
    _, out = run(SIN, Schedule.uniform("exact").with_presample((1024, 0.5)))
    mean, _ = smoothed_sin(XS, 0.4 * math.sqrt(0.5))
    assert np.max(np.abs(out[0] - mean)) < 1e-3


def test_a_schedules_own_monte_carlo_groups_nest_and_the_c_backend_agrees():
    """mc:4 inside presampling: a group inside the outer group's body. The interpreter and
    the C backend compute the same numbers (the draws are the same), also for a scene."""
    src = "float main(float x) { return fract(2.0 * x) * sin(3.0 * x); }"
    v, out = run(src, Schedule.uniform("mc:4").with_presample((4, 0.5)), variance=True)
    (outer,) = [nd for nd in v.dag.nodes.values() if nd.op == "mc"]
    body = v.dag.regions[outer.attrs[0]]
    assert [nd for nd in body.nodes.values() if nd.op == "mc"] and body.regions
    c = backend.load(v).run(*v.pack({"x": XS}))
    np.testing.assert_allclose(c, out, rtol=1e-12, atol=1e-12)
    assert np.all(np.isfinite(out)) and np.all(out[1] >= 0.0)


def test_a_presampled_scene_runs_the_same_in_c():
    from pathlib import Path

    from shd_lang.scene import Scene, compile_scene

    root = Path(__file__).resolve().parent.parent
    dag, binding = compile_scene(root / "examples" / "checkerboard.shd", Scene("plane", "ripples"))
    v = variant(dag, binding, Choice.smooth(Schedule.uniform("gaussian").with_presample((2, 0.5))))
    rng = np.random.default_rng(3)
    n = 64
    values = {"x": rng.uniform(0, 480, n), "y": rng.uniform(0, 320, n), "t": 0.3, "path": 1.0}
    interp = evaluate(v.dag, values, n)
    c = backend.load(v).run(*v.pack(values, n))
    np.testing.assert_allclose(c, interp, rtol=1e-9, atol=1e-12)


def test_a_presample_round_trips_through_json_and_bad_ones_are_refused():
    s = Schedule.uniform("gaussian").with_presample((8, 0.75))
    back = Schedule.from_json(json.loads(s.dumps()))
    assert back == s and back.presample == (8, 0.75)
    assert s.content_hash() != Schedule.uniform("gaussian").content_hash()
    for bad in ({"n": 0, "share": 0.5}, {"n": 4, "share": 1.0}, {"n": 4}, {"n": True, "share": 0.5}):
        with pytest.raises(ChoiceError):
            Schedule.from_json({"version": 1, "default": "gaussian", "rules": {},
                                "presample": bad})


def test_the_cli_presamples_a_rule_and_refuses_bad_requests(capsys, tmp_path):
    src = tmp_path / "s.shd"
    src.write_text("float main(float x, float y) { return fract(x * 0.37 + y * 0.11); }\n")
    png = tmp_path / "a.png"
    code, out, err = shd(capsys, "render", str(src), "--rule", "gaussian", "--presample", "4:0.5",
                             "--size", "24x16", "-o", str(png))
    assert code == 0 and png.exists() and "presampled (4 samples, share 0.5)" in out + err
    for bad in ("4", "4:1", "0:0.5", "x:y"):
        code, out, err = shd(capsys, "render", str(src), "--rule", "gaussian", "--presample", bad,
                                 "-o", str(tmp_path / "b.png"))
        assert code == 2 and "--presample" in err and "Traceback" not in err
    code, out, err = shd(capsys, "render", str(src), "--presample", "4:0.5", "-o", str(tmp_path / "c.png"))
    assert code == 2 and "needs --rule or --schedule" in err
