"""Hard cases as explicit scenarios: means exactly on and 1e-6 next to discontinuities, near
singular points, |mu| = 1e6, sigma from 1e-6 to 1e3, exp near overflow. Each scenario runs
a grid.py case (same reference and tolerance as test_rules_accuracy) at its own means."""
import math

import numpy as np
import pytest

from grid import CASES, NEAR_OVERFLOW, run_case
from quad import exp_moments, shd1

HALF_PI = math.pi / 2


def find(op, rule, note_prefix=""):
    for c in CASES:
        if c.op == op and rule in c.rules and c.note.startswith(note_prefix):
            return c
    raise KeyError((op, rule, note_prefix))


def on_and_next_to(*points, d=1e-6):
    return [p + o for p in points for o in (0.0, -d, d)]


SCENARIOS = [
    # (id, op label, rule, note prefix, mus, sigmas)
    ("fract at integers", "fract", "gaussian", "", on_and_next_to(0.0, 1.0, -2.0, 1e6), (1e-6, 1e-3, 1e3)),
    ("floor at integers", "floor", "gaussian", "", on_and_next_to(0.0, 1.0, -2.0, 1e6), (1e-6, 1e-3, 1e3)),
    ("ceil at integers", "ceil", "gaussian", "", on_and_next_to(0.0, -2.0, 1e6), (1e-6, 1e3)),
    ("mod at multiples", "mod(x,2.5)", "gaussian", "", on_and_next_to(0.0, 2.5, -5.0, 1e6), (1e-6, 1e3)),
    ("fract box at integers", "fract", "box", "box", on_and_next_to(0.0, 1.0, -2.0), (1e-6, 1e-3, 1e3)),
    ("fract tent at integers", "fract", "tent", "tent", on_and_next_to(0.0, 1.0, -2.0), (1e-6, 1e-3, 1e3)),
    ("floor box at integers", "floor", "box", "box", on_and_next_to(0.0, -2.0), (1e-6, 1e3)),
    ("floor tent at integers", "floor", "tent", "tent", on_and_next_to(0.0, -2.0), (1e-6, 1e3)),
    ("fract truncated at integers", "fract", "truncated", "", on_and_next_to(0.0, 1.0), (1e-6, 0.02, 1e3)),
    ("step at the edge", "step(0.25,x)", "gaussian", "", on_and_next_to(0.25), (1e-6, 1e-3, 1e3)),
    ("smoothstep at the edges", "smoothstep(0.0,1.0,x)", "gaussian", "", on_and_next_to(0.0, 1.0), (1e-6, 1e-3, 1e3)),
    ("narrow smoothstep", "smoothstep(0.0,0.001,x)", "gaussian", "", on_and_next_to(0.0, 0.001), (1e-6, 1e-3, 1.0)),
    ("clamp at the edges", "clamp(x,0.0,1.0)", "gaussian", "", on_and_next_to(0.0, 1.0), (1e-6, 1e-3, 1e3)),
    ("abs at 0", "abs", "gaussian", "", on_and_next_to(0.0), (1e-6, 1e-3, 1e3)),
    ("sign at 0", "sign", "gaussian", "", on_and_next_to(0.0), (1e-6, 1e-3, 1e3)),
    ("max at the kink", "max(x,1.5)", "gaussian", "", on_and_next_to(1.5), (1e-6, 1e-3, 1e3)),
    ("1/x near 0", "1/x", "box", "box", [-1e-3, -1e-6, 0.0, 1e-6, 1e-3], (1e-6, 1e-3, 1.0)),
    ("1/x near 0 (tent)", "1/x", "tent", "tent", [-1e-3, -1e-6, 1e-6, 1e-3], (1e-6, 1e-3, 1.0)),
    ("log near 0", "log", "box", "box", [-1.0, 0.0, 1e-6, 1e-3], (1e-6, 1e-3, 1.0)),
    ("log near 0 (tent)", "log", "tent", "tent", [-1.0, 0.0, 1e-6, 1e-3], (1e-6, 1e-3, 1.0)),
    ("sqrt near 0", "sqrt", "box", "box", [-1.0, 0.0, 1e-6, 1e-3], (1e-6, 1e-3, 1.0)),
    ("inversesqrt near 0", "inversesqrt", "tent", "tent", [0.0, 1e-6, 1e-3], (1e-6, 1e-3, 1.0)),
    ("pow(x,-2) near 0", "pow(x,-2)", "box", "box", [-1e-3, 1e-6, 1e-3], (1e-6, 1e-3, 1.0)),
    ("asin at +-1", "asin", "box", "box", [-1.0, -1.0 + 1e-6, 1.0 - 1e-6, 1.0, 1.5], (1e-6, 1e-3, 1.0)),
    ("acos at +-1", "acos", "tent", "tent", [-1.0, -1.0 + 1e-6, 1.0 - 1e-6, 1.0], (1e-6, 1e-3, 1.0)),
    ("tan at its poles", "tan", "box", "box", [HALF_PI - 1e-6, HALF_PI + 1e-6, -HALF_PI + 1e-3, 3 * HALF_PI - 1e-6],
     (1e-6, 1e-3, 1.0, 1e3)),
    ("tan at its poles (tent)", "tan", "tent", "tent", [HALF_PI - 1e-6, HALF_PI + 1e-6, -HALF_PI + 1e-3],
     (1e-6, 1e-3, 1.0)),
    ("sin at 1e6", "sin", "gaussian", "", [1e6, -1e6 + 0.3, 1e6 + 1e-6], (1e-6, 1e-3, 1.0, 1e3)),
    ("cos at 1e6", "cos", "gaussian", "", [1e6, -1e6 + 0.3], (1e-6, 1e-3, 1e3)),
    ("fract at 1e6", "fract", "gaussian", "", [1e6 + 0.25, -1e6 + 0.3, 1e6 - 1e-6], (1e-6, 1e-3, 1.0)),
    ("mod at 1e6", "mod(x,-0.7)", "gaussian", "", [1e6 + 0.25, -1e6 + 0.3], (1e-6, 1e-3, 1.0)),
    ("sqrt box at 1e6", "sqrt", "box", "box", [1e6, 1e6 + 0.5], (1e-6, 1e-3, 1.0, 1e3)),
    ("log tent at 1e6", "log", "tent", "tent", [1e6, 1e6 + 0.5], (1e-6, 1e-3, 1.0, 1e3)),
    ("x^3 at 1e6", "pow(x,3)", "gaussian", "", [1e6, -1e6], (1e-6, 1.0, 1e3)),
    ("atan at 1e6", "atan", "gaussian", "", [1e6, -1e6], (1e-6, 0.3)),
]


