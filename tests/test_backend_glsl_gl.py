"""The GLSL backend on OpenGL (Mesa's llvmpipe through EGL here): the program corpus against
the interpreter at float32 tolerances, the benchmark shaders against the C render, the flavors
against each other, and compile errors (docs/backend_glsl.md#accuracy). The emitted text
without OpenGL: tests/test_backend_glsl.py."""
from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

moderngl = pytest.importorskip("moderngl")

from corpus import PROGRAMS, corpus_points  # noqa: E402
from helpers import assert_glslang_accepts, every_input_varying  # noqa: E402
from shd_backend_glsl import gl  # noqa: E402
from shd_backend_glsl.api import run_points, shader  # noqa: E402
from shd_lang.binding import Binding  # noqa: E402
from shd_lang.compile import compile_source  # noqa: E402
from shd_lang.diagnostics import InternalError  # noqa: E402
from shd_lang.interp import evaluate  # noqa: E402
from shd_lang.rules.lower import lower  # noqa: E402
from shd_lang.rules.schedule import Schedule  # noqa: E402
from shd_lang.scene import Scene, compile_scene  # noqa: E402
from shd_lang.types import BOOL  # noqa: E402
from shd_lang.variant import Choice, variant  # noqa: E402
from shd_render.frame import Frame, render  # noqa: E402
from slices import BIG_PROGRAMS, SHADERS  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))
import glsl_agreement as agreement  # noqa: E402


def _pixel(src: str):
    return compile_source(src), Binding.pixels()


# ---- on OpenGL: against the interpreter --------------------------------------------------

# float32 against double at float32-rounded inputs: relative 2e-5 (a few hundred ulp: atan
# and long chains), absolute 2e-6 of the values' scale
RTOL, ATOL = 2e-5, 2e-6


def f32(values: dict) -> dict:
    return {k: np.asarray(np.asarray(v, np.float64).astype(np.float32), np.float64)
            for k, v in values.items()}


def assert_close32(got, want, msg=""):
    finite = np.isfinite(want)
    assert not np.isnan(got[finite]).any(), f"NaN where the reference is finite {msg}"
    scale = max(1.0, float(np.max(np.abs(want[finite])))) if finite.any() else 1.0
    ok = np.abs(got - want) <= ATOL * scale + RTOL * np.abs(want)
    bad = finite & ~ok
    assert not bad.any(), (f"{msg}: {bad.sum()} of {bad.size} differ, worst "
                           f"{got[bad][:3]} vs {want[bad][:3]}")


SMALL = [p for p in PROGRAMS if p.stem not in BIG_PROGRAMS]


@pytest.mark.parametrize("path", SMALL, ids=lambda p: p.stem)
def test_corpus_plain_glsl_matches_interpreter(glctx, path):
    dag, inputs, n = corpus_points(path)
    inputs = f32(inputs)
    want = evaluate(dag, inputs, n)
    in_range = np.all(np.abs(np.nan_to_num(want, nan=0.0, posinf=0.0, neginf=0.0)) < 1e30, axis=0)
    got = run_points(variant(dag, every_input_varying(dag)), inputs, n)
    assert_close32(got[:, in_range], want[:, in_range], path.name)


@pytest.mark.parametrize("rule", ["gaussian", "exact", "dorn", "box", "mc:4"])
@pytest.mark.parametrize("stem", ["builtins_rounding", "builtins_exp_log", "builtins_select",
                                  "builtins_trig", "builtins_sqrt_pow", "example_checker"])
def test_corpus_smoothed_glsl_matches_interpreter(glctx, stem, rule):
    path = next((p for p in PROGRAMS if p.stem == stem), None)
    if path is None:
        pytest.fail(f"no corpus program {stem}")
    dag, inputs, n = corpus_points(path)
    sm = lower(dag, Schedule.uniform(rule), {d.name: 0.05 for d in dag.inputs if d.type != BOOL})
    inputs = f32(inputs)
    want = evaluate(sm.dag, inputs, n)
    in_range = np.all(np.abs(np.nan_to_num(want, nan=0.0, posinf=0.0, neginf=0.0)) < 1e30, axis=0)
    got = run_points(variant(sm.dag, every_input_varying(sm.dag)), inputs, n)
    assert_close32(got[:, in_range], want[:, in_range], f"{stem} {rule}")


# ---- on OpenGL: the benchmark shaders against the C render --------------------------------

# The cases that miss the target (RMSE <= 1e-4 against C), as measured in
# results/glsl/agreement.md, with the pixels that differ by more than 1e-3 there: samples (or,
# for plain, pixels) that land within float32's rounding of an edge flip to its other side,
# and the phases of fire and quadratic_sine (sin of 0.005 x^2 and of x^2) near the horizon
# are beyond float32's resolution. For these the test holds the count to twice the measured one.
FLIPS = {("bricks", "tuned"): 23, ("bricks", "ss4"): 2, ("checkerboard", "tuned"): 13,
         ("checkerboard", "ss4"): 1, ("circles", "tuned"): 14, ("circles", "ss4"): 1,
         ("color_circles", "tuned"): 8, ("fire", "plain"): 1102, ("fire", "tuned"): 704,
         ("fire", "ss4"): 989, ("quadratic_sine", "plain"): 1764,
         ("quadratic_sine", "ss4"): 1353, ("zigzag", "ss4"): 4}


