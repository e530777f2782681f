"""Rendering scenes: every benchmark combination renders through C, the interpreter agrees,
the ground truth converges, supersampling draws independent samples, the CLI works."""
import shutil
from pathlib import Path

import numpy as np
import pytest

from shd_cli import main
from slices import scene_params
from shd_lang.scene import GEOMETRIES, PARALLAX, Scene, compile_scene
from shd_render.image_error import rmse
from shd_render.frame import STREAM_SS, Frame, render, stream_seed
from shd_render.images import read_image
from shd_render.truth import ground_truth
from shd_lang.variant import Choice, variant
from helpers import evaluate_c

ROOT = Path(__file__).resolve().parent.parent
SHADERS = ["bricks", "checkerboard", "circles", "color_circles", "fire", "quadratic_sine",
           "zigzag"]
pytestmark = [pytest.mark.gcc, pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")]
SMALL = Frame(48, 32, 0.0, 1)


def program(shader, geometry="plane", parallax="none"):
    """The scene program and its binding."""
    return compile_scene(ROOT / "examples" / f"{shader}.shd", Scene(geometry, parallax))


def plain(shader, geometry="plane", parallax="none"):
    return variant(*program(shader, geometry, parallax))


def supersampled(bound, n, seed):
    return variant(*bound, Choice.supersample(n), seed)


# A 48x32 frame of the full 480x320 view: every 10th pixel centre, so the small image shows
# the whole scene (the scene's camera is fixed to the 480x320 image).
def full_view_points(step=10):
    jj, ii = np.mgrid[0:320:step, 0:480:step]
    return ii.ravel() + 0.5, jj.ravel() + 0.5


@pytest.mark.parametrize("shader,geometry,parallax", scene_params("shader,geometry,parallax", 2))
def test_every_combination_renders_finite_through_c(shader, geometry, parallax):
    dag, _ = program(shader, geometry, parallax)
    x, y = full_view_points()
    for path in (1, 2):
        out = evaluate_c(dag, {"x": x, "y": y, "t": 0.4, "path": float(path)})
        where = f"{shader}_{parallax}@{geometry} path {path}"
        assert np.isfinite(out).all(), where
        # light is never negative, Lambert and the specular lobe are each at most 1, and the
        # view holds the lit surface (every frame of every shader peaks above 0.5)
        assert out.min() >= 0.0 and out.max() <= 2.0, (where, out.min(), out.max())
        assert out.max() > 0.25, (where, out.max())


@pytest.mark.parametrize("shader", SHADERS)
def test_interpreter_and_c_renders_agree(shader):
    v = plain(shader, "sphere", "bumps")
    a = render(v, SMALL, "interp").image
    b = render(v, SMALL, "c").image
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9)


# SMOOTHED_IN_C: also what brings the Gabor ops (filtered, and the derivatives of the delta
# method) to C in the default run (test_slices.py).
SMOOTHED_IN_C = [("checkerboard", "ripples", "gaussian"), ("bricks", "none", "gaussian"),
                 ("bricks", "none", "exact")]


@pytest.mark.parametrize("shader, parallax, rule", SMOOTHED_IN_C)
def test_smoothed_interpreter_and_c_agree(shader, parallax, rule):
    v = variant(*program(shader, "plane", parallax), Choice.smooth(rule))
    np.testing.assert_allclose(render(v, SMALL, "interp").image, render(v, SMALL, "c").image,
                               rtol=1e-9, atol=1e-9)


def test_ground_truth_converges_knows_its_own_error_and_is_cached(monkeypatch, tmp_path):
    """More samples, less error; each truth's own RMSE (from its two halves) is its actual
    error against a 16x larger truth, within a factor of 1.6; a second call is the cache's."""
    monkeypatch.setenv("SHD_CACHE_DIR", str(tmp_path))
    dag, binding = program("checkerboard", "plane", "none")
    frame = Frame(48, 32, 0.0, 1)
    gt = {n: ground_truth(dag, binding, frame, n, threads=2) for n in (16, 64, 256, 4096)}
    errs = [rmse(gt[n].image, gt[4096].image).rmse for n in (16, 64, 256)]
    assert errs[0] > errs[1] > errs[2] > 0
    for n, err in zip((16, 64, 256), errs):
        assert not gt[n].cached and err / 1.6 < gt[n].own_rmse < err * 1.6, (n, err, gt[n])
    again = ground_truth(dag, binding, frame, 64)
    assert again.cached and np.array_equal(again.image, gt[64].image)
    assert again.own_rmse == gt[64].own_rmse


