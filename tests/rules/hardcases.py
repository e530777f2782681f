"""The hard cases of the stability sweep (bench/stability.py, test_rules_stability.py): for every
op that has smoothing rules, the program shapes ("signatures") it is tried in, the points of
each (means on and +-tiny next to the op's discontinuities and kinks, at and near singular
points, huge and tiny magnitudes and denormals, inputs that overflow exp, cancellation in the
variance; sigma from 0 and 1e-8 to 1e4; for two-input ops the combinations of both arguments'
hard cases, independent and correlated) and the true smoothed moments of each point by
numerical convolution (quad.py: Gauss-Legendre split at the breakpoints, long double in one
variable; quad.exp_moments for exp; the exact discrete sum for floor).

Every signature is one program with the same inputs, so that many of them evaluate in one
batch and the input's sigma is a run-time value (as it is for every node behind a camera):

    X = xm + xs * e1;  Y = ym + (yc * e1 + ys * e2);  Z = zm + zs * e3;

e1, e2, e3 have sigma 1 and are bound to 0, so X ~ N(xm, xs^2), Y ~ N(ym, yc^2 + ys^2) with
Cov(X, Y) = xs yc, Z ~ N(zm, zs^2); u and w are uniforms (deterministic per point). The same
expression with X, Y, Z as inputs of constant sigma is the `const` form (the shape the rule
tests use), for the points without correlation.

A point's truth is "defined" where the op is finite on mean +- 8.5 sigma (the mass beyond is
below double precision) and has no pole there; otherwise the true smoothed value does not
exist (log of a negative number, 1/x across 0, tan across a pole) and the point only counts
as tried. Points where the truth is not computed (a periodic op over more than 20,000
periods, gabor above sigma 1) but the op is bounded count as finite-truth points for the
NaN/inf check, without an accuracy figure.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from quad import (UNDEFINED, GLRef, exp_moments, floor_moments, gl_moments_1d,
                  gl_moments_2d_joint, gl_periodic_1d)

LD = np.longdouble
PI_LD = LD("3.14159265358979323846264338327950288")
INF = math.inf

SIGMAS = (0.0, 1e-8, 1e-6, 1e-4, 1e-2, 1.0, 1e2, 1e4)
SIG_PAIRS = ((0.0, 0.0), (1e-8, 1e-8), (1e-4, 1e-4), (1.0, 1.0), (1e4, 1e4), (1e-8, 1e4),
             (1e4, 1e-8), (1.0, 0.0), (0.0, 1.0), (1e-2, 1.0))
CORR_PAIRS = ((1.0, 1.0), (1e-4, 1e-4), (1e-8, 1e4))
RHOS = (-0.9, 0.999999)
INTEGRAL_FROM = 2.0 ** 52

MAGS = (1e300, -1e300, 1e200, 1e16, -1e16, INTEGRAL_FROM - 0.5, 2.0 ** 53, 1e8, -1e8, 1e-300, -1e-300,
        5e-324, -5e-324, 2.2250738585072014e-308, -0.0)
SMALL_MAGS = (1e300, -1e300, 1e8, -1e8, 1e-300, 5e-324, -0.0)
GENERIC = (0.3, -2.7, 12345.6)
EXP_BIG = (700.0, 709.5, 709.79, 710.0, 1000.0, 1e4, -700.0, -745.2, -746.0, -1e4)
EXP2_BIG = (1023.0, 1024.0, 1025.0, -1074.0, -1075.0, 1e4, -1e4)

PROGRAM = """{ret} main(float xm, float xs, float ym, float ys, float yc, float zm, float zs,
           float u, float w, float e1, float e2, float e3) {{
  float X = xm + xs * e1;
  float Y = ym + (yc * e1 + ys * e2);
  float Z = zm + zs * e3;
  return {expr};
}}"""
SCAFFOLD = PROGRAM.format(ret="vec3", expr="vec3(X, Y, Z)")
RANDOM = {"e1": 1.0, "e2": 1.0, "e3": 1.0}
INPUTS = ("xm", "xs", "ym", "ys", "yc", "zm", "zs", "u", "w", "e1", "e2", "e3")
CONST_PROGRAM = "{ret} main(float X, float Y, float Z, float u, float w) {{ return {expr}; }}"


def _key(x: float):
    return (math.copysign(1.0, x), x)


def uniq(xs) -> list[float]:
    out, seen = [], set()
    for x in xs:
        x = float(x)
        if _key(x) not in seen:
            seen.add(_key(x))
            out.append(x)
    return out


def near(*points, tiny=(1e-10, 1e-5)) -> list[float]:
    """Each point, its two neighbouring doubles, and the point +- each tiny offset."""
    out = []
    for p in points:
        out += [p, math.nextafter(p, INF), math.nextafter(p, -INF)]
        for d in tiny:
            out += [p + d, p - d]
    return uniq(out)


@dataclass
class Sig:
    """One program shape of an op, its points and their truth."""

    op: str
    expr: str  # in X, Y, Z (random) and u, w (uniform)
    cases: list[dict]
    truth: Callable[[dict], GLRef | None]  # None: not computed
    bounded: bool = False  # the op is bounded: its true smoothed value is always finite
    ret: str = "float"
    composite: bool = False  # several ops: every node but the scaffolding takes the rule
    tags: dict = field(default_factory=dict)

    @property
    def name(self) -> str:
        return self.expr

    def program(self) -> str:
        return PROGRAM.format(ret=self.ret, expr=self.expr)

    def const_program(self) -> str:
        return CONST_PROGRAM.format(ret=self.ret, expr=self.expr)


def case(xm=0.0, xs=0.0, ym=0.0, ys=0.0, yc=0.0, zm=0.0, zs=0.0, u=0.0, w=0.0) -> dict:
    return {"xm": float(xm), "xs": float(xs), "ym": float(ym), "ys": float(ys),
            "yc": float(yc), "zm": float(zm), "zs": float(zs), "u": float(u), "w": float(w)}


def resolved(c: dict) -> bool:
    """Whether mu + sigma z is resolved in long double across the window (so that the
    truth's variance means something); otherwise only E is compared."""
    for m, s in (("xm", "xs"), ("ym", "ys"), ("zm", "zs")):
        sd = math.hypot(c[s], c["yc"]) if m == "ym" else c[s]
        if sd > 0 and abs(c[m]) * 2.0 ** -63 > 1e-6 * sd:
            return False
    return True


# ---- truth helpers ---------------------------------------------------------------------------
def geo(p: float, mu: float, s: float, count: int = 48) -> list[float]:
    """Panel edges p +- 2^k geometrically toward p (resolving 1/x-like behaviour near p)."""
    top = math.frexp(max(abs(mu - p) + 12.0 * s, 1e-300))[1]
    return [p + sg * math.ldexp(1.0, k) for k in range(top - count, top + 1) for sg in (-1.0, 1.0)]


def t1(f, breaks=(), poles=(), extra=(), **kw):
    """Truth of f(X) (f on long doubles), X ~ N(xm, xs^2)."""
    def truth(c):
        return gl_moments_1d(f, c["xm"], c["xs"], breaks(c) if callable(breaks) else breaks,
                             poles(c) if callable(poles) else poles,
                             extra(c) if callable(extra) else extra, **kw)
    return truth


def t2(f, inner_breaks=None, outer_breaks=(), inner_poles=None, swap=False, n_panels=16):
    """Truth of f(X, Y) (f on doubles), (X, Y) jointly Gaussian. Break functions take the
    outer variable's values (X, or Y with swap) and the point."""
    def truth(c):
        sy = math.hypot(c["ys"], c["yc"])
        ib = None if inner_breaks is None else (lambda v: inner_breaks(v, c))
        ip = None if inner_poles is None else (lambda v: inner_poles(v, c))
        ob = outer_breaks(c) if callable(outer_breaks) else outer_breaks
        return gl_moments_2d_joint(f(c) if _takes_case(f) else f, c["xm"], c["xs"], c["ym"], sy,
                                   c["xs"] * c["yc"], swap=swap, inner_breaks=ib,
                                   outer_breaks=ob, inner_poles=ip, n_panels=n_panels)
    return truth


def _takes_case(f) -> bool:
    return getattr(f, "takes_case", False)


def with_case(fn):
    fn.takes_case = True
    return fn


# ---- the op's numpy meaning (lang/ops.py), on long doubles where numpy has them -------------
def fmin(x, y):
    return np.where(y < x, y, x)


def fmax(x, y):
    return np.where(x < y, y, x)


def step(e, x):
    return np.where(x < e, 0.0, 1.0)


def smoothstep(e0, e1, x):
    width = e1 - e0
    same = width == 0
    t = fmin(fmax((x - e0) / np.where(same, 1.0, width), 0.0), 1.0)
    return np.where(same, step(e0, x), t * t * (3.0 - 2.0 * t))


def fmod_floored(x, y):
    return x - y * np.floor(x / y)


def fract(x):
    return x - np.floor(x)


def clamp(x, lo, hi):
    return fmin(fmax(x, lo), hi)


BINARY = {"add": np.add, "sub": np.subtract, "mul": np.multiply, "div": np.divide,
          "pow": np.power, "atan2": np.arctan2, "mod": fmod_floored, "min": fmin, "max": fmax,
          "hmin": fmin, "hmax": fmax, "step": step,
          "lt": lambda a, b: (a < b) * 1.0, "le": lambda a, b: (a <= b) * 1.0,
          "gt": lambda a, b: (a > b) * 1.0, "ge": lambda a, b: (a >= b) * 1.0,
          "eq": lambda a, b: (a == b) * 1.0, "ne": lambda a, b: (a != b) * 1.0}
SYMBOL = {"add": "+", "sub": "-", "mul": "*", "div": "/", "lt": "<", "le": "<=", "gt": ">",
          "ge": ">=", "eq": "==", "ne": "!="}
KINKED = {"min", "max", "hmin", "hmax", "step", "lt", "le", "gt", "ge", "eq", "ne"}
BOOLS = {"lt", "le", "gt", "ge", "eq", "ne"}


def call(op: str, a: str, b: str) -> str:
    if op in SYMBOL:
        return f"({a} {SYMBOL[op]} {b})"
    return f"{'atan' if op == 'atan2' else op}({a}, {b})"


# ---- one-input ops ----------------------------------------------------------------------------
def unary_cases(xs, sigmas=SIGMAS) -> list[dict]:
    return [case(xm=x, xs=s) for x in uniq(xs) for s in sigmas]


def _sin_shift(mu, d):
    return LD(math.sin(mu)) * np.cos(d) + LD(math.cos(mu)) * np.sin(d)


def _cos_shift(mu, d):
    return LD(math.cos(mu)) * np.cos(d) - LD(math.sin(mu)) * np.sin(d)


def _trig_truth(fn, shift):
    def truth(c):
        mu, s = c["xm"], c["xs"]
        phase = math.atan2(math.sin(mu), math.cos(mu)) % (2.0 * math.pi)
        return gl_periodic_1d(fn, 2.0 * math.pi, mu, s, (), phase=phase,
                              direct=lambda: gl_moments_1d(fn, mu, s, fshift=shift))
    return truth


def _tan_truth(c):
    mu, s = c["xm"], c["xs"]
    if s == 0.0 or not resolved(c):
        return gl_moments_1d(np.tan, mu, s, ld=True) if s == 0.0 else _flat(np.tan, mu)
    r = np.fmod(LD(mu) - PI_LD / 2, PI_LD)  # offset above the pole at or below mu
    if r < 0:
        r += PI_LD
    below, above = float(r), float(PI_LD - r)  # distances to the nearest poles
    d = min(below, above)
    if d <= 8.5 * s:
        return UNDEFINED
    zmax = min(12.0, 0.999 * d / s)
    zex = ([(-below + math.ldexp(1.0, k)) / s for k in range(-60, 2)]
           + [(above - math.ldexp(1.0, k)) / s for k in range(-60, 2)])
    return gl_moments_1d(np.tan, mu, s, zmax=zmax, zextra=zex)


def _flat(fn, mu):
    """The window collapses onto mu (unresolved): the moments of the constant f(mu)."""
    v = float(np.asarray(fn(np.asarray([mu], dtype=LD)))[0])
    return GLRef(v, 0.0, v * v, v, v, math.isfinite(v))


def _exp_truth(k, plain=None):
    def truth(c):
        mu, s = c["xm"], c["xs"]
        if s == 0.0:  # the op's own double arithmetic (exp2(1024) overflows)
            return gl_moments_1d(plain or (lambda x: np.exp(k * x)), mu, 0.0, ld=False)
        if k * (mu + math.copysign(8.5 * s, k)) > 709.782712893384:
            # the op overflows inside the window (the program's values are inf there)
            return GLRef(INF, INF, INF, 0.0, INF, True)
        if abs(k) * s > 40.0:  # quad cannot find the peak at z = |k| sigma: the lognormal
            # moments in log space (E = e^(k mu + s^2/2), Var = e^(2 k mu + 2 s^2)(1 - e^-s^2))
            ks = abs(k) * s
            le, lv = k * mu + 0.5 * ks * ks, 2.0 * k * mu + 2.0 * ks * ks
            e = math.exp(le) if le < 709.78 else INF
            var = math.exp(lv) if lv < 709.78 else INF
            return GLRef(e, var, INF if lv > 709.78 else var + e * e, 0.0, INF, True)
        m = exp_moments(mu, s, k)
        with np.errstate(all="ignore"):
            lo = float(np.exp(LD(k) * (LD(mu) - LD(8.5 * s))))
            hi = float(np.exp(LD(k) * (LD(mu) + LD(8.5 * s))))
        return GLRef(m.E, m.Var, m.E2, lo, hi, True)
    return truth


def _floor_truth(ceil: bool):
    def truth(c):
        mu, s = c["xm"], c["xs"]
        if abs(mu) >= INTEGRAL_FROM:  # every double there is an integer: floor is the identity
            return GLRef(mu, s * s, mu * mu + s * s, mu - 8.5 * s, mu + 8.5 * s, True)
        if s == 0.0:
            v = float(np.ceil(mu) if ceil else np.floor(mu))
            return GLRef(v, 0.0, v * v, v, v, True)
        if s > 1e6:
            return None
        m = floor_moments(mu, s, ceil)
        lo, hi = math.floor(mu - 8.5 * s) + ceil, math.floor(mu + 8.5 * s) + ceil
        return GLRef(m.E, m.Var, m.E2, lo, hi, True)
    return truth


def _fract_truth(period: float | None = None):
    def truth(c):
        mu, s = c["xm"], c["xs"]
        per = c["u"] if period is None else period
        if per == 0.0:
            return UNDEFINED
        fn = (lambda x: fract(x)) if period is not None else (lambda x: fmod_floored(x, LD(per)))
        if s == 0.0:  # the op's own double arithmetic (mod(1e300, 1e-300) overflows to -inf)
            return gl_moments_1d(lambda x: fmod_floored(x, np.float64(per)) if period is None
                                 else fract(x), mu, 0.0, ld=False)
        if period is None and not _double_defined(lambda x: fmod_floored(x, np.float64(per)), mu, s):
            return UNDEFINED  # x / c overflows in the window (a denormal divisor)
        if abs(mu / per) >= INTEGRAL_FROM:  # the fract family is 0 there (docs/smoothing.md#fract-floor-ceil-mod)
            return GLRef(0.0, 0.0, 0.0, 0.0, 0.0, True)
        return gl_periodic_1d(fn, per, mu, s, (0.0,))
    return truth


def _double_defined(fn, mu: float, s: float) -> bool:
    """Whether the op in its own double arithmetic is finite across mean +- 8.5 sigma (the
    long-double reference would not see an overflow of, say, x / 5e-324)."""
    with np.errstate(all="ignore"):
        return bool(np.isfinite(fn(mu + s * np.linspace(-8.5, 8.5, 257))).all())


def domain_extra(points):
    def extra(c):
        out = []
        for p in points:
            out += geo(p, c["xm"], c["xs"])
        return out
    return extra


ATAN_EXTRA = domain_extra([0.0])


def unary_sigs() -> list[Sig]:
    hp = math.pi / 2
    sigs = [
        Sig("neg", "-X", unary_cases([0.0, *MAGS, *GENERIC]), t1(np.negative)),
        Sig("sin", "sin(X)", unary_cases([*near(0.0, hp, math.pi), 1e8 + 0.5, *MAGS, *GENERIC]),
            _trig_truth(np.sin, _sin_shift), bounded=True),
        Sig("cos", "cos(X)", unary_cases([*near(0.0, hp), 1e8 + 0.5, *MAGS, *GENERIC]),
            _trig_truth(np.cos, _cos_shift), bounded=True),
        Sig("tan", "tan(X)", unary_cases([*near(hp, -hp, 3 * hp, 0.0), 1e4 * math.pi + hp,
                                          *SMALL_MAGS, *GENERIC]), _tan_truth),
        Sig("atan", "atan(X)", unary_cases([*near(0.0, 1.0), *MAGS, *GENERIC]),
            t1(np.arctan, extra=ATAN_EXTRA), bounded=True),
        Sig("exp", "exp(X)", unary_cases([0.0, *EXP_BIG, *SMALL_MAGS, *GENERIC]), _exp_truth(1.0)),
        Sig("exp2", "exp2(X)", unary_cases([0.0, *EXP2_BIG, *SMALL_MAGS, *GENERIC]),
            _exp_truth(math.log(2.0), np.exp2)),
        Sig("abs", "abs(X)", unary_cases([*near(0.0), *MAGS, *GENERIC]), t1(np.abs, [0.0])),
        Sig("sign", "sign(X)", unary_cases([*near(0.0), *MAGS, *GENERIC]), t1(np.sign, [0.0]),
            bounded=True),
        Sig("floor", "floor(X)", unary_cases([*near(0.0, 1.0, -2.0, 1e6), INTEGRAL_FROM, *MAGS, *GENERIC]),
            _floor_truth(False)),
        Sig("ceil", "ceil(X)", unary_cases([*near(0.0, -2.0, 1e6), *MAGS, *GENERIC]),
            _floor_truth(True)),
        Sig("fract", "fract(X)", unary_cases([*near(0.0, 1.0, -2.0, 1e6), 0.5, INTEGRAL_FROM, *MAGS,
                                              *GENERIC]), _fract_truth(1.0), bounded=True),
    ]
    for op, fn in (("asin", np.arcsin), ("acos", np.arccos)):
        sigs.append(Sig(op, f"{op}(X)", unary_cases([*near(1.0, -1.0, 0.0), 1.5, *SMALL_MAGS,
                                                     *GENERIC]),
                        t1(fn, extra=domain_extra([1.0, -1.0]))))
    for op, fn in (("log", np.log), ("log2", np.log2), ("sqrt", np.sqrt),
                   ("inversesqrt", lambda x: 1.0 / np.sqrt(x))):
        sigs.append(Sig(op, f"{op}(X)", unary_cases([*near(0.0, 1.0), -1.0, *MAGS, *GENERIC]),
                        t1(fn, extra=domain_extra([0.0]))))
    return sigs


# ---- two-input ops ----------------------------------------------------------------------------
def ru_cases(pairs, sigmas=SIGMAS) -> list[dict]:
    """(x, u) pairs: X random with each sigma, u uniform."""
    return [case(xm=x, xs=s, u=u) for x, u in pairs for s in sigmas]


def rr_cases(xs, ys, pairs=SIG_PAIRS, corr_xs=None, corr_ys=None) -> list[dict]:
    out = [case(xm=x, xs=sx, ym=y, ys=sy) for x in uniq(xs) for y in uniq(ys) for sx, sy in pairs]
    for x in uniq(corr_xs if corr_xs is not None else list(xs)[:4]):
        for y in uniq(corr_ys if corr_ys is not None else list(ys)[:4]):
            for sx, sy in CORR_PAIRS:
                for r in RHOS:
                    out.append(case(xm=x, xs=sx, ym=y, ys=sy * math.sqrt(1 - r * r), yc=sy * r))
    return out


def _diag(v, c):
    return v[:, None]


def _binary_truth_1d(op, which: str):
    """f(X, u) (which = 'xu') or f(u, X) ('ux') in one variable."""
    fn = BINARY[op]
    if op == "mod":
        if which == "xu":
            return _fract_truth(None)
        return _mod_divisor_truth
    if op == "atan2":
        return _atan2_1d(which)

    def truth(c):
        u = LD(c["u"])
        if op == "pow" and which == "ux" and c["u"] > 0.0 and c["xs"] > 0.0:
            return _exp_truth(math.log(c["u"]))(c)  # u^X = e^(X ln u): lognormal, in log space
        f = (lambda x: fn(x, u)) if which == "xu" else (lambda x: fn(u, x))
        breaks, poles, extra = [], [], []
        if op in KINKED:
            breaks = [c["u"]]
        if op == "div" and which == "ux" and c["u"] != 0.0:
            poles, extra = [0.0], geo(0.0, c["xm"], c["xs"])
        if op == "pow" and which == "xu":
            extra = geo(0.0, c["xm"], c["xs"])
            if c["u"] < 0 and c["u"] == int(c["u"]):
                poles = [0.0]
        return gl_moments_1d(f, c["xm"], c["xs"], breaks, poles, extra)
    return truth


def _atan2_1d(which):
    def truth(c):
        u = LD(c["u"])
        f = (lambda x: np.arctan2(x, u)) if which == "xu" else (lambda x: np.arctan2(u, x))
        return gl_moments_1d(f, c["xm"], c["xs"], [0.0], (), geo(0.0, c["xm"], c["xs"]))
    return truth


def _mod_divisor_truth(c):
    """mod(u, X): breaks where u / X is an integer, X = u / k (they pile up at 0, where the
    op is bounded by |X|): the truth is computed while there are at most 4000 of them."""
    u, mu, s = c["u"], c["xm"], c["xs"]
    if s == 0.0:  # the op's own double arithmetic
        return gl_moments_1d(lambda x: fmod_floored(np.float64(u), x), mu, 0.0, ld=False)
    lo, hi = mu - 12.0 * s, mu + 12.0 * s
    if u == 0.0:
        return gl_moments_1d(lambda x: fmod_floored(LD(u), x), mu, s, [0.0])
    kmax = 4000
    if lo <= 0.0 <= hi:
        return None
    a, b = sorted((u / lo, u / hi))
    ka, kb = math.ceil(a), math.floor(b)
    if kb - ka > kmax:
        return None
    ks = [u / k for k in range(ka, kb + 1) if k != 0]
    return gl_moments_1d(lambda x: fmod_floored(LD(u), x), mu, s, ks, (), geo(0.0, mu, s, 24))


def _binary_truth_2d(op):
    fn = BINARY[op]
    if op in KINKED:
        return t2(fn, inner_breaks=_diag)
    if op == "div":
        return t2(fn, inner_poles=lambda v, c: np.zeros((v.size, 1)))
    if op == "atan2":
        return t2(fn, outer_breaks=[0.0], inner_breaks=lambda v, c: np.zeros((v.size, 1)))
    if op == "mod":
        return t2(fn, inner_breaks=_mod_breaks, swap=True)
    return t2(fn)


def _mod_breaks(b, c):
    """mod(A, B) with B outer: A = k B for the integers k that reach the window of A."""
    lo, hi = c["xm"] - 12.0 * c["xs"], c["xm"] + 12.0 * c["xs"]
    with np.errstate(all="ignore"):
        k0 = np.floor(np.minimum(lo / b, hi / b))
        k1 = np.ceil(np.maximum(lo / b, hi / b))
    n = np.where(np.isfinite(k1 - k0), k1 - k0, np.inf)
    if np.nanmax(n) > 400:
        raise _TooMany
    width = int(np.nanmax(n)) + 1 if n.size else 1
    ks = k0[:, None] + np.arange(width)[None, :]
    return np.where(ks <= k1[:, None], ks * b[:, None], np.nan)


class _TooMany(Exception):
    pass


def _guard(truth):
    def wrapped(c):
        try:
            return truth(c)
        except _TooMany:
            return None
    return wrapped


def _xx_truth(op):
    fn = BINARY[op]
    breaks = [0.0] if op in ("div", "mod", "pow", "atan2") else []
    poles = [0.0] if op == "div" else []
    return t1(lambda x: fn(x, x), breaks, poles, geo(0.0, 0.0, 1.0) if op in ("div", "pow") else ())


def binary_sigs() -> list[Sig]:
    sigs = []
    big = (1e8, -1e8, 1e300, -1e300, 1e-300, 5e-324)

    # arithmetic
    arith_x = [0.0, 1.0, 1e8, -1e8 + 0.5, *SMALL_MAGS, 0.3]
    arith_u = [0.0, 1.0, -1.0, 1e8, -1e8, 1e300, 1e-300, 5e-324]
    for op in ("add", "sub", "mul", "div"):
        sigs.append(Sig(op, call(op, "X", "u"), ru_cases([(x, u) for x in arith_x for u in arith_u]),
                        _binary_truth_1d(op, "xu")))
        sigs.append(Sig(op, call(op, "u", "X"), ru_cases(
            [(x, u) for x in ([*near(0.0), *arith_x] if op == "div" else arith_x)
             for u in arith_u]), _binary_truth_1d(op, "ux")))
        rx = [0.0, 1.0, 1e8, -1e300, 1e-300, 0.3]
        ry = [0.0, 1e-10, 1.0, 1e8, -1e8, 1e300] if op != "div" else [0.0, 1e-10, 1.0, -1e8, 1e300, 2.5]
        sigs.append(Sig(op, call(op, "X", "Y"), rr_cases(rx, ry, corr_xs=[1e8, 0.3],
                                                         corr_ys=[1e8, 1.0]),
                        _binary_truth_2d(op)))
        sigs.append(Sig(op, call(op, "X", "X"), unary_cases([*near(0.0), 1e8, 1e155, *SMALL_MAGS,
                                                              *GENERIC]), _xx_truth(op)))

    # pow: constant exponents (a separate rule path each), uniform and random exponents
    pow_x = [*near(0.0), -1.0, -8.0, 1.0, 1e8, 1e-300, 5e-324, 1e300, -1e300, 0.3, 2.7]
    for p in (0.0, 1.0, 2.0, 3.0, 64.0, 0.5, -0.5, -1.0, -2.0, 2.5, 1.0 / 3.0):
        lit = repr(p) if p == int(p) else repr(p)
        sigs.append(Sig("pow", f"pow(X, {lit})", unary_cases(pow_x),
                        _pow_const_truth(p), tags={"const": p}))
    sigs.append(Sig("pow", "pow(X, u)", ru_cases([(x, u) for x in [0.0, 1e-5, 1.0, 2.7, 1e8, -1.0, 1e300]
                                                   for u in (0.0, 2.0, 0.5, -1.0, 3.7, 1e3)]),
                    _binary_truth_1d("pow", "xu")))
    sigs.append(Sig("pow", "pow(u, X)", ru_cases([(x, u) for x in [0.0, 1.0, -1.0, 1e3, -1e3, 1e8, 0.3]
                                                   for u in (2.0, 0.5, 0.0, 1.0, 1e300, 1e-300, -2.0)]),
                    _binary_truth_1d("pow", "ux")))
    sigs.append(Sig("pow", "pow(X, Y)", rr_cases([1e-5, 1.0, 2.7, 1e8, 0.0], [0.0, 2.0, 0.5, -1.0, 1e3],
                                                 corr_xs=[2.7, 1.0], corr_ys=[2.0, 0.5]),
                    _pow2_truth))

    # atan2
    a2 = [*near(0.0), 1.0, -1.0, 1e8, -1e300, 1e-300]
    sigs.append(Sig("atan2", "atan(X, u)", ru_cases([(x, u) for x in a2 for u in (0.0, -1.0, 1.0, -1e-300, 1e300)]),
                    _binary_truth_1d("atan2", "xu"), bounded=True))
    sigs.append(Sig("atan2", "atan(u, X)", ru_cases([(x, u) for x in a2 for u in (0.0, -1.0, 1.0, 1e-300, -1e300)]),
                    _binary_truth_1d("atan2", "ux"), bounded=True))
    sigs.append(Sig("atan2", "atan(X, Y)", rr_cases([0.0, 1e-10, 1.0, -1e8], [0.0, -1e-10, -1.0, 1.0, 1e300]),
                    _binary_truth_2d("atan2"), bounded=True))
    sigs.append(Sig("atan2", "atan(X, X)", unary_cases([*near(0.0), 1e8, -1e300, *GENERIC]),
                    _xx_truth("atan2"), bounded=True))

    # mod
    mod_pairs = []
    for u in (2.5, -0.7, 1.0, 1e-300, 1e300, 0.0, 5e-324, 1e8):
        xs = near(0.0, u, -2.0 * u) + ([1e6 * u + 0.25 * u] if u not in (0.0, 1e300) else []) + [*SMALL_MAGS, 0.3]
        mod_pairs += [(x, u) for x in uniq(xs)]
    sigs.append(Sig("mod", "mod(X, u)", ru_cases(mod_pairs), _binary_truth_1d("mod", "xu"),
                    bounded=True))
    sigs.append(Sig("mod", "mod(u, X)", ru_cases([(x, u) for x in [*near(0.0), 1.0, -0.7, 1e-300, 1e300, 2.5]
                                                   for u in (2.5, 0.0, -1.0, 1e8, 1e-300)]),
                    _guard(_binary_truth_1d("mod", "ux"))))
    sigs.append(Sig("mod", "mod(X, Y)", rr_cases([0.0, 2.5, 30.0, -1e8, 1e-300], [2.5, -0.7, 1e-10, 0.0, 3.0],
                                                 corr_xs=[30.0, 2.5], corr_ys=[3.0, 2.5]),
                    _guard(_binary_truth_2d("mod"))))
    sigs.append(Sig("mod", "mod(X, X)", unary_cases([*near(0.0), 1.0, 1e8, *SMALL_MAGS]),
                    _xx_truth("mod")))

    # min, max, hmin, hmax, step and the comparisons
    for op in ("min", "max", "hmin", "hmax", "step", "lt", "le", "gt", "ge", "eq", "ne"):
        ret = "bool" if op in BOOLS else "float"
        pairs = [(x, u) for u in (0.0, 1.5, -1e8, 1e300, 1e-300) for x in
                 uniq([*near(u), 0.3, *SMALL_MAGS])]
        sigs.append(Sig(op, call(op, "X", "u"), ru_cases(pairs), _binary_truth_1d(op, "xu"),
                        bounded=op in BOOLS or op == "step", ret=ret))
        if op in ("step", "lt", "min"):
            sigs.append(Sig(op, call(op, "u", "X"), ru_cases(pairs), _binary_truth_1d(op, "ux"),
                            bounded=op in BOOLS or op == "step", ret=ret))
        sigs.append(Sig(op, call(op, "X", "Y"), rr_cases([0.0, 1.5, 1e8, -1e300, 1e-300],
                                                         [0.0, 1.5 + 1e-10, 1e8, 1e300, -1.0],
                                                         corr_xs=[0.0, 1e8], corr_ys=[0.0, 1e8]),
                        _binary_truth_2d(op), bounded=op in BOOLS or op == "step", ret=ret))
        sigs.append(Sig(op, call(op, "X", "X"), unary_cases([0.0, 1.5, 1e8, *SMALL_MAGS]),
                        _xx_truth(op), bounded=op in BOOLS or op == "step", ret=ret))

    # gabor: sigma up to 1 with a computed truth, above that bounded only
    gx = [0.0, 17.3, -250.3, 1e8, 1e300, -1e-300]
    gab_cases = [case(xm=x, xs=s, ym=y, ys=s) for x in gx for y in (0.0, 88.8, 1e300)
                 for s in (0.0, 1e-8, 1e-2, 1.0, 1e2, 1e4)]
    sigs.append(Sig("gabor", "gabor(X, Y)", gab_cases, _gabor_truth, bounded=True))
    sigs.append(Sig("gabor", "gabor(X, u)", [case(xm=x, xs=s, u=y) for x in gx for y in (0.0, 88.8, -1e300)
                                             for s in (0.0, 1e-8, 1e-2, 1.0, 1e2, 1e4)],
                    _gabor_truth_1d, bounded=True))
    return sigs


def _pow_const_truth(p: float):
    def truth(c):
        mu, s = c["xm"], c["xs"]
        integer = p == int(p)
        poles = [0.0] if integer and p < 0 else []
        zmax = max(12.0, 2.0 * math.sqrt(2.0 * abs(p)) + 12.0)
        return gl_moments_1d(lambda x: np.power(x, LD(p)), mu, s, [], poles,
                             geo(0.0, mu, s), zmax=zmax)
    return truth


def _pow2_truth(c):
    """X^Y = e^(Y ln X): the integrand peaks |ln X| sd(Y) standard deviations out, so the
    window grows with it (up to 60; past that E is far beyond the double range or the
    window would need more panels than this reference spends: not computed)."""
    sy = math.hypot(c["ys"], c["yc"])
    shift = abs(math.log(abs(c["xm"]))) * sy if c["xm"] != 0.0 else 0.0
    zmax = 12.0 + 1.5 * shift
    if zmax > 60.0:
        return None
    return gl_moments_2d_joint(np.power, c["xm"], c["xs"], c["ym"], sy, c["xs"] * c["yc"],
                               outer_breaks=[0.0], zmax=zmax, n_panels=int(max(16, zmax)))


def _gabor_truth(c):
    from shd_lang.gabor import gabor

    if max(c["xs"], c["ys"]) > 1.0 or max(abs(c["xm"]), abs(c["ym"])) > 1e15:
        return None
    return t2(lambda a, b: gabor(a, b), n_panels=6)(c)


def _gabor_truth_1d(c):
    from shd_lang.gabor import gabor

    if c["xs"] > 1.0 or max(abs(c["xm"]), abs(c["u"])) > 1e15:
        return None
    return gl_moments_1d(lambda x: gabor(np.asarray(x, np.float64), c["u"]), c["xm"], c["xs"],
                         panel=2.0)


# ---- three-input ops, logic, select ------------------------------------------------------------
def ternary_sigs() -> list[Sig]:
    sigs = []
    bounds = [(0.0, 1.0), (1.0, 0.0), (0.5, 0.5), (-1e300, 1e300), (0.0, 1e-300), (1e8, 1e8 + 1.0)]
    pairs = []
    for lo, hi in bounds:
        for x in uniq([*near(lo, hi), 0.3, 1e300, -1e300, 5e-324]):
            pairs.append((x, lo, hi))
    cl = [case(xm=x, xs=s, u=lo, w=hi) for x, lo, hi in pairs for s in SIGMAS]
    sigs.append(Sig("clamp", "clamp(X, u, w)", cl,
                    t1c(lambda c: (lambda x: clamp(x, LD(c["u"]), LD(c["w"]))),
                        lambda c: [c["u"], c["w"]]), ))
    rc = [case(xm=x, xs=sx, ym=y, ys=sy, w=hi) for x in (0.0, 0.5, 1e8, 1e300) for y in (0.0, 1.0, -1e300)
          for hi in (1.0, 1e-300) for sx, sy in SIG_PAIRS[:8]]
    sigs.append(Sig("clamp", "clamp(X, Y, w)", rc,
                    t2(with_case(lambda c: (lambda a, b: clamp(a, b, c["w"]))),
                       inner_breaks=lambda v, c: np.stack([v, np.full(v.shape, c["w"])], 1))))
    rc2 = [case(xm=x, xs=sx, ym=y, ys=sy, u=lo) for x in (0.0, 0.5, 1e8, -1e300) for y in (0.0, 1.0, 1e300)
           for lo in (0.0, -1e-300) for sx, sy in SIG_PAIRS[:8]]
    sigs.append(Sig("clamp", "clamp(X, u, Y)", rc2,
                    t2(with_case(lambda c: (lambda a, b: clamp(a, c["u"], b))),
                       inner_breaks=lambda v, c: np.maximum(v, c["u"])[:, None])))

    edges = [(0.0, 1.0), (1.0, 0.0), (0.5, 0.5), (0.0, 1e-3), (0.0, 1e-300), (-1e300, 1e300), (1e8, 1e8 + 1.0)]
    sm = []
    for e0, e1 in edges:
        for x in uniq([*near(e0, e1), 0.3, 1e300, -1e300]):
            sm += [case(xm=x, xs=s, u=e0, w=e1) for s in SIGMAS]
    sigs.append(Sig("smoothstep", "smoothstep(u, w, X)", sm,
                    t1c(lambda c: (lambda x: smoothstep(LD(c["u"]), LD(c["w"]), x)),
                        lambda c: [c["u"], c["w"]]), bounded=True))
    r0 = [case(xm=x, xs=sx, ym=e0, ys=sy, w=1.0) for x in (0.0, 0.5, 1.0, 1e8) for e0 in (0.0, 1.0, 0.999, -1e300)
          for sx, sy in SIG_PAIRS[:8]]
    sigs.append(Sig("smoothstep", "smoothstep(Y, w, X)", r0,
                    t2(with_case(lambda c: (lambda a, b: smoothstep(b, c["w"], a))),
                       inner_breaks=lambda v, c: np.stack([v, np.full(v.shape, c["w"])], 1)),
                    bounded=True))
    r1 = [case(xm=x, xs=sx, ym=e1, ys=sy, u=0.0) for x in (0.0, 0.5, 1.0, 1e8) for e1 in (1.0, 0.0, 1e-3, 1e300)
          for sx, sy in SIG_PAIRS[:8]]
    sigs.append(Sig("smoothstep", "smoothstep(u, Y, X)", r1,
                    t2(with_case(lambda c: (lambda a, b: smoothstep(c["u"], b, a))),
                       inner_breaks=lambda v, c: np.stack([v, np.full(v.shape, c["u"])], 1)),
                    bounded=True))

    # select: the condition random, sides random or uniform; a side correlated with it
    sel = [case(xm=x, xs=sx, u=cu, ym=my, ys=sy, zm=mz, zs=sz)
           for x, cu in ((0.0, 0.0), (0.3, 0.0), (1e-10, 0.0), (1e8, 1e8), (1e300, 0.0))
           for my, mz in ((1.0, -1.0), (1e300, -1e300), (1000.0, 1000.5), (0.0, 0.0))
           for sx, sy, sz in ((0.0, 0.0, 0.0), (1e-8, 1.0, 1.0), (1.0, 1e-8, 1e4), (1e4, 1e4, 0.0), (1.0, 1.0, 1.0))]
    sigs.append(Sig("select", "select(X < u, Y, Z)", sel, _select_truth))
    sigs.append(Sig("select", "select(X < u, Y, w)", [dict(c, w=c["zm"], zm=0.0, zs=0.0) for c in sel],
                    _select_truth_w))
    selx = [case(xm=x, xs=sx, u=cu, ym=my, ys=sy) for x, cu in ((0.0, 0.0), (0.3, 0.0), (1e8, 1e8), (-1e300, 0.0))
            for my in (0.0, 1.0, -1e300) for sx, sy in SIG_PAIRS[:8]]
    sigs.append(Sig("select", "select(X < u, X, Y)", selx,
                    t2(with_case(lambda c: (lambda a, b: np.where(a < c["u"], a, b))),
                       outer_breaks=lambda c: [c["u"]])))

    # logic on comparisons
    lg = [case(xm=x, xs=sx, u=cu, ym=y, ys=sy, w=cw) for x, cu in ((0.0, 0.0), (1.0, 0.0), (1e8, 1e8))
          for y, cw in ((0.0, 0.0), (-1.0, 0.0), (1e-300, 0.0)) for sx, sy in SIG_PAIRS]
    for op, sym in (("and", "&&"), ("or", "||")):
        fn = (lambda a, b: a * b) if op == "and" else (lambda a, b: a + b - a * b)
        sigs.append(Sig(op, f"(X < u) {sym} (Y < w)", lg,
                        t2(with_case(lambda c, fn=fn: (lambda a, b: fn((a < c["u"]) * 1.0, (b < c["w"]) * 1.0))),
                           outer_breaks=lambda c: [c["u"]],
                           inner_breaks=lambda v, c: np.full((v.size, 1), c["w"])),
                        bounded=True, ret="bool"))
        same = [case(xm=x, xs=s, u=a, w=b) for x in uniq([*near(0.0), 1.0, 1e8]) for a, b in ((0.0, 1.0), (0.0, 0.0), (1e8, -1e8))
                for s in SIGMAS]
        sigs.append(Sig(op, f"(X < u) {sym} (X < w)", same,
                        t1c(lambda c, fn=fn: (lambda x: fn((x < c["u"]) * 1.0, (x < c["w"]) * 1.0)),
                            lambda c: [c["u"], c["w"]]), bounded=True, ret="bool"))
    nt = [case(xm=x, xs=s, u=cu) for cu in (0.0, 1e8, -1e300) for x in uniq([*near(cu), 0.3]) for s in SIGMAS]
    sigs.append(Sig("not", "!(X < u)", nt, t1c(lambda c: (lambda x: (x >= c["u"]) * 1.0),
                                               lambda c: [c["u"]]), bounded=True, ret="bool"))
    return sigs


def t1c(make_f, breaks=lambda c: [], poles=lambda c: []):
    """t1 where f depends on the point's uniforms."""
    def truth(c):
        return gl_moments_1d(make_f(c), c["xm"], c["xs"], breaks(c), poles(c))
    return truth


def _mix(p_ref: GLRef, a, b):
    """Mixture moments of (p: a, 1 - p: b), a and b (mean, var) independent of the choice."""
    p = LD(p_ref.E)
    (ma, va), (mb, vb) = (tuple(map(LD, a)), tuple(map(LD, b)))
    e = p * ma + (1 - p) * mb
    var = p * va + (1 - p) * vb + p * (1 - p) * (ma - mb) ** 2
    e2 = p * (ma * ma + va) + (1 - p) * (mb * mb + vb)
    if p == 1:
        e, var, e2 = ma, va, ma * ma + va
    elif p == 0:
        e, var, e2 = mb, vb, mb * mb + vb
    lo = min(ma - 8.5 * np.sqrt(va), mb - 8.5 * np.sqrt(vb))
    hi = max(ma + 8.5 * np.sqrt(va), mb + 8.5 * np.sqrt(vb))
    return GLRef(e, var, e2, lo, hi, bool(np.isfinite(e)))


def _select_truth(c):
    p = gl_moments_1d(lambda x: (x < c["u"]) * 1.0, c["xm"], c["xs"], [c["u"]])
    return _mix(p, (c["ym"], c["ys"] ** 2), (c["zm"], c["zs"] ** 2))


def _select_truth_w(c):
    p = gl_moments_1d(lambda x: (x < c["u"]) * 1.0, c["xm"], c["xs"], [c["u"]])
    return _mix(p, (c["ym"], c["ys"] ** 2), (c["w"], 0.0))


# ---- composites: several ops, every node under the rule -------------------------------------------
def composite_sigs() -> list[Sig]:
    pts = [case(xm=x, xs=sx, ym=y, ys=sy) for x in (0.0, 1e-10, 1.0, 1e8) for y in (0.0, -1e-10, 1e8)
           for sx, sy in SIG_PAIRS]
    cancel = [case(xm=x, xs=sx, ym=y, ys=sy) for x, y in ((1e8, 1e8), (1e8, 1e8 + 1e-4), (1e8, -1e8), (3.0, 3.0))
              for sx, sy in ((1e-4, 1e-4), (1e-8, 1e-8), (1.0, 1.0), (1e-4, 0.0))]
    one = [case(xm=x, xs=s) for x in uniq([*near(0.0), 1.0, 1e8, -1.0]) for s in SIGMAS]
    return [
        Sig("normalize", "normalize(vec2(X, Y)).x", pts,
            t2(lambda a, b: a / np.sqrt(a * a + b * b), inner_breaks=lambda v, c: np.zeros((v.size, 1)),
               outer_breaks=[0.0]), bounded=False, composite=True),
        Sig("length", "length(vec2(X, Y))", pts,
            t2(lambda a, b: np.sqrt(a * a + b * b), inner_breaks=lambda v, c: np.zeros((v.size, 1)),
               outer_breaks=[0.0]), composite=True),
        Sig("x*x-y*y", "X * X - Y * Y", pts + cancel, t2(lambda a, b: a * a - b * b), composite=True),
        Sig("(x+y)-y", "(X + Y) - Y", cancel, t2(lambda a, b: (a + b) - b), composite=True),
        Sig("1/(x*x)", "1.0 / (X * X)", one, t1(lambda x: 1.0 / (x * x), poles=[0.0],
                                                extra=domain_extra([0.0])), composite=True),
        Sig("bounded pow", "pow(clamp(X, 0.0, 1.0), 25.0)", one,
            t1(lambda x: np.clip(x, 0, 1) ** 25, [0.0, 1.0]), composite=True),
        Sig("guarded sqrt", "X < 0.0 ? 0.0 : sqrt(X)", one,
            t1(lambda x: np.where(x < 0, 0.0, np.sqrt(np.maximum(x, 0.0))), [0.0],
               extra=domain_extra([0.0])), composite=True),
        Sig("guarded log", "X > 0.0 ? log(X) : 0.0", one,
            t1(lambda x: np.where(x > 0, np.log(np.maximum(x, LD(1e-4000))), 0.0), [0.0],
               extra=domain_extra([0.0])), composite=True),
        Sig("smoothstep(fract)", "smoothstep(0.25, 0.75, fract(X))", one,
            _guard(lambda c: gl_periodic_1d(lambda x: smoothstep(LD(0.25), LD(0.75), fract(x)), 1.0,
                                            c["xm"], c["xs"], (0.0, 0.25, 0.75))),
            bounded=True, composite=True),
    ]


def all_sigs() -> list[Sig]:
    return unary_sigs() + binary_sigs() + ternary_sigs() + composite_sigs()