@pytest.mark.parametrize("kind", agreement.KINDS)
@pytest.mark.parametrize("name", SHADERS)
def test_benchmark_shaders_on_the_plane_match_the_c_render(glctx, name, kind):
    """The comparison of bench/glsl_agreement.py (results/glsl/agreement.md), one case."""
    r = agreement.compare(name, kind, Frame(240, 160, 0.4, 1))
    assert r["nan"] == 0
    rmse, flips = r["rmse"], r["pixels_over_1e-3"]
    if (name, kind) in FLIPS:
        assert flips <= 2 * FLIPS[name, kind], f"{name} {kind}: {flips} pixels differ"
    else:
        assert rmse <= 1e-4, f"{name} {kind}: RMSE {rmse:.3g} against C ({flips} pixels > 1e-3)"


def test_every_frame_flavor_draws_the_same_image(glctx):
    from shd_backend_glsl.api import render_frame

    bound = compile_scene(ROOT / "examples" / "zigzag.shd", Scene("plane", "none"))
    v = variant(bound.dag, bound.binding, Choice.smooth("gaussian"))
    frame = Frame(96, 64, 0.4, 2)
    images = [render_frame(v, frame, flavor) for flavor in ("glsl330", "es300", "shadertoy")]
    c = render(v, frame, "c").image
    for img in images:
        assert np.max(np.abs(img - c)) < 1e-3


def test_a_compile_error_in_generated_glsl_names_the_shader_and_the_line(glctx):
    dag, b = _pixel("float main(float x, float y) { return x + y; }")
    v = variant(dag, b)
    s = shader(v, "glsl330")
    lines = s.source.splitlines()
    at = next(i for i, ln in enumerate(lines) if ln.startswith("void shd_eval"))
    lines.insert(at + 1, "  float broken = ;")
    bad = type(s)("\n".join(lines), s.flavor, s.layout, s.uniforms)
    with pytest.raises(InternalError) as e:
        gl.compile_shader(bad, "broken.shd")
    text = str(e.value)
    assert "broken.shd" in text and f"generated line {at + 2}: float broken = ;" in text


def test_the_shadertoy_export_of_a_committed_tuned_schedule_renders_like_c(glctx, tmp_path, capsys):
    """The issue's acceptance: shd emit-glsl of results/tune's checkerboard Ours* in the
    shadertoy flavor, drawn as Shadertoy draws it (its header and main around mainImage) on a
    480 x 320 canvas, against the C render of the same schedule; and glslangValidator (when
    installed, as make test does) accepts the file as it is pasted."""
    from helpers import shd
    from shd_backend_glsl.emit import Shader
    from shd_render.frame import sample_values

    tune = ROOT / "results" / "tune" / "checkerboard-plane-none"
    star = json.loads((tune / "frontier.json").read_text())["headline"]["ours_star"]
    schedule = tune / "schedules" / f"ours-{star}.json"
    out = tmp_path / "cb.glsl"
    code, _, err = shd(capsys, "emit-glsl", ROOT / "examples" / "checkerboard.shd", "--scene",
                       "plane", "--schedule", schedule, "--flavor", "shadertoy", "-o", out)
    assert code == 0, err
    if shutil.which("glslangValidator"):  # make test installs it (Debian glslang-tools)
        assert_glslang_accepts(out.read_text(), "shadertoy", tmp_path / "cb.frag")
    frame = Frame(480, 320, 0.0, 1)
    c = gl.compile_shader(Shader(out.read_text(), "shadertoy", None, {}), out.name)
    c.set("iResolution", (480.0, 320.0, 1.0))
    c.set("iTime", 0.0)
    got = gl.draw(c, 480, 320)[::-1, :, :3].astype(np.float64)
    bound = compile_scene(ROOT / "examples" / "checkerboard.shd", Scene("plane", "none"))
    v = variant(bound.dag, bound.binding,
                Choice.smooth(Schedule.from_json(json.loads(schedule.read_text()))),
                sample_points=sample_values(Frame(), [d.name for d in bound.dag.inputs]))
    want = render(v, frame, "c").image
    assert not np.isnan(got).any()
    d = np.abs(np.clip(got, 0, 1) - np.clip(want, 0, 1))
    rmse = float(np.sqrt(np.mean(d ** 2)))
    assert rmse <= 1e-4, f"RMSE {rmse:.3g}, {(d.max(axis=2) > 1e-3).sum()} pixels over 1e-3"