@pytest.mark.parametrize("op,rule,note,mus,sigmas", [pytest.param(*s[1:], id=s[0]) for s in SCENARIOS])
def test_scenario(op, rule, note, mus, sigmas):
    case = find(op, rule, note)
    fails = []
    for s in sigmas:
        fails += [p.msg for p in run_case(case, rule, s, mus) if p.msg]
    assert not fails, "\n".join(fails)


@pytest.mark.parametrize("mu,sigma", NEAR_OVERFLOW)
def test_exp_near_overflow(mu, sigma):
    """2 mu + 2 v just below and just above 709: E and Var accurate while finite, and inf
    (never NaN) once they pass the double range (docs/smoothing.md#sin-cos-exp-exp2,
    #numerical-hazards-and-how-the-rules-avoid-them)."""
    m, v = shd1("exp(x)", "gaussian", sigma, [mu])
    ref = exp_moments(mu, sigma)
    for got, want, name in ((m[0], ref.E, "E"), (v[0], ref.Var, "Var")):
        assert not math.isnan(got), (name, mu, sigma)
        if math.isinf(want):
            assert got == math.inf, (name, mu, sigma, got)
        else:
            assert abs(got - want) <= 1e-9 * want, (name, mu, sigma, got, want)


@pytest.mark.parametrize("expr,rule", [("exp(x)", "gaussian"), ("exp2(x)", "gaussian")])
@pytest.mark.parametrize("mu,sigma", [(-1e6, 100.0), (-1000.0, 30.0), (-800.0, 27.0)])
def test_exp_underflow_var_not_nan(expr, rule, mu, sigma):
    """Var = e^(2 mu + v) expm1(v) is 0 * inf when e^(2 mu + v) underflows but expm1(v)
    overflows; the true variance (e^(2 mu + 2 v)(1 - e^-v)) underflows to 0 or is tiny."""
    m, v = shd1(expr, rule, sigma, [mu])
    k = 1.0 if expr == "exp(x)" else math.log(2.0)
    ref = exp_moments(mu, sigma, k)
    assert not math.isnan(v[0]), (mu, sigma, m[0], v[0])
    assert abs(v[0] - ref.Var) <= 1e-9 * ref.Var + 1e-300, (v[0], ref.Var)


@pytest.mark.parametrize("expr", ["x * x", "exp(x) * exp(x)", "sin(x) * sin(x)"])
def test_square_at_zero_sigma_not_nan(expr):
    """x * x (same node) at sigma -> 0 must be (mu^2, 0) even where mu^2 overflows: the mul
    rule is unguarded, so 4 mu^2 v + 2 v^2 is inf * 0 = NaN there
    (docs/smoothing.md#what-every-rule-shares: a real sigma = 0 branch, no 0 * inf)."""
    mus = {"x * x": [1e155, 3.0], "exp(x) * exp(x)": [355.0, 1.0], "sin(x) * sin(x)": [0.3, 1.0]}[expr]
    for s in (1e-200, 0.0):
        if s == 0.0:
            from quad import shd_moments
            m, v = shd_moments("float main(float x) { return %s; }" % expr, "gaussian", {}, {"x": mus})
        else:
            m, v = shd1(expr, "gaussian", s, mus)
        assert not np.any(np.isnan(v)) and np.all(v == 0.0), (s, m, v)


@pytest.mark.parametrize("rule", ["gaussian", "box", "tent", "dorn", "truncated"])
@pytest.mark.parametrize("p", ["2147483648", "-2147483648", "65", "1e400", "-1e400", "80.5"])
def test_pow_with_an_exponent_past_the_series_lowers_without_nan(rule, p):
    """Fuzzing found pow(x, 2147483648) and pow(x, 1e400) tracebacks in the box power series
    (binomials of p overflow; a polynomial of 2^31 terms; int(inf)). Past |p| = 64 the
    compact rules (box, tent, and gaussian, which falls back to the box) return the plain
    power with Var 0, as the unsmoothed program would; no rule gives a NaN variance."""
    mus = [0.3, 0.999, 1.0, 1.5, -0.5]
    m, v = shd1(f"pow(x, {p})", rule, 0.01, mus)
    with np.errstate(all="ignore"):
        plain = np.power(np.array(mus), float(p))
    for k, mu in enumerate(mus):
        assert not math.isnan(v[k]), (mu, m[k], v[k])
        if rule in ("box", "tent", "gaussian"):
            assert m[k] == pytest.approx(plain[k], nan_ok=True) and v[k] == 0.0, (mu, m[k], v[k])
