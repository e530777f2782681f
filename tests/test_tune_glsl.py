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
