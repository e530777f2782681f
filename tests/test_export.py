"""The band-limited shader leaves the tool: `shd tune` writes the C of every frontier variant
beside its schedule, `shd emit-c --scene ... --schedule` writes the same file, and that file,
built by plain gcc outside shd and called through ctypes, renders what `shd render
--schedule` renders, bit for bit."""
import ctypes
import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from helpers import CHECKER, shd
from shd_lang.rules.schedule import Schedule
from shd_render.frame import Frame
from shd_render.images import read_image

pytestmark = [pytest.mark.gcc, pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")]
PLAIN_GCC = ["gcc", "-std=c11", "-O2", "-fopenmp", "-shared", "-fPIC", "-ffp-contract=off"]


def _run_exported(so: Path, frame: Frame) -> np.ndarray:
    """Call the exported entry point of `so` at every pixel centre (x, y per point; t, path
    per call), as a renderer would: the (H, W, 3) image."""
    lib = ctypes.CDLL(str(so))
    n_var, n_uni, n_out = lib.shd_n_varying(), lib.shd_n_uniform(), lib.shd_n_outputs()
    assert (n_var, n_uni) == (2, 2)
    x, y = frame.pixels()
    n = x.size
    var = np.ascontiguousarray(np.stack([x, y]))
    uni = np.array([frame.time, float(frame.path)])
    out = np.empty((n_out, n))
    dp = ctypes.POINTER(ctypes.c_double)
    lib.shd_eval.argtypes = [ctypes.c_int64, dp, dp, dp, ctypes.c_int64, ctypes.c_int]
    lib.shd_eval.restype = ctypes.c_int
    assert lib.shd_eval(n, var.ctypes.data_as(dp), uni.ctypes.data_as(dp),
                        out.ctypes.data_as(dp), 0, 1) == 0
    lanes = out[:3] if n_out >= 3 else np.repeat(out[:1], 3, axis=0)
    return lanes.T.reshape(frame.height, frame.width, 3)


def test_a_tuned_variant_exports_as_c_that_renders_what_shd_renders(tiny_tune, tmp_path, capsys):
    data = json.loads((tiny_tune / "frontier.json").read_text())
    rows = data["ours"] + data["dorn"]
    assert rows and all((tiny_tune / r["c"]).is_file() for r in rows)
    # the one with the most Monte-Carlo genes: its seed must travel with the schedule too
    row = max(rows, key=lambda r: (r["genes"].get("mc", 0), r["genes"].get("gaussian", 0)))
    schedule = tiny_tune / row["schedule"]
    saved = Schedule.from_json(json.loads(schedule.read_text()))
    assert saved.seed is not None  # the tune's Monte-Carlo seed is part of the saved variant
    exported = tmp_path / "ours.c"
    code, out, err = shd(capsys, "emit-c", CHECKER, "--scene", "plane", "--schedule",
                         str(schedule), "--no-variance", "--standalone", "-o", str(exported))
    assert code == 0, err
    assert exported.read_text() == (tiny_tune / row["c"]).read_text()  # one variant, one C
    assert '#include "prelude.h"' not in exported.read_text()
    so = tmp_path / "ours.so"
    subprocess.run([*PLAIN_GCC, str(exported), "-o", str(so), "-lm"], check=True,
                   capture_output=True)
    frame = Frame(40, 24, 0.0, 1)
    image = tmp_path / "ours.exr"
    code, out, err = shd(capsys, "render", CHECKER, "--scene", "plane", "--schedule",
                         str(schedule), "--size", "40x24", "-o", str(image))
    assert code == 0, err
    ours = _run_exported(so, frame)
    rendered = read_image(image)  # EXR holds float32: compare at that precision, exactly
    assert np.array_equal(ours.astype(np.float32), rendered.astype(np.float32))


def test_emit_c_takes_the_variant_options_of_render(tmp_path, capsys):
    """--scene binds x, y per point (sigma 0.5) and t, path per call; --supersample and
    --rule make those variants; --sigma and --varying are refused beside --scene."""
    for extra in ([], ["--rule", "gaussian", "--no-variance"], ["--supersample", "4"]):
        out = tmp_path / "v.c"
        code, printed, err = shd(capsys, "emit-c", CHECKER, "--scene", "plane", *extra,
                                 "-o", str(out))
        assert code == 0, err
        assert "2 varying + 2 uniform input lanes" in printed, printed
    code, _, err = shd(capsys, "emit-c", CHECKER, "--scene", "plane", "--sigma", "x=1",
                       "-o", str(tmp_path / "w.c"))
    assert code == 2 and "--sigma and --varying are for a program without --scene" in err
    code, _, err = shd(capsys, "emit-c", CHECKER, "--scene", "plane", "--rule", "gaussian",
                       "--supersample", "2", "-o", str(tmp_path / "w.c"))
    assert code == 2 and "choose one of --rule, --supersample" in err
