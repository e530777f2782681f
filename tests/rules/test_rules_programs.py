"""Program-level claims of docs/smoothing.md#dorn and #correlation-rhozeroaffinesampled: the Dorn
baseline's exactness class, its sigma table and its known weakness, and the adaptive Gaussian
rule's exact classes."""
import math

import numpy as np
import pytest

from quad import gauss_moments, shd1, shd_moments

XYZ = "float main(float x, float y, float z) { %s }"
# (means, sigmas) of x, y, z; the first is the worst case of the rules' verification table
XYZ_POINTS = [((2.0, 0.5, -1.0), (1.0, 2.0, 0.01)), ((0.0, 0.0, 0.0), (1e-3, 3.0, 1.0)),
              ((-1.3, 4.0, 0.2), (0.3, 0.05, 0.5)), ((10.0, -2.0, 3.0), (1e-6, 1e-6, 1e-6))]


def _run(body, rule, point):
    (mx, my, mz), (sx, sy, sz) = point
    m, v = shd_moments(XYZ % body, rule, {"x": sx, "y": sy, "z": sz},
                       {"x": [mx], "y": [my], "z": [mz]})
    return m[0], v[0]


def _e_gauss(point):
    """E[((2x)^2 + cos y) z^2] for independent Gaussians."""
    (mx, my, mz), (sx, sy, sz) = point
    return (4.0 * (mx * mx + sx * sx) + math.cos(my) * math.exp(-0.5 * sy * sy)) * (mz * mz + sz * sz)


DORN_CLASS = ["float a = 2.0 * x; return (a * a + cos(y)) * (z * z);",
              "return (pow(2.0 * x, 2.0) + cos(y)) * pow(z, 2.0);"]


@pytest.mark.parametrize("point", XYZ_POINTS)
@pytest.mark.parametrize("body", DORN_CLASS)
@pytest.mark.parametrize("rule", ["dorn", "gaussian", "gaussian:rho=affine"])
def test_exact_class_mean(rule, body, point):
    """docs/smoothing.md#dorn: the Dorn mean is exact for linear combinations and separable products of
    f(ax + b) with tabled f: ((2x)^2 + cos y) z^2 (verified to 1e-14 there)."""
    e, _ = _run(body, rule, point)
    want = _e_gauss(point)
    assert abs(e - want) <= 1e-13 * max(1.0, abs(want)), (e, want)


@pytest.mark.parametrize("point", XYZ_POINTS)
@pytest.mark.parametrize("rule", ["gaussian", "gaussian:rho=affine"])
def test_gaussian_exact_class_mean(rule, point):
    """The verification table's 'f.Gaussian mean, ((2x+y)^2+cos(y-2x)) z^2 (exact class)': the
    mean is exact with either rho (2x + y and y - 2x are exactly Gaussian; z is independent
    of the rest, so the product's mean has no covariance term)."""
    (mx, my, mz), (sx, sy, sz) = point
    e, _ = _run("float a = 2.0 * x + y; return (a * a + cos(y - 2.0 * x)) * (z * z);", rule, point)
    va, vb = 4 * sx * sx + sy * sy, sy * sy + 4 * sx * sx
    want = (((2 * mx + my) ** 2 + va) + math.cos(my - 2 * mx) * math.exp(-0.5 * vb)) * (mz * mz + sz * sz)
    assert abs(e - want) <= 1e-13 * max(1.0, abs(want)), (e, want)


AFFINE_BODY = "float a = 2.0 * x + y; float b = y - 2.0 * x + z; return 3.0 * a - b;"  # 8x + 2y - z


@pytest.mark.parametrize("point", XYZ_POINTS)
def test_gaussian_affine_program_var_exact_with_affine_rho(point):
    """The verification table's 'f.Gaussian var of affine program, rho affine (exact)'."""
    (mx, my, mz), (sx, sy, sz) = point
    e, v = _run(AFFINE_BODY, "gaussian:rho=affine", point)
    want = 64 * sx * sx + 4 * sy * sy + sz * sz
    assert abs(e - (8 * mx + 2 * my - mz)) <= 1e-13 * max(1.0, abs(e))
    assert abs(v - want) <= 1e-12 * want, (v, want)


def test_gaussian_affine_program_rho_zero_is_the_independent_sum():
    """With rho = 0 the same program treats a and b as independent (documented as wrong:
    Appendix A 'f.Gaussian var of affine program, rho = 0 | info')."""
    point = XYZ_POINTS[2]  # (at XYZ_POINTS[0] the two happen to coincide)
    _, (sx, sy, sz) = point
    _, v = _run(AFFINE_BODY, "gaussian", point)
    indep = 9 * (4 * sx * sx + sy * sy) + (sy * sy + 4 * sx * sx + sz * sz)
    assert abs(v - indep) <= 1e-12 * indep
    assert abs(v - (64 * sx * sx + 4 * sy * sy + sz * sz)) > 1.0


@pytest.mark.parametrize("sigma", [1e-6, 0.5, 30.0])
def test_same_node_x_minus_x(sigma):
    """Var(x - x) = 0 and Var(x + x) = 4 v under the Gaussian rule (rho = 1 for the same
    node); Dorn gives Var(x - x) = (2 sigma)^2, the paper's known weakness (docs/smoothing.md#dorn)."""
    def run(expr, rule):
        m, v = shd1(expr, rule, sigma, [0.3, -7.0])
        return m, v
    for rule in ("gaussian", "gaussian:rho=affine"):
        m, v = run("x - x", rule)
        assert np.all(m == 0.0) and np.all(v == 0.0)
        m, v = run("x + x", rule)
        np.testing.assert_allclose(m, [0.6, -14.0], rtol=1e-15)
        np.testing.assert_allclose(v, 4 * sigma * sigma, rtol=1e-15)
    m, v = run("x - x", "dorn")
    assert np.all(m == 0.0)
    np.testing.assert_allclose(v, (2 * sigma) ** 2, rtol=1e-15)


