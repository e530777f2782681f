"""Property tests over wide ranges for every one-input (op, rule) case of grid.py:
sigma log-uniform in [1e-6, 1e3], mu uniform in [-1e3, 1e3], on/near the op's breakpoints and
singular points (offsets 0 and +-1e-12..1), or +-1e6. At each drawn (mu, sigma):
- wherever the true convolution (the rule's own kernel) is finite, shd's mean and variance
  are finite and the variance is >= 0; where the mean sits on or past a compact kernel's
  domain edge (r = 0) shd returns the plain value with variance 0; nowhere else NaN (exp
  past overflow may saturate to inf);
- a bounded op's mean lies in [inf f, sup f] and its variance is <= (sup f - inf f)^2 / 4
  (Popoviciu), at sigma and at sigma = 1e-12;
- sigma -> 0: sigma = 1e-200 (v underflows) gives exactly the plain value and Var 0;
  sigma = 1e-12, away from breakpoints (by 1e-6), gives the plain value to 1e-9 and
  sd <= 2 |f'| sigma (|f'| by a central difference of the plain op).
To vary sigma per point, the program is `x = m + s * u` with u ~ N(0, 1) and uniforms m, s
(the affine rules make x exactly N(m, s^2)); the three sigmas of an example are three points
of one evaluation. Cases that differ from an earlier one only in a constant (more powers,
divisors, bounds, ...) are marked slow.
"""
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from grid import CASES
from quad import shd_moments

POINT_SRC = "float main(float u, float m, float s) { float x = m + s * u; return %s; }"


def smoothed(expr, rule, mus, sigmas):
    mus = np.asarray(mus, float)
    return shd_moments(POINT_SRC % expr, rule, {"u": 1.0},
                       {"u": np.zeros_like(mus), "m": mus, "s": np.asarray(sigmas, float)})


def _period(case):
    if case.op.startswith(("fract", "floor", "ceil")):
        return 1.0
    if case.op.startswith("mod"):
        return abs(float(case.op.split(",")[1].rstrip(")")))
    return None


def mu_strategy(case):
    specials = list(case.breaks) or [0.0]
    offset = st.one_of(st.just(0.0),
                       st.builds(lambda sgn, e: sgn * 10.0 ** e, st.sampled_from([-1.0, 1.0]),
                                 st.floats(-12, 0)))
    period = _period(case)
    shift = st.integers(-3, 3) if period else st.just(0)
    near = st.builds(lambda b, k, d: b + k * (period or 0.0) + d, st.sampled_from(specials),
                     shift, offset)
    return st.one_of(st.floats(-1e3, 1e3), near, st.sampled_from([1e6, -1e6 + 0.3]))


SIGMA = st.builds(lambda e: 10.0 ** e, st.floats(-6, 3))


def _family(case):
    name = case.expr.split("(")[0].strip() if "(" in case.expr else case.op
    return (name, case.rules, case.note.split()[0] if case.note else "")


def _params():
    out, seen = [], set()
    for c in CASES:
        fam = _family(c)
        marks = (pytest.mark.slow,) if fam in seen else ()
        seen.add(fam)
        out.append(pytest.param(c, id=f"{c.op}-{'+'.join(c.rules)}", marks=marks))
    return out


def _plain_dag(expr):
    from shd_lang.compile import compile_source

    if expr not in _PLAIN:
        _PLAIN[expr] = compile_source("float main(float x) { return %s; }" % expr)
    return _PLAIN[expr]


_PLAIN: dict = {}


def _plain(case, x, n=3):
    """The plain op by shd's interpreter (its semantics), on an n-point array like the smoothed
    run (numpy's SIMD paths may differ in the last bit between array lengths)."""
    from shd_lang.interp import evaluate

    return float(evaluate(_plain_dag(case.expr), {"x": np.full(n, x + 0.0)})[0, 0])


def _same(a, b):
    """Equal, both NaN, or within 2 ulp (numpy's vectorised transcendental functions)."""
    if a == b or (np.isnan(a) and np.isnan(b)):
        return True
    return bool(np.isfinite(a) and np.isfinite(b) and abs(a - b) <= 2 * np.spacing(abs(b)))


def _far_from_breaks(case, mu, dist):
    if not case.breaks:
        return True
    period = _period(case)
    for b in case.breaks:
        d = abs(mu - b)
        if period:
            d = abs((mu - b + 0.5 * period) % period - 0.5 * period)
        if d <= dist * max(1.0, abs(mu)):
            return False
    return True


@pytest.mark.parametrize("case", _params())
def test_properties(case):
    @given(mu=mu_strategy(case), sigma=SIGMA)
    def check(mu, sigma):
        mu, sigma = float(mu), float(sigma)
        plain = _plain(case, mu)
        inside = bool(case.domain(mu, sigma))
        for rule in case.rules:
            mean, var = smoothed(case.expr, rule, [mu, mu, mu], [sigma, 1e-200, 1e-12])
            at = f"{case.expr} [{rule}] mu={mu!r}"
            m, v = mean[0], var[0]
            if inside:
                assert np.isfinite(m) and np.isfinite(v) and v >= 0, \
                    f"{at} sigma={sigma!r}: non-finite or negative inside the domain: {m!r}, {v!r}"
            elif case.r is not None and case.r(mu) == 0:
                assert _same(m, plain) and v == 0, \
                    f"{at} sigma={sigma!r}: at/past the domain edge, not the plain {plain!r}: {m!r}, {v!r}"
            if case.r is None:
                assert not (np.isnan(m) or np.isnan(v)), f"{at} sigma={sigma!r}: NaN: {m!r}, {v!r}"
            if case.bounds is not None:
                lo, hi = case.bounds
                slack = 1e-12 * (1.0 + abs(lo) + abs(hi))
                for k, s in ((0, sigma), (2, 1e-12)):
                    if case.domain(mu, s):
                        assert lo - slack <= mean[k] <= hi + slack and \
                            var[k] <= (hi - lo) ** 2 / 4 * (1 + 1e-9) + slack, \
                            f"{at} sigma={s!r}: outside the bounds {case.bounds}: {mean[k]!r}, {var[k]!r}"
            # sigma -> 0
            assert _same(mean[1], plain) and var[1] == 0.0, \
                f"{at} sigma=1e-200: not the plain op {plain!r}: {mean[1]!r}, {var[1]!r}"
            if _far_from_breaks(case, mu, 1e-6) and case.domain(mu, 1e-12) and np.isfinite(plain):
                d = 1e-7 * max(abs(mu), 1e-4)
                lip = abs(_plain(case, mu + d) - _plain(case, mu - d)) / (2 * d)
                scale = max(1.0, abs(plain))
                if np.isfinite(lip):
                    assert abs(mean[2] - plain) <= 1e-9 * scale and \
                        np.sqrt(var[2]) <= 2 * lip * 1e-12 + 1e-9 * scale, \
                        f"{at} sigma=1e-12: not ~ the plain op {plain!r} (|f'| ~ {lip:.3g}): " \
                        f"{mean[2]!r}, {var[2]!r}"
    check()
