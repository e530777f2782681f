"""Products with a repeated random factor under the gaussian rule (lang/rules/gaussian_arith.py,
`repeated_factors`): x*x*x is x^3 with exact Gaussian moments, and (s*x)*x is s * x^2 with s and
x independent, against Gauss-Hermite quadrature (exact for these polynomials)."""
import numpy as np
import pytest

from shd_lang.compile import compile_source
from shd_lang.interp import evaluate
from shd_lang.rules.lower import lower
from shd_lang.rules.schedule import Schedule

Z, W = np.polynomial.hermite_e.hermegauss(40)
W = W / W.sum()


def smoothed(src, sigmas, point, rule="gaussian"):
    dag = compile_source(src)
    sm = lower(dag, Schedule.uniform(rule), sigmas)
    return evaluate(sm.dag, point)[:, 0]


@pytest.mark.parametrize("n", [3, 4, 5, 7])
@pytest.mark.parametrize("mu,sigma", [(1.5, 0.6), (-0.3, 2.0), (0.0, 1e-3)])
def test_a_repeated_factor_is_an_exact_power(n, mu, sigma):
    src = "float main(float x) { return " + " * ".join(["x"] * n) + "; }"
    m, v = smoothed(src, {"x": sigma}, {"x": mu})
    vals = (mu + sigma * Z) ** n
    e = (W * vals).sum()
    var = (W * (vals - e) ** 2).sum()
    assert m == pytest.approx(e, rel=1e-12, abs=1e-15)
    assert v == pytest.approx(var, rel=1e-9, abs=1e-15)


def test_reassociation_squares_the_repeated_factor():
    """(s*x)*x with s, x independent: E = mu_s E[x^2], Var = E[s^2] E[x^4] - E^2."""
    m, v = smoothed("float main(float x, float s) { return (s * x) * x; }",
                    {"x": 0.6, "s": 0.3}, {"x": 1.5, "s": 2.0})
    ex2 = 1.5 ** 2 + 0.36
    ex4 = (W * (1.5 + 0.6 * Z) ** 4).sum()
    es2 = 4.0 + 0.09
    assert m == pytest.approx(2.0 * ex2, rel=1e-12)
    assert v == pytest.approx(es2 * ex4 - (2.0 * ex2) ** 2, rel=1e-9)


def test_node_by_node_was_wrong_and_affine_keeps_it():
    """rho=affine keeps the node-by-node product (its correlations are its own): x^2 times x
    with Cov from the gradients, which is not x^3's exact mean either."""
    m, _ = smoothed("float main(float x) { return x * x * x; }", {"x": 0.6}, {"x": 1.5},
                    "gaussian:rho=affine")
    assert abs(m - 4.995) > 1e-3
