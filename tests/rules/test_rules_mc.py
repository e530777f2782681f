"""The Monte-Carlo rule mc(n) (docs/smoothing.md#mcn): unbiased mean with error sd sigma_Y/sqrt(n),
E[Var estimate] = (n-1)/n sigma_Y^2, for every op; deterministic. With independent draws
(pattern random) the normals are a hash of the point index, so R points with the same mean are
R independent replicates; the default pattern's points share its few randomised copies (so
its statistics over seeds are tests/test_patterns.py's), and its error is below random's."""
import math

import numpy as np
import pytest

from quad import gauss2_hermite, gauss_moments, gauss_moments_gl, shd1, shd_moments

NS = (2, 4, 8, 16, 32)


def replicates(expr, n, sigma, mu, r, pattern="random"):
    m, v = shd1(expr, f"mc:{n}", sigma, np.full(r, float(mu)), pattern)
    return m, v


def test_rate_one_over_sqrt_n():
    """RMS error of the mean over R = 4000 replicates is sigma_Y/sqrt(n) (within 6%, ~5 SE)
    and halves per 4x n."""
    mu, s, r = 0.7, 0.5, 4000
    ref = gauss_moments(math.sin, mu, s)
    sd = math.sqrt(ref.Var)
    rms = {}
    for n in NS:
        m, _ = replicates("sin(x)", n, s, mu, r)
        rms[n] = math.sqrt(np.mean((m - ref.E) ** 2))
        assert abs(rms[n] * math.sqrt(n) / sd - 1.0) < 0.06, (n, rms[n] * math.sqrt(n) / sd)
    for n in NS[:-2]:
        assert 1.8 < rms[n] / rms[4 * n] < 2.2, (n, rms[n] / rms[4 * n])
    for n in NS:  # the default pattern: less error at every n, under half of it from n = 8
        m, _ = replicates("sin(x)", n, s, mu, r, pattern=None)
        pattern_rms = math.sqrt(np.mean((m - ref.E) ** 2))
        assert pattern_rms < (0.9 if n < 8 else 0.5) * rms[n], (n, pattern_rms, rms[n])


MC_OPS = [  # (expr, mu, sigma): every op, means inside the domain (the Gaussian stays there)
    ("sin(x)", 0.7, 0.5), ("cos(x)", 0.7, 0.5), ("tan(x)", 0.3, 0.05), ("asin(x)", 0.3, 0.04),
    ("acos(x)", -0.3, 0.04), ("atan(x)", 0.5, 1.0), ("exp(x)", 0.2, 0.5), ("exp2(x)", 0.2, 0.5),
    ("log(x)", 3.0, 0.2), ("log2(x)", 3.0, 0.2), ("sqrt(x)", 3.0, 0.2),
    ("inversesqrt(x)", 3.0, 0.2), ("pow(x, 2.5)", 3.0, 0.2), ("pow(x, 3.0)", -0.5, 1.0),
    ("1.0 / x", 3.0, 0.2), ("abs(x)", 0.1, 0.5), ("sign(x)", 0.1, 0.5), ("floor(x)", 0.3, 0.7),
    ("ceil(x)", 0.3, 0.7), ("fract(x)", 0.3, 0.7), ("mod(x, 2.5)", 1.0, 1.5),
    ("min(x, 0.5)", 0.3, 0.5), ("max(x, 0.5)", 0.3, 0.5), ("hmax(x, 0.5)", 0.3, 0.5),
    ("hmin(x, 0.5)", 0.3, 0.5), ("clamp(x, 0.0, 1.0)", 0.3, 0.5), ("step(0.25, x)", 0.3, 0.5),
    ("smoothstep(0.0, 1.0, x)", 0.3, 0.5), ("x < 0.25 ? 1.0 : 0.0", 0.3, 0.5),
    ("x <= 0.25 ? 1.0 : 0.0", 0.3, 0.5), ("x > 0.25 ? 1.0 : 0.0", 0.3, 0.5),
    ("x >= 0.25 ? 1.0 : 0.0", 0.3, 0.5), ("x == 0.25 ? 1.0 : 0.0", 0.3, 0.5),
    ("x != 0.25 ? 1.0 : 0.0", 0.3, 0.5), ("(x > 0.0 && x < 1.0) ? 1.0 : 0.0", 0.3, 0.5),
    ("(x < 0.0 || x > 1.0) ? 1.0 : 0.0", 0.3, 0.5), ("!(x < 0.25) ? 1.0 : 0.0", 0.3, 0.5),
    ("x > 0.0 ? x : -x", 0.1, 0.5), ("-x", 0.3, 0.5), ("x + 1.0", 0.3, 0.5),
    ("x - 1.0", 0.3, 0.5), ("x * 3.0", 0.3, 0.5), ("x / 3.0", 0.3, 0.5), ("atan(x, 1.0)", 0.3, 0.5),
]


