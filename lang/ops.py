"""The primitive scalar ops: one row per op, the single place an op is defined.

A row holds the op's name, its argument and result kinds ("f" float lane, "b" bool lane,
"T" whatever kind the matching branch has), its numpy meaning (double precision, elementwise;
bool lanes are 0.0/1.0), its partial derivatives (for the rules that need gradients), whether
it is internal, its C expression (and its GLSL one where GLSL spells it otherwise) and its cost (in adds, which decides when the C backend
branches around work). The numpy meaning *is* the language's semantics; the C
backend is tested against it. Three internal rows are structural: a Monte-Carlo group `mc`
(its body runs on many draws per point: lang/rules/mc.py) and `mc_mean`, `mc_var`, which
read one output's moment of a group; the interpreter and the C backend evaluate them by their
`group` and `moment` columns. Where an op is undefined is known by the rules that care (the
compact-kernel rules' distance to the nearest undefined point, lang/rules/compact.py).

Degenerate cases are defined here, not left to the platform:
- min(x, y) = y < x ? y : x and max(x, y) = x < y ? y : x (GLSL's definitions; with a NaN
  operand the result is the first operand unless the comparison says otherwise).
- clamp(x, lo, hi) = min(max(x, lo), hi), so lo > hi gives hi.
- smoothstep(e0, e1, x): t = clamp((x - e0)/(e1 - e0), 0, 1), t*t*(3 - 2t); e0 > e1 gives the
  mirrored (decreasing) curve; e0 == e1 is step(e0, x).
- step(e, x) = x < e ? 0 : 1, sign(0) = 0, fract(x) = x - floor(x),
  mod(x, y) = x - y*floor(x/y) (floored; mod(x, 0) is NaN).
- IEEE results elsewhere: log(0) = -inf, sqrt(-1) = NaN, inversesqrt(+0) = inf and
  inversesqrt(-0) = -inf (it is 1/sqrt(x)),
  pow(negative, non-integer) = NaN, pow(0, 0) = 1, atan(0, 0) = 0.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from . import gabor
from . import intervals as I

Array = np.ndarray


@dataclass(frozen=True)
class Op:
    name: str
    args: tuple[str, ...]  # kinds: "f", "b", "T"
    result: str  # "f", "b" or "T"
    fn: Callable[..., Array] | None  # None for leaves (const, input)
    # d(i, args, out) -> the partial derivative in argument i, built from `F` values (see
    # lang/frag.py) or a float; 0.0 where it is zero almost everywhere.
    d: Callable | None = None
    internal: bool = False  # only used inside smoothed programs; not a language builtin
    c: str | None = None  # C expression, {0}, {1}, ... for the arguments (backend_c/prelude.h)
    glsl: str | None = None  # GLSL expression where it differs from `c` (backend_glsl/prelude.glsl)
    cost: int = 1  # rough cost of one evaluation, in adds
    group: bool = False  # a Monte-Carlo group: any number of arguments, a body of its own
    moment: str | None = None  # "mean" or "var": reads that moment of its group argument
    # rng(*arg_intervals) -> the interval of every real value the op can take (lang/intervals.py);
    # None: unbounded (leaves are given theirs by lang/passes/ranges.py)
    rng: Callable | None = None

    @property
    def arity(self) -> int:
        return len(self.args)

    @property
    def sampling(self) -> bool:
        """A Monte-Carlo group or one of its moments: per point by construction."""
        return self.group or self.moment is not None


def _b(x: Array) -> Array:
    return x.astype(np.float64)


def _min(x, y):
    return np.where(y < x, y, x)


def _max(x, y):
    return np.where(x < y, y, x)


def _step(e, x):
    return np.where(x < e, 0.0, 1.0)


def _smoothstep(e0, e1, x):
    width = e1 - e0
    same = width == 0
    t = _min(_max((x - e0) / np.where(same, 1.0, width), 0.0), 1.0)
    return np.where(same, _step(e0, x), t * t * (3.0 - 2.0 * t))


def _mod(x, y):
    return x - y * np.floor(x / y)


def _erfc(x):
    return np.asarray(np.frompyfunc(math.erfc, 1, 1)(x), dtype=np.float64)


LN2 = math.log(2.0)
_PI, _HALF_PI = math.nextafter(math.pi, 4.0), math.nextafter(math.pi / 2.0, 2.0)  # rounded outward
_PAD = 1e-15  # relative widening of a library function's range for its rounding
_ALL, _UNIT = I.const_range(-math.inf, math.inf), I.const_range(0.0, 1.0)
_TWO_OVER_SQRT_PI = 2.0 / math.sqrt(math.pi)


def _sel(c, a, b):
    """select(c, a, b) on F values (the derivative of a piecewise op picks a piece)."""
    return c.ap("select", a, b)


_ROWS: list[Op] = [
    Op("const", (), "T", None),  # a literal or folded constant (attrs: its value)
    Op("input", (), "T", None),  # one lane of an entry-function parameter (attrs: name, lane)
    Op("neg", ("f",), "f", np.negative, d=lambda i, a, o: -1.0,
       rng=I.neg, c="(-{0})"),
    Op("add", ("f", "f"), "f", np.add, d=lambda i, a, o: 1.0,
       rng=I.add, c="({0} + {1})"),
    Op("sub", ("f", "f"), "f", np.subtract, d=lambda i, a, o: 1.0 if i == 0 else -1.0,
       rng=I.sub, c="({0} - {1})"),
    Op("mul", ("f", "f"), "f", np.multiply, d=lambda i, a, o: a[1 - i],
       rng=I.mul, c="({0} * {1})"),
    Op("div", ("f", "f"), "f", np.divide,
       d=lambda i, a, o: 1.0 / a[1] if i == 0 else -o / a[1],
       cost=8, rng=I.div, c="({0} / {1})"),
    Op("sin", ("f",), "f", np.sin, d=lambda i, a, o: a[0].ap("cos"),
       cost=8, rng=I.periodic, c="sin({0})"),
    Op("cos", ("f",), "f", np.cos, d=lambda i, a, o: -a[0].ap("sin"),
       cost=8, rng=I.periodic, c="cos({0})"),
    Op("tan", ("f",), "f", np.tan, d=lambda i, a, o: 1.0 + o * o,
       cost=8, rng=_ALL, c="tan({0})"),
    Op("asin", ("f",), "f", np.arcsin,
       d=lambda i, a, o: ((1.0 - a[0]) * (1.0 + a[0])).ap("inversesqrt"),
       cost=8, rng=I.const_range(-_HALF_PI, _HALF_PI), c="asin({0})", glsl="shd_asin({0})"),
    Op("acos", ("f",), "f", np.arccos,
       d=lambda i, a, o: -((1.0 - a[0]) * (1.0 + a[0])).ap("inversesqrt"),
       cost=8, rng=I.const_range(0.0, _PI), c="acos({0})", glsl="shd_acos({0})"),
    Op("atan", ("f",), "f", np.arctan, d=lambda i, a, o: 1.0 / (1.0 + a[0] * a[0]),
       cost=8, rng=I.const_range(-_HALF_PI, _HALF_PI), c="atan({0})"),
    Op("atan2", ("f", "f"), "f", np.arctan2,  # atan(y, x): the angle of (x, y)
       d=lambda i, a, o: (a[1] if i == 0 else -a[0]) / (a[0] * a[0] + a[1] * a[1]),
       cost=8, rng=I.const_range(-_PI, _PI), c="atan2({0}, {1})", glsl="shd_atan2({0}, {1})"),
    Op("exp", ("f",), "f", np.exp, d=lambda i, a, o: o,
       cost=8, rng=I.monotone(math.exp, 0.0, pad=_PAD), c="exp({0})"),
    Op("exp2", ("f",), "f", np.exp2, d=lambda i, a, o: o * LN2,
       cost=8, rng=I.monotone(lambda x: 2.0 ** x, 0.0, pad=_PAD), c="exp2({0})"),
    Op("log", ("f",), "f", np.log, d=lambda i, a, o: 1.0 / a[0],
       cost=8, rng=I.monotone(math.log, pad=_PAD), c="log({0})"),
    Op("log2", ("f",), "f", np.log2, d=lambda i, a, o: 1.0 / (a[0] * LN2),
       cost=8, rng=I.monotone(math.log2, pad=_PAD), c="log2({0})"),
    Op("sqrt", ("f",), "f", np.sqrt, d=lambda i, a, o: 0.5 / o,
       cost=8, rng=I.sqrt, c="sqrt({0})"),
    Op("inversesqrt", ("f",), "f", lambda x: 1.0 / np.sqrt(x),
       d=lambda i, a, o: -0.5 * o / a[0],
       cost=8, rng=I.inversesqrt, c="(1.0 / sqrt({0}))"),
    Op("pow", ("f", "f"), "f", np.power,
       d=lambda i, a, o: (a[1] * a[0].ap("pow", a[1] - 1.0)) if i == 0 else o * a[0].ap("log"),
       cost=8, rng=I.pow_, c="pow({0}, {1})", glsl="shd_pow({0}, {1})"),
    Op("abs", ("f",), "f", np.abs, d=lambda i, a, o: a[0].ap("sign"),
       rng=I.abs_, c="fabs({0})", glsl="abs({0})"),
    Op("sign", ("f",), "f", np.sign, d=lambda i, a, o: 0.0,
       rng=I.sign, c="shd_sign({0})"),
    Op("floor", ("f",), "f", np.floor, d=lambda i, a, o: 0.0,
       rng=I.floor, c="floor({0})"),
    Op("ceil", ("f",), "f", np.ceil, d=lambda i, a, o: 0.0,
       rng=I.ceil, c="ceil({0})"),
    Op("fract", ("f",), "f", lambda x: x - np.floor(x), d=lambda i, a, o: 1.0,
       rng=I.fract, c="shd_fract({0})"),
    Op("mod", ("f", "f"), "f", _mod,
       d=lambda i, a, o: 1.0 if i == 0 else -(a[0] / a[1]).ap("floor"),
       cost=8, rng=I.mod, c="shd_mod({0}, {1})"),
    Op("min", ("f", "f"), "f", _min,
       d=lambda i, a, o: _sel(a[1] < a[0], 0.0 if i == 0 else 1.0, 1.0 if i == 0 else 0.0),
       rng=I.fmin, c="shd_min({0}, {1})"),
    Op("max", ("f", "f"), "f", _max,
       d=lambda i, a, o: _sel(a[0] < a[1], 0.0 if i == 0 else 1.0, 1.0 if i == 0 else 0.0),
       rng=I.fmax, c="shd_max({0}, {1})"),
    # hmin, hmax: min and max that smoothing never blends (their one rule, gaussian, passes
    # the moments of the operand whose mean wins; lang/rules/gaussian_arith.py)
    Op("hmin", ("f", "f"), "f", _min,
       d=lambda i, a, o: _sel(a[1] < a[0], 0.0 if i == 0 else 1.0, 1.0 if i == 0 else 0.0),
       rng=I.fmin, c="shd_min({0}, {1})"),
    Op("hmax", ("f", "f"), "f", _max,
       d=lambda i, a, o: _sel(a[0] < a[1], 0.0 if i == 0 else 1.0, 1.0 if i == 0 else 0.0),
       rng=I.fmax, c="shd_max({0}, {1})"),
    Op("clamp", ("f", "f", "f"), "f", lambda x, lo, hi: _min(_max(x, lo), hi),
       d=lambda i, a, o: _clamp_d(i, a),
       rng=I.clamp, c="shd_min(shd_max({0}, {1}), {2})"),
    Op("step", ("f", "f"), "f", _step, d=lambda i, a, o: 0.0,
       rng=_UNIT, c="shd_step({0}, {1})"),
    Op("smoothstep", ("f", "f", "f"), "f", _smoothstep,
       d=lambda i, a, o: _smoothstep_d(i, a),
       rng=I.smoothstep, c="shd_smoothstep({0}, {1}, {2})"),
    Op("lt", ("f", "f"), "b", lambda x, y: _b(x < y), d=lambda i, a, o: 0.0,
       rng=_UNIT, c="({0} < {1} ? 1.0 : 0.0)"),
    Op("le", ("f", "f"), "b", lambda x, y: _b(x <= y), d=lambda i, a, o: 0.0,
       rng=_UNIT, c="({0} <= {1} ? 1.0 : 0.0)"),
    Op("gt", ("f", "f"), "b", lambda x, y: _b(x > y), d=lambda i, a, o: 0.0,
       rng=_UNIT, c="({0} > {1} ? 1.0 : 0.0)"),
    Op("ge", ("f", "f"), "b", lambda x, y: _b(x >= y), d=lambda i, a, o: 0.0,
       rng=_UNIT, c="({0} >= {1} ? 1.0 : 0.0)"),
    Op("eq", ("T", "T"), "b", lambda x, y: _b(x == y), d=lambda i, a, o: 0.0,
       rng=_UNIT, c="({0} == {1} ? 1.0 : 0.0)"),
    Op("ne", ("T", "T"), "b", lambda x, y: _b(x != y), d=lambda i, a, o: 0.0,
       rng=_UNIT, c="({0} != {1} ? 1.0 : 0.0)"),
    Op("and", ("b", "b"), "b", lambda x, y: _b((x != 0) & (y != 0)),
       d=lambda i, a, o: 0.0,
       rng=_UNIT, c="(({0} != 0.0 && {1} != 0.0) ? 1.0 : 0.0)"),
    Op("or", ("b", "b"), "b", lambda x, y: _b((x != 0) | (y != 0)),
       d=lambda i, a, o: 0.0,
       rng=_UNIT, c="(({0} != 0.0 || {1} != 0.0) ? 1.0 : 0.0)"),
    Op("not", ("b",), "b", lambda x: _b(x == 0), d=lambda i, a, o: 0.0,
       rng=_UNIT, c="({0} == 0.0 ? 1.0 : 0.0)"),
    Op("select", ("b", "T", "T"), "T", lambda c, a, b: np.where(c != 0, a, b),
       d=lambda i, a, o: 0.0 if i == 0 else _sel(a[0], 1.0 if i == 1 else 0.0,
                                                 0.0 if i == 1 else 1.0),
       rng=I.select, c="({0} != 0.0 ? {1} : {2})"),
    Op("gabor", ("f", "f"), "f", lambda u, v: gabor.gabor(u, v),  # Gabor noise, sd about 1/3
       d=lambda i, a, o: a[0].ap("gabor_du" if i == 0 else "gabor_dv", a[1]),
       cost=200, rng=lambda u, v: (-gabor.bound(), gabor.bound()),
       c="shd_gabor_eval({0}, {1}, 0.0, 0.0, 0)"),
    # Internal ops: rules build smoothed programs out of these; no language builtin is one.
    Op("gabor_du", ("f", "f"), "f", lambda u, v: gabor.gabor_d(u, v, 0),
       internal=True, d=lambda i, a, o: 0.0, cost=200,
       rng=_ALL, c="shd_gabor_eval({0}, {1}, 0.0, 0.0, 1)"),
    Op("gabor_dv", ("f", "f"), "f", lambda u, v: gabor.gabor_d(u, v, 1),
       internal=True, d=lambda i, a, o: 0.0, cost=200,
       rng=_ALL, c="shd_gabor_eval({0}, {1}, 0.0, 0.0, 2)"),
    Op("gabor_filtered", ("f", "f", "f", "f"), "f",  # filtered by N(0, diag(vu, vv)) at (mu, mv)
       lambda mu, mv, vu, vv: gabor.gabor_filtered(mu, mv, vu, vv), internal=True,
       d=lambda i, a, o: 0.0, cost=200, rng=lambda *a: (-gabor.bound(), gabor.bound()),
       c="shd_gabor_eval({0}, {1}, {2}, {3}, 3)"),
    Op("erfc", ("f",), "f", _erfc, internal=True,
       d=lambda i, a, o: -_TWO_OVER_SQRT_PI * (-(a[0] * a[0])).ap("exp"),
       cost=8, rng=I.const_range(0.0, 2.0), c="erfc({0})", glsl="shd_erfc({0})"),
    Op("expm1", ("f",), "f", np.expm1, internal=True,
       d=lambda i, a, o: a[0].ap("exp"),
       cost=8, rng=I.monotone(math.expm1, -1.0, pad=_PAD), c="expm1({0})", glsl="shd_expm1({0})"),
    # finite(x): 1 where x is neither NaN nor infinite. Rules test finiteness with it, never
    # with |x| < inf: GPU compilers fold that comparison to true (they assume finite math),
    # and keep isnan and isinf.
    Op("finite", ("f",), "b", lambda x: _b(np.isfinite(x)), internal=True,
       d=lambda i, a, o: 0.0, rng=_UNIT, c="(isfinite({0}) ? 1.0 : 0.0)",
       glsl="((isnan({0}) || isinf({0})) ? 0.0 : 1.0)"),
    Op("log1p", ("f",), "f", np.log1p, internal=True,
       d=lambda i, a, o: 1.0 / (1.0 + a[0]),
       cost=8, rng=I.monotone(math.log1p, pad=_PAD), c="log1p({0})", glsl="shd_log1p({0})"),
    # Monte-Carlo groups (attrs: region key, samples, seed, input flags, pattern) and their
    # moments (attrs: the group output's index); arguments: each input's mean (and variance,
    # for a random one), then the point index.
    Op("mc", (), "g", None, internal=True, cost=1000, group=True),
    Op("mc_mean", ("g",), "f", None, internal=True, moment="mean"),
    Op("mc_var", ("g",), "f", None, internal=True, moment="var"),
]



def _clamp_d(i, a):
    x, lo, hi = a
    m = _sel(x < lo, lo, x)  # max(x, lo)
    inner = _sel(hi < m, 0.0, 1.0)  # d min(m, hi) / dm
    if i == 0:
        return _sel(x < lo, 0.0, inner)
    if i == 1:
        return _sel(x < lo, inner, 0.0)
    return _sel(hi < m, 1.0, 0.0)


def _smoothstep_d(i, a):
    e0, e1, x = a
    width = e1 - e0
    t = ((x - e0) / width).ap("clamp", 0.0, 1.0)
    slope = 6.0 * t * (1.0 - t) / width  # d/dx; zero outside [e0, e1]
    if i == 2:
        return slope
    return slope * ((x - e1) / width if i == 0 else (e0 - x) / width)


OPS: dict[str, Op] = {op.name: op for op in _ROWS}


def op(name: str) -> Op:
    return OPS[name]
