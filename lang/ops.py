"""The primitive scalar ops: one row per op, the single place an op is defined.

A row holds the op's name, its argument and result kinds ("f" float lane, "b" bool lane,
"T" whatever kind the matching branch has), its numpy meaning (double precision, elementwise;
bool lanes are 0.0/1.0) and its domain (where it is undefined, for the compact-kernel rules).
The numpy meaning *is* the language's semantics; the C backend is tested against it.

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

from dataclasses import dataclass
from typing import Callable

import numpy as np

Array = np.ndarray


@dataclass(frozen=True)
class Op:
    name: str
    args: tuple[str, ...]  # kinds: "f", "b", "T"
    result: str  # "f", "b" or "T"
    fn: Callable[..., Array] | None  # None for leaves (const, input)
    doc: str
    domain: str = "all reals"  # where the op is defined; compact-kernel rules read this
    smooth: bool = True  # False for ops the smoother must pass through unchanged (hmax, hmin)

    @property
    def arity(self) -> int:
        return len(self.args)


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


_ROWS: list[Op] = [
    Op("const", (), "T", None, "a literal or folded constant (attr: value)"),
    Op("input", (), "T", None, "one lane of an entry-function parameter (attrs: name, lane)"),
    Op("neg", ("f",), "f", np.negative, "-x"),
    Op("add", ("f", "f"), "f", np.add, "x + y"),
    Op("sub", ("f", "f"), "f", np.subtract, "x - y"),
    Op("mul", ("f", "f"), "f", np.multiply, "x * y"),
    Op("div", ("f", "f"), "f", np.divide, "x / y", "y != 0"),
    Op("sin", ("f",), "f", np.sin, "sine"),
    Op("cos", ("f",), "f", np.cos, "cosine"),
    Op("tan", ("f",), "f", np.tan, "tangent", "x != pi/2 + k*pi"),
    Op("asin", ("f",), "f", np.arcsin, "arc sine", "-1 <= x <= 1"),
    Op("acos", ("f",), "f", np.arccos, "arc cosine", "-1 <= x <= 1"),
    Op("atan", ("f",), "f", np.arctan, "arc tangent"),
    Op("atan2", ("f", "f"), "f", np.arctan2, "atan(y, x): angle of (x, y)", "(x, y) != (0, 0)"),
    Op("exp", ("f",), "f", np.exp, "e^x"),
    Op("exp2", ("f",), "f", np.exp2, "2^x"),
    Op("log", ("f",), "f", np.log, "natural log", "x > 0"),
    Op("log2", ("f",), "f", np.log2, "base-2 log", "x > 0"),
    Op("sqrt", ("f",), "f", np.sqrt, "square root", "x >= 0"),
    Op("inversesqrt", ("f",), "f", lambda x: 1.0 / np.sqrt(x), "1/sqrt(x)", "x > 0"),
    Op("pow", ("f", "f"), "f", np.power, "x^y", "x > 0, or integer y"),
    Op("abs", ("f",), "f", np.abs, "|x|"),
    Op("sign", ("f",), "f", np.sign, "-1, 0 or 1"),
    Op("floor", ("f",), "f", np.floor, "largest integer <= x"),
    Op("ceil", ("f",), "f", np.ceil, "smallest integer >= x"),
    Op("fract", ("f",), "f", lambda x: x - np.floor(x), "x - floor(x)"),
    Op("mod", ("f", "f"), "f", _mod, "x - y*floor(x/y) (floored)", "y != 0"),
    Op("min", ("f", "f"), "f", _min, "y < x ? y : x"),
    Op("max", ("f", "f"), "f", _max, "x < y ? y : x"),
    Op("hmin", ("f", "f"), "f", _min, "hard min: like min, never blended when smoothing",
       smooth=False),
    Op("hmax", ("f", "f"), "f", _max, "hard max: like max, never blended when smoothing",
       smooth=False),
    Op("clamp", ("f", "f", "f"), "f", lambda x, lo, hi: _min(_max(x, lo), hi), "min(max(x, lo), hi)"),
    Op("step", ("f", "f"), "f", _step, "step(edge, x) = x < edge ? 0 : 1"),
    Op("smoothstep", ("f", "f", "f"), "f", _smoothstep, "Hermite step between e0 and e1"),
    Op("lt", ("f", "f"), "b", lambda x, y: _b(x < y), "x < y"),
    Op("le", ("f", "f"), "b", lambda x, y: _b(x <= y), "x <= y"),
    Op("gt", ("f", "f"), "b", lambda x, y: _b(x > y), "x > y"),
    Op("ge", ("f", "f"), "b", lambda x, y: _b(x >= y), "x >= y"),
    Op("eq", ("T", "T"), "b", lambda x, y: _b(x == y), "x == y"),
    Op("ne", ("T", "T"), "b", lambda x, y: _b(x != y), "x != y"),
    Op("and", ("b", "b"), "b", lambda x, y: _b((x != 0) & (y != 0)), "x && y"),
    Op("or", ("b", "b"), "b", lambda x, y: _b((x != 0) | (y != 0)), "x || y"),
    Op("not", ("b",), "b", lambda x: _b(x == 0), "!x"),
    Op("select", ("b", "T", "T"), "T", lambda c, a, b: np.where(c != 0, a, b),
       "select(c, a, b) = c ? a : b"),
]

OPS: dict[str, Op] = {op.name: op for op in _ROWS}


def op(name: str) -> Op:
    return OPS[name]