def test_no_cache_means_no_cache_for_ground_truths_too(monkeypatch, tmp_path):
    monkeypatch.setenv("SHD_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("SHD_NO_CACHE", "1")
    first = ground_truth(*program("circles"), Frame(16, 8, 0.0, 1), 8, "interp")
    again = ground_truth(*program("circles"), Frame(16, 8, 0.0, 1), 8, "interp")
    assert not first.cached and not again.cached
    assert np.array_equal(first.image, again.image)  # the same seeded estimates, recomputed
    assert not (tmp_path / "truth").exists()


def test_supersampling_uses_independent_seeded_samples():
    bound = program("circles", "plane", "none")
    seed = stream_seed(STREAM_SS, SMALL)
    a = render(supersampled(bound, 8, seed), SMALL).image
    assert np.array_equal(a, render(supersampled(bound, 8, seed), SMALL).image)
    b = render(supersampled(bound, 8, seed + 1), SMALL).image
    assert not np.array_equal(a, b)
    one = render(supersampled(bound, 1, seed), SMALL).image
    centre = render(variant(*bound), SMALL).image
    assert not np.array_equal(one, centre)  # even one sample is jittered, not the centre


def test_supersampling_error_falls_with_samples(tmp_path, monkeypatch):
    monkeypatch.setenv("SHD_CACHE_DIR", str(tmp_path))
    bound = program("checkerboard", "plane", "none")
    frame = Frame(64, 48, 0.0, 1)
    gt = ground_truth(*bound, frame, 2000, threads=2).image
    errs = [rmse(render(supersampled(bound, n, stream_seed(STREAM_SS, frame)), frame).image,
                 gt).rmse for n in (2, 8, 32)]
    assert errs[0] > errs[1] > errs[2]


def test_cli_render_modes_and_compare(capsys, tmp_path, monkeypatch):
    monkeypatch.setenv("SHD_CACHE_DIR", str(tmp_path / "cache"))
    shader = str(ROOT / "examples" / "checkerboard.shd")
    base = ["render", shader, "--scene", "plane", "--parallax", "ripples", "--size", "48x32"]
    outs = {}
    for name, extra in [("plain", []), ("gauss", ["--rule", "gaussian"]),
                        ("ss", ["--supersample", "4"]),
                        ("ss_random", ["--supersample", "4", "--ss-pattern", "random"]),
                        ("gt", ["--ground-truth", "--samples", "64"])]:
        outs[name] = tmp_path / f"{name}.exr"
        assert main(base + extra + ["-o", str(outs[name])]) == 0, capsys.readouterr().err
    printed = capsys.readouterr().out
    assert "ground truth, 2 x 64 samples, its own RMSE 0.0" in printed
    assert "smoothed: gaussian" in printed and "supersampled, 4 samples, lattice pattern" in printed
    assert "supersampled, 4 samples, random pattern" in printed
    assert not np.array_equal(read_image(outs["ss"]), read_image(outs["ss_random"]))
    assert main(base + ["--supersample", "4", "--ss-pattern", "halton", "-o",
                        str(tmp_path / "x.png")]) == 2
    assert "invalid choice: 'halton'" in capsys.readouterr().err
    assert main(["compare", str(outs["plain"]), str(outs["gt"]), "--heatmap",
                 str(tmp_path / "heat.png")]) == 0
    assert capsys.readouterr().out.startswith("RMSE ")
    assert main(["compare", str(outs["plain"]), str(outs["plain"]), "--heatmap",
                 str(outs["plain"])]) == 2
    assert main(base + ["--rule", "gaussian", "--supersample", "4", "-o", str(tmp_path / "x.png")]) == 2
    assert main(["render", shader, "--scene", "plane", "-o", str(tmp_path / "x.png"),
                 "--size", "8x8", "--backend", "interp"]) == 0


def test_cli_render_errors(capsys, tmp_path):
    lib = tmp_path / "noshade.shd"
    lib.write_text("float helper(float a) { return a; }\n")
    assert main(["render", str(lib), "--scene", "plane", "-o", str(tmp_path / "x.png")]) == 1
    assert "has no 'shade' function" in capsys.readouterr().err
    bad = tmp_path / "bad.shd"
    bad.write_text("vec3 shade(vec2 uv, float colour) { return vec3(uv, colour); }\n")
    assert main(["render", str(bad), "--scene", "plane", "-o", str(tmp_path / "x.png")]) == 1
    err = capsys.readouterr().err
    assert f"{bad}:1:21: error: 'shade' parameter 'colour' is not something a scene provides" in err
    assert main(["compare", str(tmp_path / "missing.png"), str(tmp_path / "x.png")]) == 1


@pytest.mark.slow
@pytest.mark.parametrize("rule", ["gaussian", "dorn"])
@pytest.mark.parametrize("shader", SHADERS)
def test_smoothed_combinations_have_no_nan(shader, rule):
    """g under all-gaussian and all-dorn has no NaN (dorn may overflow to
    inf on curved geometry: its sigma rule for A/B is sigma_a/sigma_b)."""
    x, y = full_view_points()
    for geometry in GEOMETRIES:
        for parallax in PARALLAX:
            sm = variant(*program(shader, geometry, parallax), Choice.smooth(rule)).dag
            for path in (1, 2):
                out = evaluate_c(sm, {"x": x, "y": y, "t": 0.4, "path": float(path)})
                assert not np.isnan(out).any(), f"{shader}_{parallax}@{geometry} path {path}"
                if rule == "gaussian":
                    assert np.isfinite(out).all(), f"{shader}_{parallax}@{geometry} path {path}"
