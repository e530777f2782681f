"""--debug-nan: the tracer (lang/nan_trace.py) names the node that produced a NaN or an
infinity, and eval, render and tune report it."""
import json
import re

import numpy as np
import pytest

from shd_cli import main
from shd_lang.compile import compile_source
from shd_lang.nan_report import lines
from shd_lang.nan_trace import CHUNK, trace
from shd_lang.binding import Binding
from shd_lang.variant import Choice, variant
from shd_render.frame import Frame, render
from shd_render.images import read_image
from shd_render.nan_debug import trace_frame

THREE = """float main(float x, float y) {
  float a = sqrt(x);
  float b = log(y);
  float c = x > 5.0 ? 1.0 / (x - 6.0) : 0.0;
  return a + b * 0.0 + c;
}"""


def _at(o):
    return (o.span.line, o.span.col)


def test_each_bad_point_is_traced_to_the_node_that_made_it():
    dag = compile_source(THREE, "t.shd")
    x = np.array([-1.0, 1.0, 6.0, 2.0, -3.0])
    y = np.array([1.0, 0.0, 1.0, 1.0, -1.0])
    tr = trace(dag, {"x": x, "y": y})
    assert tr.bad.tolist() == [True, True, True, False, True] and tr.unexplained == 0
    got = {(o.op, _at(o)): (o.points.tolist(), o.nan, o.inf) for o in tr.origins}
    assert got == {
        ("sqrt", (2, 13)): ([True, False, False, False, True], 2, 0),
        # log(0) = -inf (made NaN by * 0.0 downstream), log(-1) = NaN
        ("log", (3, 13)): ([False, True, False, False, True], 1, 1),
        ("div", (4, 23)): ([False, False, True, False, False], 0, 1),
    }
    assert [o.op for o in tr.origins] == ["sqrt", "log", "div"]  # evaluation order


def test_select_follows_only_the_branch_it_chose():
    src = """float main(float x) {
  float bad = sqrt(x);
  float other = log(x - 10.0);
  return x < 0.0 ? 0.0 : bad + other;
}"""
    dag = compile_source(src, "s.shd")
    tr = trace(dag, {"x": np.array([-4.0, 4.0, 20.0])})
    # x = -4: both sqrt and log are NaN but the select discards them
    assert tr.bad.tolist() == [False, True, False]
    assert [(o.op, _at(o), o.points.tolist()) for o in tr.origins] == \
        [("log", (3, 17), [False, True, False])]


def test_no_bad_output_no_origin():
    dag = compile_source(THREE, "t.shd")
    tr = trace(dag, {"x": np.array([1.0, 2.0]), "y": np.array([1.0, 2.0])})
    assert tr.bad_count == 0 and tr.origins == []
    assert lines(tr, 2, "points") == ["debug-nan: no NaN or infinity in the output (2 points)"]


def test_a_nan_input_and_a_non_finite_constant_are_origins_too():
    dag = compile_source("float main(float x) { return x * 2.0 + 1e308 * 10.0; }", "c.shd")
    tr = trace(dag, {"x": np.array([np.nan])})
    assert {o.op for o in tr.origins} == {"input", "const"}
    text = "\n".join(lines(tr, 1, "point"))
    assert "an input produced NaN" in text and "a constant produced infinity" in text


def test_chunks_give_the_same_trace():
    dag = compile_source(THREE, "t.shd")
    n = 3 * CHUNK + 17
    rng = np.random.default_rng(0)
    x, y = rng.normal(0, 4, n), rng.normal(1, 2, n)
    tr = trace(dag, {"x": x, "y": y})
    with np.errstate(all="ignore"):
        assert np.array_equal(tr.bad, ~np.isfinite(np.sqrt(x) + np.log(y) * 0.0
                                                  + np.where(x > 5, 1 / (x - 6), 0.0)))
    sq = next(o for o in tr.origins if o.op == "sqrt")
    assert np.array_equal(sq.points, x < 0)


PIXEL = """float main(float x, float y) {
  float d = x - 10.0;
  return sqrt(d) * 0.1 + y * 0.0;
}"""


def test_inside_a_monte_carlo_group_at_the_same_draws_as_the_render():
    dag = compile_source(PIXEL, "p.shd")
    frame = Frame(24, 4, 0.0, 1)
    v = variant(dag, Binding.pixels(), Choice.supersample(8), 11)
    image = render(v, frame, "interp").image
    ft = trace_frame(v.dag, frame, image)
    assert ft.bad_count == int((~np.isfinite(image).all(axis=2)).sum()) > 0
    assert ft.backend_only == 0 and ft.trace.unexplained == 0
    (o,) = ft.trace.origins
    assert o.op == "sqrt" and o.in_group and _at(o) == (3, 10) and o.count == ft.bad_count
    # pixels 8..12 are partly jittered onto x < 10: the subset trace must redraw the
    # render's own samples (point index), or it would miss some or find others
    assert set(ft.pixels % 24) >= {0, 9} and 12 not in set(ft.pixels % 24)
    assert "inside a Monte-Carlo group" in o.describe()


