"""The `exact` rule (docs/smoothing.md#exact): E = f(mu), Var by the delta method f'(mu)^2 v, whose error
against the true Gaussian variance is O(v^2); sigma -> 0; binary ops and whole programs (the
node-by-node rule with affine rho equals the gradient form). Exactness on affine programs is
in test_rules_accuracy (the affine cases list `exact`)."""
import functools
import math

import numpy as np
import pytest

from checks import DELTA_OPS, SMOOTH_OPS, delta_bound_records, delta_records
from quad import gauss_moments, shd1, shd_moments


_delta_records = functools.cache(delta_records)  # every op's records, computed once


@pytest.mark.parametrize("expr", [op[0] for op in DELTA_OPS])
def test_delta_method(expr):
    """E is the plain op at the mean; Var = f'(mu)^2 sigma^2 (f' = 0 for step-like ops)."""
    mus = next(op[3] for op in DELTA_OPS if op[0] == expr)
    recs = [r for r in _delta_records() if r[0] == expr]
    assert len(recs) == len(mus), (expr, len(recs), mus)  # one record at each mean
    bad = [r[4] for r in recs if not r[5]]
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("expr", [op[0] for op in SMOOTH_OPS])
def test_delta_variance_error_is_order_v2(expr):
    recs = [r for r in delta_bound_records() if r[0].startswith(expr + " ")]
    bad = [r[4] for r in recs if not r[5]]
    assert recs and not bad, "\n".join(bad)


def test_delta_relative_error_falls_100x_per_decade():
    """docs/smoothing.md#exact: 'The relative error falls by 100x per decade of sigma' (sin, mu = 2)."""
    rel = []
    for s in (1e-2, 1e-3):
        _, v = shd1("sin(x)", "exact", s, [2.0])
        ref = gauss_moments(math.sin, 2.0, s)
        rel.append(abs(v[0] - ref.Var) / ref.Var)
    assert 80.0 < rel[0] / rel[1] < 125.0, rel


@pytest.mark.parametrize("sigma", [1e-200, 1e-12])
@pytest.mark.parametrize("expr", [op[0] for op in DELTA_OPS])
def test_sigma_to_zero(expr, sigma):
    _, f, d, mus = next(op for op in DELTA_OPS if op[0] == expr)
    mus = np.asarray(mus, float)
    m, v = shd1(expr, "exact", sigma, mus)
    with np.errstate(all="ignore"):
        np.testing.assert_allclose(m, f(mus), rtol=1e-15, atol=0)
        want = d(mus) ** 2 * (sigma * sigma)  # sigma^2 underflows to 0 at 1e-200
    np.testing.assert_allclose(v, want, rtol=1e-12, atol=0)
    if sigma == 1e-200:
        assert np.all(v == 0.0)


AB = {"a": 0.3, "b": 0.02}
AB_PTS = {"a": np.array([-1.0, 0.5, 2.0]), "b": np.array([4.0, -0.7, 1.5])}


@pytest.mark.parametrize("expr,var", [
    ("a * b", lambda a, b, va, vb: b * b * va + a * a * vb),
    ("a / b", lambda a, b, va, vb: va / b ** 2 + a * a * vb / b ** 4),
    ("a - 2.0 * b", lambda a, b, va, vb: va + 4.0 * vb),
    ("atan(a, b)", lambda a, b, va, vb: (b * b * va + a * a * vb) / (a * a + b * b) ** 2),
    ("max(a, b)", lambda a, b, va, vb: np.where(a > b, va, vb)),
    ("pow(a, b)", lambda a, b, va, vb: (b * np.abs(a) ** (b - 1)) ** 2 * va
     + (np.abs(a) ** b * np.log(np.abs(a))) ** 2 * vb),
])
def test_binary_delta(expr, var):
    src = "float main(float a, float b) { return %s; }" % expr
    pts = AB_PTS if expr != "pow(a, b)" else {"a": np.array([0.5, 2.0, 3.0]), "b": AB_PTS["b"]}
    m, v = shd_moments(src, "exact", AB, pts)
    a, b = pts["a"], pts["b"]
    want = var(a, b, AB["a"] ** 2, AB["b"] ** 2)
    np.testing.assert_allclose(v, want, rtol=1e-12)


@pytest.mark.parametrize("rule", ["exact", "exact:rho=zero", "exact:rho=affine"])
def test_same_node_is_rho_one(rule):
    """x * x: the same node on both sides is exactly rho = 1, so Var = (2 mu)^2 v."""
    m, v = shd_moments("float main(float x) { return x * x; }", rule, {"x": 0.1},
                       {"x": [-2.0, 0.5, 3.0]})
    np.testing.assert_allclose(v, (2 * np.array([-2.0, 0.5, 3.0])) ** 2 * 0.01, rtol=1e-13)
    m, v = shd_moments("float main(float x) { return x - x; }", rule, {"x": 0.1}, {"x": [0.5]})
    assert v[0] == 0.0


@pytest.mark.parametrize("rule", ["exact", "exact:rho=affine"])
def test_node_by_node_equals_gradient_form(rule):
    """docs/smoothing.md#exact: with the affine rho, exact per node == grad f^T Sigma grad f. The exact
    rule's rho parameter lists affine first, i.e. as its default (lang/rules/exact.py: 'affine
    by default, so a chain of exact nodes propagates sigma exactly like the Jacobian')."""
    src = "float main(float x, float y, float z) { return sin(x * y) + x / y - exp(0.3 * z) * y; }"
    s = {"x": 0.1, "y": 0.05, "z": 0.2}
    pts = {"x": np.array([0.3, -1.0]), "y": np.array([1.5, 2.0]), "z": np.array([0.0, 1.0])}
    m, v = shd_moments(src, rule, s, pts)
    x, y, z = pts["x"], pts["y"], pts["z"]
    fx = y * np.cos(x * y) + 1 / y
    fy = x * np.cos(x * y) - x / y ** 2 - np.exp(0.3 * z)
    fz = -0.3 * np.exp(0.3 * z) * y
    want = fx ** 2 * s["x"] ** 2 + fy ** 2 * s["y"] ** 2 + fz ** 2 * s["z"] ** 2
    np.testing.assert_allclose(m, np.sin(x * y) + x / y - np.exp(0.3 * z) * y, rtol=1e-15)
    np.testing.assert_allclose(v, want, rtol=1e-12)