S_DORN = {"x": 0.3, "y": 0.7}
XY = "float main(float x, float y) { return %s; }"


@pytest.mark.parametrize("expr,sigma", [
    ("x + y", 0.3 + 0.7), ("x - y", 0.3 + 0.7), ("x * y", 0.3 * 0.7), ("x / y", 0.3 / 0.7),
    ("3.0 * x", 0.9), ("x * -3.0", 0.9), ("x / 4.0", 0.075), ("-x", 0.3),
    ("sin(x)", 0.3), ("pow(x, 2.0)", 0.3), ("mod(x, 20.0)", 0.3), ("atan(y, x)", 0.5),
    ("clamp(x, 0.0, y)", 0.5), ("smoothstep(0.0, 1.0, x)", 0.3), ("x * x", 0.09),
])
def test_dorn_sigma_table(expr, sigma):
    """docs/smoothing.md#dorn's sigma table, including the YB18 fix (constant factors scale sigma) and
    the averaging of only the non-zero input sigmas (x^2 keeps sigma_x, not sigma_x / 2)."""
    _, v = shd_moments(XY % expr, "dorn", S_DORN, {"x": [0.4, 1.7], "y": [2.0, -1.5]})
    np.testing.assert_allclose(v, sigma * sigma, rtol=1e-14)


@pytest.mark.parametrize("expr,mean", [
    ("sin(x)", lambda mx, sx: math.sin(mx) * math.exp(-0.5 * sx * sx)),
    ("exp(x)", lambda mx, sx: math.exp(mx + 0.5 * sx * sx)),
    ("pow(x, 2.0)", lambda mx, sx: mx * mx + sx * sx),
])
def test_dorn_mean_is_the_gaussian_table_mean(expr, mean):
    m, _ = shd1(expr, "dorn", 0.3, [0.4, -1.2])
    np.testing.assert_allclose(m, [mean(0.4, 0.3), mean(-1.2, 0.3)], rtol=1e-14)


def test_figure3_sin_x2():
    """docs/smoothing.md#dorn: on sin(x^2) at sigma = 0.25 Dorn is off by ~0.31 and the adaptive
    Gaussian rule by 0.044 (worst over mu in [-3, 3]). Documented degradation, asserted
    loosely: Gaussian <= 0.05, Dorn >= 0.2."""
    mus = np.linspace(-3.0, 3.0, 13)
    truth = np.array([gauss_moments(lambda x: math.sin(x * x), mu, 0.25).E for mu in mus])
    worst = {}
    for rule in ("gaussian", "dorn"):
        m, _ = shd1("sin(x * x)", rule, 0.25, mus)
        worst[rule] = float(np.max(np.abs(m - truth)))
    assert worst["gaussian"] <= 0.05 and worst["dorn"] >= 0.2, worst


def _phi_cdf(z):
    return 0.5 * math.erfc(-z / math.sqrt(2.0))


@pytest.mark.parametrize("expr,moments,c", [
    ("sin(x) < 0.5 ? 1.0 : 0.0",
     lambda m, s: (math.sin(m) * math.exp(-s * s / 2),
                   -math.expm1(-s * s) * (-math.expm1(-s * s) / 2 + math.exp(-s * s) * math.cos(m) ** 2)), 0.5),
    ("x * x < 1.0 ? 1.0 : 0.0", lambda m, s: (m * m + s * s, 4 * m * m * s * s + 2 * s ** 4), 1.0),
    ("exp(x) < 2.0 ? 1.0 : 0.0",
     lambda m, s: (math.exp(m + s * s / 2), math.exp(2 * m + s * s) * math.expm1(s * s)), 2.0),
])
@pytest.mark.parametrize("mu,sigma", [(0.5236, 0.3), (0.9, 0.3), (-0.2, 0.05)])
def test_comparison_of_a_smoothed_value(expr, moments, c, mu, sigma):
    """A comparison whose operand is itself smoothed (not an input): the Gaussian rule models
    the operand as N(E, Var) with its exact moments, so P(A < c) = Phi((c - E)/sd(A))
    (docs/smoothing.md#abs-sign-step-and-comparisons; theta = sd of A since c is constant)."""
    e, v = moments(mu, sigma)
    p = _phi_cdf((c - e) / math.sqrt(v))
    m, var = shd1(expr, "gaussian", sigma, [mu])
    assert abs(m[0] - p) <= 1e-12 and abs(var[0] - p * (1 - p)) <= 1e-12, (m[0], var[0], p)


@pytest.mark.parametrize("expr,p", [
    ("!(x < 0.0) ? 1.0 : 0.0", lambda mu, s: _phi_cdf(mu / s)),
    ("(x > 0.0 && x < 1.0) ? 1.0 : 0.0", lambda mu, s: _phi_cdf(mu / s) * _phi_cdf((1 - mu) / s)),
])
def test_logic_of_comparisons(expr, p):
    """not is exact; and of two events of the same x is computed as if independent
    (lang/rules/gaussian_arith.py logic rule): P = P1 P2. Either way a probability in (0, 1),
    not the 0/1 of the plain op."""
    for mu, s in ((0.0, 0.3), (0.4, 0.3), (0.9, 0.1)):
        m, v = shd1(expr, "gaussian", s, [mu])
        want = p(mu, s)
        assert abs(m[0] - want) <= 1e-12 and abs(v[0] - want * (1 - want)) <= 1e-12, (mu, s, m[0], want)