def test_a_smoothed_node_names_the_source_operation():
    dag = compile_source(PIXEL, "p.shd")
    frame = Frame(24, 4, 0.0, 1)
    v = variant(dag, Binding.pixels(), Choice.smooth("gaussian"))
    ft = trace_frame(v.dag, frame, render(v, frame, "interp").image)
    first = ft.trace.origins[0]
    assert _at(first) == (3, 10)
    text = lines(ft.trace, ft.total, "pixels", ft.where, source=dag)
    assert re.search(r"p.shd:3:10: \w+ (\(smoothing sqrt\) )?produced NaN", text[1]), text
    assert "first at pixel (0, 0)" in text[1]


def test_bad_pixels_the_interpreter_finds_finite_are_reported_as_a_backend_bug():
    dag = compile_source("float main(float x, float y) { return x + y; }", "f.shd")
    frame = Frame(8, 2, 0.0, 1)
    image = render(variant(dag, Binding.pixels()), frame, "interp").image.copy()
    image[1, 3] = np.nan  # as if the C backend had made it
    ft = trace_frame(dag, frame, image)
    assert ft.bad_count == 1 and ft.backend_only == 1
    assert "a bug in shd's C backend" in "\n".join(
        lines(ft.trace, ft.total, "pixels", ft.where, ft.backend_only))


def _write(tmp_path, name, text):
    f = tmp_path / name
    f.write_text(text)
    return str(f)


def test_eval_debug_nan(tmp_path, capsys):
    f = _write(tmp_path, "n.shd", "float main(float x) {\n  float a = log(x);\n  return a * 2.0;\n}\n")
    assert main(["eval", f, "-i", "x=0", "--debug-nan"]) == 0
    err = capsys.readouterr().err
    assert "1 of 1 point (100%) are NaN or infinite" in err
    assert f"first produced at {f}:2:13: log produced infinity" in err
    assert main(["eval", f, "-i", "x=2", "--debug-nan"]) == 0
    assert "no NaN or infinity in the output (1 point)" in capsys.readouterr().err


@pytest.mark.gcc
def test_eval_debug_nan_smoothed_in_c(tmp_path, capsys):
    f = _write(tmp_path, "n.shd", "float main(float x) {\n  return sqrt(x - 1.0);\n}\n")
    assert main(["eval", f, "-i", "x=0:0.1", "--backend", "c", "--debug-nan"]) == 0
    err = capsys.readouterr().err
    assert re.search(rf"{re.escape(f)}:2:10: \w+ (\(smoothing sqrt\) )?produced NaN", err), err


def test_render_debug_nan_and_its_mask(tmp_path, capsys):
    f = _write(tmp_path, "p.shd", PIXEL)
    out, mask = tmp_path / "p.exr", tmp_path / "mask.png"
    assert main(["render", f, "--size", "24x4", "--supersample", "4", "--backend", "interp",
                 "--debug-nan", "--nan-mask", str(mask), "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert f"first produced at {f}:3:10: sqrt (inside a Monte-Carlo group)" in err
    image, m = read_image(out), read_image(mask)
    bad = ~np.isfinite(image).all(axis=2)
    assert bad.any() and np.array_equal(m[..., 0] > 0.5, bad)
    assert f"{int(bad.sum())} of 96 pixels" in err


@pytest.mark.parametrize("args, message", [
    (["--nan-mask", "m.png"], "--nan-mask needs --debug-nan"),
    (["--debug-nan", "--nan-mask", "m.txt"], "the image must end in .png or .exr"),
    (["--debug-nan", "--nan-mask", "OUT"], "--nan-mask and -o name the same file"),
    (["--debug-nan", "--ground-truth"], "not to --ground-truth"),
])
def test_render_debug_nan_mistakes(tmp_path, capsys, args, message, monkeypatch):
    monkeypatch.chdir(tmp_path)
    f = _write(tmp_path, "p.shd", PIXEL)
    args = [str(tmp_path / "o.png") if a == "OUT" else a for a in args]
    rc = main(["render", f, "--size", "8x8", *args, "-o", str(tmp_path / "o.png")])
    err = capsys.readouterr().err
    assert rc == 2 and message in err and not (tmp_path / "o.png").exists()


NAN_SCENE = """float shade(vec2 uv, vec3 normal, vec3 light, vec3 viewer) {
    float s = float(fract(uv.x / 20.0) >= 0.5);
    return s * 0.5 + sqrt(uv.x - 880.0) * 0.001;
}
"""


@pytest.mark.gcc
def test_tune_debug_nan_records_the_origin_and_a_mask(tmp_path, capsys):
    f = _write(tmp_path, "nanscene.shd", NAN_SCENE)
    out = tmp_path / "t"
    rc = main(["tune", f, "--scene", "plane", "--size", "40x24", "--points", "200",
               "--truth-samples", "48", "--population", "4", "--generations", "1",
               "--repeats", "1", "--workers", "1", "--no-dorn", "--quiet", "--debug-nan",
               "-o", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    data = json.loads((out / "frontier.json").read_text())
    plain = data["plain"]
    assert 0 < plain["nan"] and plain["nan_trace"]["bad"] < 960  # part of the frame
    first = plain["nan_trace"]["origins"][0]
    assert first["op"] == "sqrt" and first["at"] == f"{f}:3:22"
    assert (out / plain["nan_trace"]["mask"]).is_file()
    assert f"debug-nan: plain: {plain['nan_trace']['bad']} pixels, first produced by sqrt " \
           f"at {f}:3:22" in text
