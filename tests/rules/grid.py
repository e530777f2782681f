"""The test grid: every one-input (op, rule) case with its numerical reference, its mean values
(including the hard points: on and next to breakpoints and singular points, large |mu|) and
its tolerance. Shared by the test modules and by worst_errors.py.

A `Case` is one program `float main(float x) { return EXPR; }` smoothed by one or more rules
and compared with one reference `ref(mu, sigma)`. Kernel cases (box/tent) build the reference
from the kernel's own adaptive half-width, so each kernel has its own Case.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from quad import (EXACT, Moments, SQRT6, Tol, cos_shift, exp_moments, floor_moments,
                  gauss_moments, kernel_half_width, kernel_moments, periodic_moments, sin_shift)

# sigma grids: the default run, and the full grid (slow)
SIGMAS = (1e-6, 1e-3, 0.3, 10.0, 1e3)
SIGMAS_FULL = (1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 0.05, 0.1, 0.3, 1.0, 3.0, 10.0, 100.0, 1e3)
OFFSETS = (0.0, 1e-6, -1e-6, 1e-3, -1e-3)


def near(*points, offsets=OFFSETS):
    return tuple(sorted({p + d for p in points for d in offsets}))


@dataclass
class Case:
    op: str  # label in the worst-error table
    expr: str  # the program body: `return EXPR;`
    rules: tuple  # rule choices compared with `ref`
    ref: Callable  # (mu, sigma) -> Moments
    plain: Callable  # numpy f(mu): the op's plain value
    mus: tuple
    sigmas: tuple = SIGMAS
    sigmas_full: tuple = SIGMAS_FULL
    tol: Tol = EXACT
    kind: str = "exact"  # exact | approx
    breaks: tuple = ()  # breakpoints / singular points (for the hypothesis tests)
    domain: Callable = lambda mu, s: True  # where the smoothed value must be finite
    bounds: tuple | None = None  # (inf f, sup f) if f is bounded
    note: str = ""
    # extra absolute (E, Var) tolerance at (mu, sigma), documented where it is used
    extra: Callable | None = None
    r: Callable | None = None  # compact kernels: distance to the nearest undefined point

    def ident(self, rule):
        return f"{self.op}[{rule}]"


CASES: list[Case] = []


def add(case: Case) -> Case:
    CASES.append(case)
    return case


GENERIC = (-3.7, -1.0, -1e-6, 0.0, 0.3, 1.2, 2.0, 12345.6, -98765.4)
LARGE = (1e6, -1e6 + 0.3)


# ---- affine (gaussian and exact are both exact) ----------------------------------------------
for expr, f in [("3.0 * x - 2.0", lambda x: 3.0 * x - 2.0), ("-x", lambda x: -x),
                ("x + 1.5", lambda x: x + 1.5), ("x / 4.0", lambda x: x / 4.0)]:
    add(Case(expr, expr, ("gaussian", "exact", "dorn"),
             (lambda f: lambda mu, s: gauss_moments(f, mu, s))(f), f, GENERIC + LARGE))


# ---- smooth unary ------------------------------------------------------------------------------
def _periodic_smooth(fn, shift):
    def ref(mu, s):
        if s <= 3.0:
            return gauss_moments(None, mu, s, fshift=shift)
        return periodic_moments(fn, 2.0 * math.pi, mu, s, ())
    return ref


add(Case("sin", "sin(x)", ("gaussian",), _periodic_smooth(math.sin, sin_shift), np.sin,
         GENERIC + LARGE + (math.pi / 2,), bounds=(-1.0, 1.0)))
add(Case("cos", "cos(x)", ("gaussian",), _periodic_smooth(math.cos, cos_shift), np.cos,
         GENERIC + LARGE + (math.pi / 2,), bounds=(-1.0, 1.0)))
EXP_SIGMAS = (1e-6, 1e-3, 0.3, 1.0, 10.0)
add(Case("exp", "exp(x)", ("gaussian",), lambda mu, s: exp_moments(mu, s), np.exp,
         (-700.0, -30.0, -3.7, -1.0, 0.0, 0.3, 2.0, 30.0, 300.0, 354.0), sigmas=EXP_SIGMAS,
         sigmas_full=EXP_SIGMAS + (1e-4, 0.05, 0.1, 3.0, 18.0),
         domain=lambda mu, s: 2 * mu + 2 * s * s < 700))
add(Case("exp2", "exp2(x)", ("gaussian",), lambda mu, s: exp_moments(mu, s, math.log(2.0)),
         np.exp2, (-700.0, -3.7, 0.0, 0.3, 2.0, 30.0, 500.0), sigmas=EXP_SIGMAS,
         sigmas_full=EXP_SIGMAS + (1e-4, 0.05, 0.1, 3.0),
         domain=lambda mu, s: math.log(2) * (2 * mu + 2 * math.log(2) * s * s) < 700))

# exp(x) near overflow: 2 mu + 2 v just below 709 (E2 finite) and past it
NEAR_OVERFLOW = [(mu, s) for s in (1e-3, 0.3, 1.0, 3.0, 10.0)
                 for mu in (354.0 - s * s - 0.3, 354.4 - s * s)]


# ---- abs, sign, step, comparisons ----------------------------------------------------------------
STEP_MUS = near(0.0) + (-3.7, 2.0, 1e6, -1e6)
add(Case("abs", "abs(x)", ("gaussian",), lambda mu, s: gauss_moments(abs, mu, s, (0.0,)),
         np.abs, STEP_MUS, breaks=(0.0,)))
add(Case("sign", "sign(x)", ("gaussian",),
         lambda mu, s: gauss_moments(lambda x: float(np.sign(x)), mu, s, (0.0,)), np.sign,
         STEP_MUS, breaks=(0.0,), bounds=(-1.0, 1.0)))


def _step_f(e):
    return lambda x: 0.0 if x < e else 1.0


add(Case("step(0.25,x)", "step(0.25, x)", ("gaussian",),
         lambda mu, s: gauss_moments(_step_f(0.25), mu, s, (0.25,)),
         lambda x: np.where(x < 0.25, 0.0, 1.0), near(0.25) + (-3.7, 2.0, 1e6),
         breaks=(0.25,), bounds=(0.0, 1.0)))
add(Case("step(x,0.25)", "step(x, 0.25)", ("gaussian",),
         lambda mu, s: gauss_moments(lambda x: 0.0 if 0.25 < x else 1.0, mu, s, (0.25,)),
         lambda x: np.where(0.25 < x, 0.0, 1.0), near(0.25) + (-3.7, 2.0, 1e6),
         breaks=(0.25,), bounds=(0.0, 1.0)))
for opname, sym, fn in [("lt", "<", lambda x: x < 0.25), ("le", "<=", lambda x: x <= 0.25),
                        ("gt", ">", lambda x: x > 0.25), ("ge", ">=", lambda x: x >= 0.25)]:
    add(Case(f"{opname}(x,0.25)", f"x {sym} 0.25 ? 1.0 : 0.0", ("gaussian",),
             (lambda fn: lambda mu, s: gauss_moments(lambda x: float(fn(x)), mu, s, (0.25,)))(fn),
             (lambda fn: lambda x: np.where(fn(x), 1.0, 0.0))(fn),
             near(0.25) + (-3.7, 2.0, 1e6), breaks=(0.25,), bounds=(0.0, 1.0)))


# ---- integer powers (exact Gaussian) ---------------------------------------------------------------
POW_MUS = (-3.0, -1.0, -1e-6, 0.0, 0.5, 1.0, 2.0, 50.0)
for n in (0, 1, 2, 3, 5, 8, 25):
    sig = SIGMAS if n < 25 else (1e-6, 1e-3, 0.3, 10.0)
    add(Case(f"pow(x,{n})", f"pow(x, {float(n)!r})", ("gaussian",),
             (lambda n: lambda mu, s: gauss_moments(lambda x: x ** n, mu, s))(n),
             (lambda n: lambda x: x ** float(n))(n), POW_MUS if n < 25 else POW_MUS[:-1],
             sigmas=sig, sigmas_full=SIGMAS_FULL if n < 25 else SIGMAS_FULL[:-2]))
add(Case("x*x", "x * x", ("gaussian",), lambda mu, s: gauss_moments(lambda x: x * x, mu, s),
         lambda x: x * x, POW_MUS))


# squares of sin and exp: docs/smoothing.md#sin-cos-exp-exp2 says these have their own closed forms
add(Case("sin(x)*sin(x)", "sin(x) * sin(x)", ("gaussian",),
         _periodic_smooth(lambda x: math.sin(x) ** 2, lambda m, d: sin_shift(m, d) ** 2),
         lambda x: np.sin(x) ** 2, (-1.0, 0.0, 0.3, 0.7, 2.0, 12345.6),
         sigmas=(1e-3, 0.3), sigmas_full=(1e-3, 0.05, 0.3, 1.0), bounds=(0.0, 1.0),
         note="docs/smoothing.md#sin-cos-exp-exp2: apply sin^2 when the program squares a sine"))
add(Case("pow(sin(x),2)", "pow(sin(x), 2.0)", ("gaussian",),
         _periodic_smooth(lambda x: math.sin(x) ** 2, lambda m, d: sin_shift(m, d) ** 2),
         lambda x: np.sin(x) ** 2, (-1.0, 0.0, 0.3, 0.7, 2.0), sigmas=(1e-3, 0.3),
         sigmas_full=(1e-3, 0.05, 0.3, 1.0),
         bounds=(0.0, 1.0), note="docs/smoothing.md#sin-cos-exp-exp2"))
add(Case("exp(x)*exp(x)", "exp(x) * exp(x)", ("gaussian",),
         lambda mu, s: exp_moments(mu, s, 2.0), lambda x: np.exp(x) ** 2,
         (-3.0, 0.0, 0.7, 2.0), sigmas=(1e-3, 0.3), sigmas_full=(1e-3, 0.05, 0.3, 1.0),
         domain=lambda mu, s: 4 * mu + 8 * s * s < 700,
         note="docs/smoothing.md#sin-cos-exp-exp2: exp(X)^n is e^(nX)"))


# ---- fract, floor, ceil, mod -------------------------------------------------------------------------
def fract_np(x):
    return x - np.floor(x)


def fract_ref(mu, s):
    return periodic_moments(lambda x: x - math.floor(x), 1.0, mu, s, (0.0,))


def mod_f(c):
    return lambda x: x - c * math.floor(x / c)


def mod_ref(c):
    return lambda mu, s: periodic_moments(mod_f(c), c, mu, s, (0.0,))


INT_MUS = near(0.0, 1.0, -2.0) + (0.5, 0.3, 3.0 - 1e-6, 1e6 + 0.25, -98765.4, 1e6)
# fract switches regimes at sigma = 1/8 (two breakpoints -> five pieces) and 1/4 (-> Fourier):
# both sides of each switch are in the default run
FRACT_SIGMAS = SIGMAS + (0.05, 0.1249, 0.1251, 0.2499, 0.2501)
add(Case("fract", "fract(x)", ("gaussian",), fract_ref, fract_np, INT_MUS,
         breaks=(0.0,), bounds=(0.0, 1.0), sigmas=FRACT_SIGMAS))
# The Stein form (docs/smoothing.md#fract-floor-ceil-mod) Var = v (2D - 1) + Var_fract adds two
# terms of size v, so its
# absolute error is a few eps * v (e.g. a true Var of 1.5e-23 at mu = 0.5, sigma = 0.05)
STEIN = dict(extra=lambda mu, s: (0.0, 1e-14 * s * s))
add(Case("floor", "floor(x)", ("gaussian",), lambda mu, s: floor_moments(mu, s), np.floor,
         INT_MUS, breaks=(0.0,), sigmas=FRACT_SIGMAS, **STEIN))
add(Case("ceil", "ceil(x)", ("gaussian",), lambda mu, s: floor_moments(mu, s, ceil=True),
         np.ceil, INT_MUS, breaks=(0.0,), **STEIN))
for c in (2.5, -0.7, 20.0):
    mus = near(0.0, c, 3 * c) + (0.3 * c, 1e6 + 0.25, -98765.4)
    add(Case(f"mod(x,{c})", f"mod(x, {c!r})", ("gaussian",), mod_ref(c),
             (lambda c: lambda x: x - c * np.floor(x / c))(c), mus, breaks=(0.0, c),
             bounds=(min(0.0, c), max(0.0, c))))


# ---- clamp, smoothstep, min/max with constants ------------------------------------------------------
def clamp_f(lo, hi):
    return lambda x: min(max(x, lo), hi)


for lo, hi in [(0.0, 1.0), (-2.0, 0.5)]:
    add(Case(f"clamp(x,{lo},{hi})", f"clamp(x, {lo!r}, {hi!r})", ("gaussian",),
             (lambda lo, hi: lambda mu, s: gauss_moments(clamp_f(lo, hi), mu, s, (lo, hi)))(lo, hi),
             (lambda lo, hi: lambda x: np.clip(x, lo, hi))(lo, hi),
             near(lo, hi) + (0.5 * (lo + hi), -3.7, 4.0, 1e6), breaks=(lo, hi), bounds=(lo, hi)))


def smoothstep_f(e0, e1):
    def f(x):
        t = min(max((x - e0) / (e1 - e0), 0.0), 1.0)
        return t * t * (3.0 - 2.0 * t)
    return f


for e0, e1 in [(0.0, 1.0), (2.0, -1.0), (0.0, 0.001)]:
    add(Case(f"smoothstep({e0},{e1},x)", f"smoothstep({e0!r}, {e1!r}, x)", ("gaussian",),
             (lambda e0, e1: lambda mu, s: gauss_moments(smoothstep_f(e0, e1), mu, s, (e0, e1)))(e0, e1),
             (lambda e0, e1: np.vectorize(smoothstep_f(e0, e1)))(e0, e1),
             near(e0, e1) + (0.5 * (e0 + e1), -3.7, 4.0, 1e6), breaks=(e0, e1), bounds=(0.0, 1.0)))

for c in (0.0, 1.5):
    for name, fn in [("max", max), ("min", min)]:
        add(Case(f"{name}(x,{c})", f"{name}(x, {c!r})", ("gaussian",),
                 (lambda fn, c: lambda mu, s: gauss_moments(lambda x: fn(x, c), mu, s, (c,)))(fn, c),
                 (lambda fn, c: lambda x: (np.maximum if fn is max else np.minimum)(x, c))(fn, c),
                 near(c) + (-4.0, 4.0, 5.5, 1e6, -1e6), breaks=(c,)))


# ---- atan: 16-node Gauss-Hermite (approximate; docs/smoothing.md#atan-atan2: <= 4e-10 for sigma <= 0.3)
ATAN_TOL = Tol(e_atol=5e-10, e_rtol=0.0, v_rtol=1e-8, v_afloor=0.0, v_atol=5e-10,
               why="docs/smoothing.md#atan-atan2: 16-node Gauss-Hermite, <= 4e-10 for sigma <= 0.3")
add(Case("atan", "atan(x)", ("gaussian",),
         lambda mu, s: gauss_moments(math.atan, mu, s), np.arctan,
         (-50.0, -5.0, -1.0, 0.0, 0.3, 1.0, 2.0, 1e6), sigmas=(1e-6, 0.05, 0.3),
         sigmas_full=(1e-6, 1e-4, 1e-3, 1e-2, 0.05, 0.1, 0.2, 0.3), tol=ATAN_TOL, kind="approx",
         bounds=(-math.pi / 2, math.pi / 2)))


# ---- compact kernels ------------------------------------------------------------------------------
def _tan_r(mu):
    u = math.fmod(mu - 0.5 * math.pi, math.pi)
    if u < 0:
        u += math.pi
    return min(u, math.pi - u)


@dataclass
class KFun:
    """A function for the kernel rules: f (numpy), r(mu) (distance to the nearest undefined
    point), breaks(mu, half) (breakpoints in the support), reduce(mu) -> (mu', offset)."""

    op: str
    expr: str
    f: Callable
    r: Callable
    mus: tuple
    breaks: Callable | None = None
    reduce: Callable | None = None
    poly: bool = False
    kernels: tuple = ("box", "tent")
    gaussian_is_box: bool = False  # the uniform gaussian schedule falls back to the box
    singular: tuple = ()
    bounds: tuple | None = None


def _int_breaks(period=1.0):
    def brk(mu, half):
        lo = math.floor((mu - half) / period) - 1
        hi = math.floor((mu + half) / period) + 1
        if hi - lo > 200000:
            raise ValueError("support too wide")
        return [k * period for k in range(lo, hi + 1)]
    return brk


def _reduce_period(period):
    def red(mu):
        m = math.fmod(mu, period)
        if m < 0:
            m += period
        return m, 0.0
    return red


def _reduce_floor(mu):
    n0 = math.floor(mu)
    return mu - n0, float(n0)


INF = math.inf
POS = lambda mu: max(mu, 0.0)  # noqa: E731
ABS = lambda mu: abs(mu)  # noqa: E731
UNIT = lambda mu: max(1.0 - abs(mu), 0.0)  # noqa: E731
NONE = lambda mu: INF  # noqa: E731

POS_MUS = (-1.0, 0.0, 1e-6, 1e-3, 0.01, 0.5, 1.0, 7.0, 1000.0, 1e6)
SIGNED_MUS = (-2.0, -0.3, -1e-3, 0.0, 1e-6, 1e-3, 0.01, 0.5, 1.0, 7.0, 1e6)


def _pw(p):
    def f(x):
        return np.power(x, p)
    return f


KFUNS = [
    KFun("sqrt", "sqrt(x)", np.sqrt, POS, POS_MUS, gaussian_is_box=True, singular=(0.0,)),
    KFun("inversesqrt", "inversesqrt(x)", lambda x: 1.0 / np.sqrt(x), POS, POS_MUS,
         gaussian_is_box=True, singular=(0.0,)),
    KFun("log", "log(x)", np.log, POS, POS_MUS, gaussian_is_box=True, singular=(0.0,)),
    KFun("log2", "log2(x)", np.log2, POS, POS_MUS, gaussian_is_box=True, singular=(0.0,)),
    KFun("1/x", "1.0 / x", lambda x: 1.0 / x, ABS, SIGNED_MUS, gaussian_is_box=True,
         singular=(0.0,)),
    KFun("tan", "tan(x)", np.tan, _tan_r,
         (0.0, 0.3, 1.0, math.pi / 2 - 1e-3, math.pi / 2 - 1e-6, math.pi / 2, math.pi / 2 + 1e-6,
          -math.pi / 2 + 1e-3, 4.0, 100.0), gaussian_is_box=True,
         singular=(math.pi / 2, -math.pi / 2)),
    KFun("asin", "asin(x)", np.arcsin, UNIT,
         (-1.0, -1.0 + 1e-6, -0.5, 0.0, 0.3, 0.99, 1.0 - 1e-3, 1.0 - 1e-5, 1.0, 1.5),
         gaussian_is_box=True, singular=(-1.0, 1.0), bounds=(-math.pi / 2, math.pi / 2)),
    KFun("acos", "acos(x)", np.arccos, UNIT,
         (-1.0, -1.0 + 1e-6, -0.5, 0.0, 0.3, 0.99, 1.0 - 1e-3, 1.0 - 1e-5, 1.0, 1.5),
         gaussian_is_box=True, singular=(-1.0, 1.0), bounds=(0.0, math.pi)),
    KFun("atan", "atan(x)", np.arctan, NONE, (-50.0, -5.0, -1.0, 0.0, 0.3, 1.0, 2.0, 1e6),
         bounds=(-math.pi / 2, math.pi / 2)),
    KFun("fract", "fract(x)", fract_np, NONE, INT_MUS, breaks=_int_breaks(),
         reduce=_reduce_period(1.0), poly=True, bounds=(0.0, 1.0), singular=(0.0,)),
    KFun("floor", "floor(x)", np.floor, NONE, INT_MUS, breaks=_int_breaks(),
         reduce=_reduce_floor, poly=True, singular=(0.0,)),
    KFun("ceil", "ceil(x)", np.ceil, NONE, INT_MUS, breaks=_int_breaks(),
         reduce=_reduce_floor, poly=True, singular=(0.0,)),
    KFun("mod(x,2.5)", "mod(x, 2.5)", lambda x: x - 2.5 * np.floor(x / 2.5), NONE,
         near(0.0, 2.5, 7.5) + (0.75, 1e6 + 0.25, -98765.4), breaks=_int_breaks(2.5),
         reduce=_reduce_period(2.5), poly=True, bounds=(0.0, 2.5), singular=(0.0,)),
]
for p in (0.5, 1.0 / 3.0, 2.5, 3.0, -1.0, -2.0):
    integer = p == int(p)
    r = NONE if (integer and p >= 0) else (ABS if integer else POS)
    mus = SIGNED_MUS if integer else POS_MUS
    KFUNS.append(KFun(f"pow(x,{p:.4g})", f"pow(x, {p!r})", _pw(p), r, mus,
                      singular=() if (integer and p >= 0) else (0.0,)))


def kernel_ref(kf: KFun, kernel: str):
    @np.errstate(all="ignore")
    def ref(mu, s):
        r = kf.r(mu)
        half = kernel_half_width(kernel, s, r)
        if half <= 0.0 or not (r > 0):
            v = float(kf.f(np.float64(mu)))
            return Moments(v, 0.0, v * v)
        m, off = kf.reduce(mu) if kf.reduce else (mu, 0.0)
        brk = kf.breaks(m, half) if kf.breaks else ()
        res = kernel_moments(kf.f, m, half, kernel, brk, poly_pieces=kf.poly)
        if off:
            return Moments(res.E + off, res.Var)
        return res
    return ref


def _kernel_domain(kf):
    """Where the kernel integral is finite (r > 0) and representable: |mu|^p with p >= -2 and
    its square stay below the double range for r > 1e-60."""
    return lambda mu, s: kf.r(mu) > 1e-60


KERNEL_SIGMAS = (1e-6, 1e-3, 0.3, 10.0, 1e3)
for kf in KFUNS:
    for kernel in kf.kernels:
        rules = (kernel,)
        if kernel == "box" and kf.gaussian_is_box:
            rules = ("box", "gaussian")
        add(Case(f"{kf.op}", kf.expr, rules, kernel_ref(kf, kernel), kf.f, kf.mus,
                 sigmas=KERNEL_SIGMAS, note=f"{kernel} kernel integral",
                 breaks=kf.singular, bounds=kf.bounds, domain=_kernel_domain(kf), r=kf.r))


# gaussian pow with a constant non-integer or negative exponent: docs/smoothing.md#pow says the
# Gaussian moments do not exist and the box is the rule to use
_BOXPOW = {kf.op: kf for kf in KFUNS if kf.op.startswith("pow(")}
for p in (0.5, 2.5, -1.0, -2.0):
    kf = _BOXPOW[f"pow(x,{p:.4g})"]
    add(Case(kf.op, kf.expr, ("gaussian",), kernel_ref(kf, "box"), kf.f, kf.mus,
             sigmas=(1e-3, 0.3), sigmas_full=(1e-3, 0.05, 0.3, 1.0),
             note="docs/smoothing.md#pow: x^p non-integer/negative p: box",
             breaks=kf.singular, domain=_kernel_domain(kf), r=kf.r))


# ---- the truncated tent (docs/smoothing.md#truncated) ------------------------------------------
T1, T2 = 0.25, 0.5


def truncated_fract_ref(mu, s):
    m = mu - math.floor(mu)
    w = SQRT6 * s
    width = 2.0 * w
    a, b = m - w, m + w
    fa, fb = math.floor(a), math.floor(b)
    frac = lambda x: x - np.floor(x)  # noqa: E731
    if width >= T2 or fa == fb:
        lo, hi = a, b
    else:
        p = (fb - a) / width
        alpha = 0.0 if width < T1 else (width - T1) / (T2 - T1)
        if p >= 0.5:
            lo, hi = a, alpha * b + (1.0 - alpha) * fb
        else:
            lo, hi = alpha * a + (1.0 - alpha) * fb, b
    c, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    if half <= 0:
        v = float(frac(c))
        return Moments(v, 0.0)
    return kernel_moments(frac, c, half, "tent", _int_breaks()(c, half), poly_pieces=True)


def truncated_mod_ref(c):
    def ref(mu, s):
        r = truncated_fract_ref(mu / c, s / abs(c))
        return Moments(c * r.E, c * c * r.Var)
    return ref


TRUNC_MUS = near(0.0, 1.0) + (0.02, 0.05, 0.1, 0.3, 0.5, 0.9, 0.97, 1e6 + 0.25, -98765.4)
TRUNC_SIGMAS = (1e-6, 0.02, 0.06, 0.09, 1.0)
TRUNC_FULL = TRUNC_SIGMAS + (1e-3, 0.01, 0.04, 0.051, 0.1, 0.102, 0.2, 0.3, 3.0, 1e3)
add(Case("fract", "fract(x)", ("truncated",), truncated_fract_ref, fract_np, TRUNC_MUS,
         sigmas=TRUNC_SIGMAS, sigmas_full=TRUNC_FULL,
         note="docs/smoothing.md#truncated truncated tent", bounds=(0.0, 1.0),
         breaks=(0.0,)))
add(Case("mod(x,2.5)", "mod(x, 2.5)", ("truncated",), truncated_mod_ref(2.5),
         lambda x: x - 2.5 * np.floor(x / 2.5), near(0.0, 2.5) + (0.05, 0.25, 1.25, 2.4, 1e6 + 0.25),
         sigmas=TRUNC_SIGMAS, sigmas_full=TRUNC_FULL, note="docs/smoothing.md#truncated via c fract(x/c)",
         bounds=(0.0, 2.5), breaks=(0.0,)))


def all_pairs():
    """(case, rule) pairs."""
    return [(c, r) for c in CASES for r in c.rules]


# ---- running a case -----------------------------------------------------------------------------
@dataclass
class Point:
    mu: float
    sigma: float
    mean: float
    var: float
    ref: Moments
    msg: str | None


_REF: dict = {}


def reference(case: Case, mu: float, sigma: float) -> Moments:
    """case.ref, memoised (the rules of a case share its reference)."""
    key = (id(case), mu, sigma)
    if key not in _REF:
        _REF[key] = case.ref(mu, sigma)
    return _REF[key]


def run_case(case: Case, rule: str, sigma: float, mus=None) -> list[Point]:
    """shd vs the reference at every mean of the case, for one sigma."""
    from quad import check, input_conditioning, shd1

    mus = case.mus if mus is None else mus
    means, vars_ = shd1(case.expr, rule, sigma, list(mus))
    out = []
    for mu, m, v in zip(mus, means, vars_):
        ref = reference(case, mu, sigma)
        where = f"{case.expr} [{rule}] mu={mu!r} sigma={sigma!r}"
        saturated = not case.domain(mu, sigma) and (math.isinf(m) or math.isinf(v))
        if saturated and not math.isnan(m) and not math.isnan(v):
            # past where the moments fit in a double (exp: 2 mu + 2 v > 700), docs/smoothing.md#sin-cos-exp-exp2
            # allows saturating to inf deliberately; the finite parts must still be right
            bad = [f"{q}: shd {a!r} ref {b!r}" for q, a, b in (("E", m, ref.E), ("Var", v, ref.Var))
                   if math.isfinite(a) and not abs(a - b) <= 1e-9 * abs(b)]
            msg = f"{where}: " + "; ".join(bad) if bad else None
        elif not (math.isfinite(ref.E) and math.isfinite(ref.Var)):
            # the plain value outside a domain (NaN, +-inf, Var 0), or a moment past the
            # double range (exp): shd must give the same non-finite value, the rest to tolerance
            if math.isfinite(ref.E):
                ok_e = abs(m - ref.E) <= case.tol.e_atol + case.tol.e_rtol * abs(ref.E)
            else:
                ok_e = (math.isnan(ref.E) and math.isnan(m)) or m == ref.E
            ok_v = (math.isnan(ref.Var) and math.isnan(v)) or v == ref.Var
            msg = None if (ok_e and ok_v) else (
                f"{where}: non-finite reference E={ref.E} Var={ref.Var}; shd E={m} Var={v}")
        else:
            extra = input_conditioning(lambda x: case.ref(x, sigma), mu, sigma)
            if case.extra is not None:
                more = case.extra(mu, sigma)
                extra = (extra[0] + more[0], extra[1] + more[1])
            msg = check(m, v, ref, case.tol, where, extra)
        out.append(Point(mu, sigma, float(m), float(v), ref, msg))
    return out
