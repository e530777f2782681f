"""The clamped-Gaussian model of a bounded base (lang/rules/moments.py `clamped_mean`, used
by the gaussian pow rule where the base's static range is bounded): against quadrature of a
clamped Gaussian (the model's own case), on a specular-like max(cos t, 0)^25 (not its case:
it must do no worse than the unbounded Gaussian, and far better where that one explodes),
numerically hard inputs, and the C backend against the interpreter."""
import sys
from pathlib import Path

import numpy as np
import pytest

from shd_lang.compile import compile_source
from shd_lang.interp import evaluate
from shd_lang.rules import gaussian_piecewise
from shd_lang.rules.lower import lower
from shd_lang.rules.schedule import Schedule

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from helpers import evaluate_c  # noqa: E402

Z, W = np.polynomial.hermite_e.hermegauss(150)
W = W / W.sum()


def smoothed(src, sigma, at, bounded=True):
    """(E, Var) under gaussian at x = at (an array); bounded=False: without the clamped model
    (every base taken as its unbounded Gaussian, as before the model)."""
    dag = compile_source(src)
    if bounded:
        sm = lower(dag, Schedule.uniform("gaussian"), {"x": sigma})
    else:
        clear = gaussian_piecewise.clear_of
        gaussian_piecewise.clear_of = lambda x, lo, hi: x.mean.lift(1.0) > 0.0  # always clear
        try:
            sm = lower(dag, Schedule.uniform("gaussian"), {"x": sigma})
        finally:
            gaussian_piecewise.clear_of = clear
    return evaluate(sm.dag, {"x": np.asarray(at, dtype=float)}), sm


@pytest.mark.parametrize("p", [3.0, 25.0, 64.0, 2.5])
@pytest.mark.parametrize("sigma,tol", [(1e-8, 1e-6), (0.01, 0.01), (0.1, 0.02), (0.3, 0.02),
                                       (1.0, 0.04)])
def test_a_clamped_gaussian_base(p, sigma, tol):
    """pow(clamp(x, 0, 1), p), x ~ N(m, sigma^2): the clamp rule's moments are refitted to a
    clamped Gaussian and integrated; E within `tol` of quadrature (sigma = 1 is a footprint as
    wide as the range). Var is the Gaussian one capped by Bhatia-Davis at that mean: never
    further from the truth than the Gaussian's (range-capped) variance by more than `tol`."""
    means = np.array([-3.0, 0.0, 0.5, 0.9, 1.0, 1.2, 5.0])
    src = f"float main(float x) {{ return pow(clamp(x, 0.0, 1.0), {p}); }}"
    out, _ = smoothed(src, sigma, means)
    old, _ = smoothed(src, sigma, means, bounded=False)
    for k, m in enumerate(means):
        vals = np.clip(m + sigma * Z, 0.0, 1.0) ** p
        e = (W * vals).sum()
        v = (W * (vals - e) ** 2).sum()
        assert abs(out[0, k] - e) <= tol, (m, out[0, k], e)
        assert out[1, k] <= out[0, k] * (1.0 - out[0, k]) + 1e-12  # (the range is rounded out)
        assert abs(out[1, k] - v) <= abs(old[1, k] - v) + tol, (m, out[1, k], v)


def test_inside_the_range_the_exact_gaussian_moments_stay():
    """A footprint far inside [0, 1] keeps the exact Gaussian x^3 (to rounding)."""
    out, _ = smoothed("float main(float x) { return pow(clamp(x, 0.0, 1.0), 3.0); }", 0.01,
                      [0.5])
    assert out[0, 0] == pytest.approx(0.5 ** 3 + 3 * 0.5 * 1e-4, rel=1e-12)


def test_a_specular_base_no_worse_and_far_better_where_the_gaussian_explodes():
    """max(cos t, 0)^25 for t ~ N(t0, s^2): cos and max re-fit a Gaussian whose tail passes 1,
    where x^25 explodes. Measured: at s = 0.3 the unbounded Gaussian gives 0.99-1.0 (range
    projected) against truths 0.30-0.55; the clamped model 0.38-0.61."""
    src = "float main(float x) { return pow(max(cos(x), 0.0), 25.0); }"
    t0 = np.array([0.0, 0.1, 0.2, 0.4])
    for s in (0.02, 0.05, 0.1, 0.3):
        new, _ = smoothed(src, s, t0)
        old, _ = smoothed(src, s, t0, bounded=False)
        truth = np.array([(W * np.maximum(np.cos(t + s * Z), 0.0) ** 25).sum() for t in t0])
        err_new, err_old = np.abs(new[0] - truth), np.abs(old[0] - truth)
        assert (err_new <= err_old + 1e-3).all(), (s, err_new, err_old)
        if s == 0.3:
            assert (err_old > 0.4).all() and (err_new < 0.1).all(), (err_new, err_old)


@pytest.mark.parametrize("sigma", [1e-300, 1e-150, 1e-8, 1.0, 1e3, 1e8])
def test_hard_inputs_stay_finite_and_in_range(sigma):
    means = np.array([-1e6, -1.0, 0.0, 1e-9, 0.5, 1.0 - 1e-12, 1.0, 2.0, 1e6])
    for p in (3.0, 25.0, 2.5):
        out, _ = smoothed(f"float main(float x) {{ return pow(clamp(x, 0.0, 1.0), {p}); }}",
                          sigma, means)
        assert np.isfinite(out).all(), (p, out)
        assert ((out[0] >= 0.0) & (out[0] <= 1.0)).all() and ((out[1] >= 0) & (out[1] <= 0.25)).all()


def test_c_backend_matches_the_interpreter():
    src = "float main(float x) { return pow(max(cos(x), 0.0), 25.0); }"
    at = np.array([0.0, 0.1, 0.4, 1.5, 3.0])
    out, sm = smoothed(src, 0.3, at)
    c = evaluate_c(sm.dag, {"x": at})
    np.testing.assert_allclose(c, out, rtol=1e-12, atol=1e-14)