def _plain(expr):
    """The op as a vectorised function, through shd's own interpreter (the plain program)."""
    from shd_lang.compile import compile_source
    from shd_lang.interp import evaluate

    dag = compile_source("float main(float x) { return %s; }" % expr)
    return lambda x: evaluate(dag, {"x": np.asarray(x, float)})[0]


def _truth(expr, mu, s):
    breaks = (0.0, 0.25, 0.5, 1.0, 2.5, 5.0) + tuple(float(k) for k in range(-10, 11))
    return gauss_moments_gl(_plain(expr), mu, s, breaks)


@pytest.mark.parametrize("expr,mu,sigma", MC_OPS)
def test_every_op_unbiased(expr, mu, sigma):
    """mc(16) over R = 2000 replicates: the mean of the estimates is within 5 standard errors of
    E, and the mean of the Var estimates within 5 SE of (n-1)/n Var."""
    n, r = 16, 2000
    ref = _truth(expr, mu, sigma)
    m, v = replicates(expr, n, sigma, mu, r)
    assert np.all(np.isfinite(m)) and np.all(v >= 0)
    se = math.sqrt(ref.Var / (n * r))
    assert abs(m.mean() - ref.E) <= 5 * se + 1e-14, (m.mean(), ref.E, se)
    se_v = v.std() / math.sqrt(r)
    assert abs(v.mean() - (n - 1) / n * ref.Var) <= 5 * se_v + 1e-14, (v.mean(), ref.Var, se_v)


def test_group_of_nodes_two_inputs():
    """A whole program under mc(16): one group, inputs independent (docs/smoothing.md#mcn)."""
    src = "float main(float x, float y) { return sin(x * y) + x; }"
    n, r = 16, 3000
    sx, sy, mx, my = 0.4, 0.3, 0.5, 1.5
    ref = gauss2_hermite(lambda a, b: np.sin(a * b) + a, mx, sx, my, sy, n=60)
    m, v = shd_moments(src, f"mc:{n}", {"x": sx, "y": sy}, {"x": np.full(r, mx), "y": np.full(r, my)},
                       "random")
    se = math.sqrt(ref.Var / (n * r))
    assert abs(m.mean() - ref.E) <= 5 * se
    assert abs(v.mean() - (n - 1) / n * ref.Var) <= 5 * v.std() / math.sqrt(r)
    rms = math.sqrt(np.mean((m - ref.E) ** 2))
    assert abs(rms * math.sqrt(n) / math.sqrt(ref.Var) - 1.0) < 0.08


def test_deterministic_and_per_point():
    m1, v1 = replicates("sin(x)", 8, 0.5, 0.7, 50)
    m2, v2 = replicates("sin(x)", 8, 0.5, 0.7, 50)
    assert np.array_equal(m1, m2) and np.array_equal(v1, v2)
    assert len(set(m1.tolist())) == 50  # every point draws its own samples


@pytest.mark.parametrize("sigma", [0.0, 1e-200])
def test_zero_sigma_is_the_plain_value(sigma):
    """sigma = 0 (a uniform input) and sigma = 1e-200 (v underflows): no sampling noise."""
    sig = {"x": sigma} if sigma else {}
    m, v = shd_moments("float main(float x) { return sin(x); }", "mc:8", sig, {"x": [0.3, 2.0]})
    np.testing.assert_allclose(m, np.sin([0.3, 2.0]), rtol=1e-15)
    assert np.all(v == 0.0)
