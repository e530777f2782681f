"""The GLSL backend's emitted text: literals, ops, flavors and what they refuse, validated by
glslangValidator. On OpenGL: tests/test_backend_glsl_gl.py."""
from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from helpers import assert_glslang_accepts
from shd_backend_glsl.emit import FLT_MAX, FLT_MIN, emit, glsl_expr, literal, prelude
from shd_backend_glsl.api import shader
from shd_lang.binding import Binding
from shd_lang.compile import compile_source
from shd_lang.diagnostics import InputError
from shd_lang.ops import OPS
from shd_lang.scene import Scene, compile_scene
from shd_lang.variant import Choice, variant

ROOT = Path(__file__).resolve().parent.parent


# ---- the text --------------------------------------------------------------------------

def test_literals_are_float32_and_keep_their_role_beyond_floats_range():
    for x in (0.1, -2.5, 3.0, 1e-7, 123456.789, -0.0, 6.02e23):
        text = literal(x).strip("()")
        assert np.float32(float(text)) == np.float32(x), (x, text)
        assert any(ch in text for ch in ".e"), text  # a float literal, never an int
    assert literal(-2.0) == "(-2.0)"
    f = lambda x: np.float32(float(literal(x).strip("()")))  # noqa: E731
    assert f(1e-300) == np.float32(FLT_MIN) and f(-1e-300) == -np.float32(FLT_MIN)
    assert f(1.7976931348623157e308) == np.float32(FLT_MAX) and np.isfinite(f(1e300))
    # no literal's decimal lies beyond FLT_MAX: ANGLE (WebGL) reads 3.40282347e+38, FLT_MAX's
    # nearest 9 digits, as inf, and a capped coefficient times a vanishing variance gave NaN
    for x in (FLT_MAX, -FLT_MAX, 1e39, -1e300, float(np.nextafter(np.float32(FLT_MAX), 0))):
        text = literal(x).strip("()")
        assert abs(float(text)) <= FLT_MAX and np.float32(float(text)) == np.float32(
            max(-FLT_MAX, min(FLT_MAX, x))), (x, text)
    assert literal(math.inf) == "shd_inf" and literal(-math.inf) == "(-shd_inf)"
    assert literal(math.nan) == "shd_nan"


def test_every_op_has_glsl_text_that_names_only_glsl_or_prelude_functions():
    import re

    defined = set(re.findall(r"^\w+ (shd_\w+)\(", prelude(), re.M))
    for name, row in OPS.items():
        if row.c is None:
            continue
        text = glsl_expr(name)
        for fn in re.findall(r"\b([a-z_0-9]+)\(", text):
            assert not fn.startswith("shd_") or fn in defined, (name, fn)
            assert fn not in ("fabs", "atan2", "erfc", "expm1", "log1p"), (name, text)


def _pixel(src: str):
    dag = compile_source(src)
    return dag, Binding.pixels()


def test_flavors_wrap_one_function_and_map_the_pixel_convention():
    dag, b = _pixel("float main(float x, float y, float t) { return fract(x * 0.1) + y * t; }")
    v = variant(dag, b, Choice.smooth("gaussian"))
    toy = emit(v.dag, v.layout, "shadertoy").source
    assert "void mainImage(out vec4 fragColor, in vec2 fragCoord)" in toy
    assert "iTime" in toy and "#version" not in toy
    es = emit(v.dag, v.layout, "es300").source
    assert es.startswith("#version 300 es") and "precision highp float;" in es
    assert "uniform float shd_t;" in es and "uniform vec2 shd_resolution;" in es
    assert emit(v.dag, v.layout, "glsl330").source.startswith("#version 330 core")
    for text in (toy, es):
        assert "shd_resolution.y - coord.y" in text or "iResolution.xy.y - coord.y" in text


def test_what_a_flavor_cannot_feed_is_refused_with_a_message():
    dag = compile_source("float main(float x, float y, float k) { return x * k + y; }")
    v = variant(dag, Binding(("x", "y"), (("x", (0.5,)), ("y", (0.5,)))))
    with pytest.raises(InputError, match="no source for input 'k'"):
        emit(v.dag, v.layout, "shadertoy")
    assert "uniform float shd_k;" in emit(v.dag, v.layout, "es300").source
    w = variant(dag, Binding(("x", "y", "k")))
    with pytest.raises(InputError, match="k also varies"):
        emit(w.dag, w.layout, "glsl330")
    dag2, b = _pixel("float main(float x, float y) { return fract(x) * fract(y); }")
    ss = variant(dag2, b, Choice.supersample(4, "random"))
    with pytest.raises(InputError, match="64-bit"):
        emit(ss.dag, ss.layout, "glsl330")
    with pytest.raises(InputError, match="no GLSL flavor"):
        emit(ss.dag, ss.layout, "hlsl")


@pytest.mark.skipif(shutil.which("glslangValidator") is None,
                    reason="needs glslangValidator (Debian: glslang-tools)")
@pytest.mark.parametrize("flavor", ["shadertoy", "es300", "glsl330"])
def test_every_flavor_validates_with_glslang(tmp_path, flavor):
    bound = compile_scene(ROOT / "examples" / "checkerboard.shd", Scene("plane", "ripples"))
    for choice in (Choice.plain(), Choice.smooth("gaussian"), Choice.supersample(4)):
        v = variant(bound.dag, bound.binding, choice)
        assert_glslang_accepts(shader(v, flavor).source, flavor, tmp_path / f"s-{flavor}.frag")


