"""`shd tune --time-on glsl`: a tiny tune timed as GLSL draws on the OpenGL at hand (llvmpipe
here, so these are CPU timings; the test checks that the path works, not its speed)."""
from __future__ import annotations

import json

import pytest

moderngl = pytest.importorskip("moderngl")

from helpers import CHECKER, shd, tiny  # noqa: E402
from shd_backend_glsl import gl  # noqa: E402


def test_a_tune_timed_on_glsl_records_gpu_times(glctx, tmp_path, capsys):
    out = tmp_path / "t"
    code, _, err = shd(capsys, "tune", CHECKER, "--scene", "plane", *tiny(), "--time-on", "glsl",
                       "--no-dorn", "-o", out)
    assert code == 0, err
    data = json.loads((out / "frontier.json").read_text())
    assert data["time_on"] == "glsl" and data["gl_renderer"] == gl.renderer()
    rows = [data["plain"], *data["ours"], *data["supersampling"]]
    assert all(r["frame_ms"] > 0 and r["frame_ms_threads"] is None for r in rows if r["ok"])
    archive = [json.loads(x) for x in (out / "archive.jsonl").read_text().splitlines() if x]
    assert any(r.get("fitness", {}).get("time", 0) > 0 for r in archive)


def test_a_c_timed_tune_is_not_resumed_on_glsl(glctx, tiny_tune, capsys):
    code, _, err = shd(capsys, "tune", CHECKER, "--scene", "plane", *tiny(), "--time-on", "glsl",
                       "-o", tiny_tune)
    assert code != 0 and "time_on" in err, err


def test_time_frames_gives_a_reason_for_a_variant_with_no_glsl_form(glctx):
    """The 'random' pattern has no GLSL form (64-bit hashes): time_frames times the others and
    names the reason, emitting each shader once."""
    from shd_backend_glsl.api import time_frames
    from shd_lang.scene import Scene, compile_scene
    from shd_lang.variant import Choice, variant
    from shd_render.frame import Frame

    bound = compile_scene(CHECKER, Scene("plane", "none"))
    ok = variant(bound.dag, bound.binding)
    no_glsl = variant(bound.dag, bound.binding, Choice.supersample(4, "random"))
    runs = time_frames([ok, no_glsl, ok], Frame(32, 24, 0.4, 1), 3)
    assert [len(r) for r in (runs[0], runs[2])] == [3, 3] and min(runs[0] + runs[2]) > 0
    assert isinstance(runs[1], str) and runs[1].startswith("not timed on GLSL: the 'random'")
