"""`F`: a DAG node with Python operators, so rules and derivatives read like their formulas.

`F(b, nid)` wraps node `nid` of DagBuilder `b`; arithmetic with F values or plain numbers
builds new (folded, interned) nodes. Comparisons build bool nodes. Nothing here evaluates.
"""
from __future__ import annotations

import math

from .dag import DagBuilder, NodeId

SQRT2 = math.sqrt(2.0)
INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)


class F:
    __slots__ = ("b", "id")

    def __init__(self, b: DagBuilder, nid: NodeId):
        self.b = b
        self.id = nid

    def lift(self, other: "F | float") -> "F":
        if isinstance(other, F):
            return other
        return F(self.b, self.b.const(float(other)))

    def ap(self, op: str, *others: "F | float") -> "F":
        ids = (self.id, *(self.lift(o).id for o in others))
        return F(self.b, self.b.apply(op, ids))

    @property
    def is_const(self) -> bool:
        return self.b.is_const(self.id)

    @property
    def value(self) -> float:
        return self.b.node(self.id).value

    def __add__(self, o):
        return self.ap("add", o)

    def __radd__(self, o):
        return self.lift(o).ap("add", self)

    def __sub__(self, o):
        return self.ap("sub", o)

    def __rsub__(self, o):
        return self.lift(o).ap("sub", self)

    def __mul__(self, o):
        return self.ap("mul", o)

    def __rmul__(self, o):
        return self.lift(o).ap("mul", self)

    def __truediv__(self, o):
        return self.ap("div", o)

    def __rtruediv__(self, o):
        return self.lift(o).ap("div", self)

    def __neg__(self):
        return self.ap("neg")

    def __lt__(self, o):
        return self.ap("lt", o)

    def __le__(self, o):
        return self.ap("le", o)

    def __gt__(self, o):
        return self.ap("gt", o)

    def __ge__(self, o):
        return self.ap("ge", o)

    def __repr__(self) -> str:
        return f"F({self.b.node(self.id).op}:{self.id[:6]})"


def add(a: "F | float", b: "F | float") -> "F | float":
    """a + b where either may be a plain float; exact zeros add nothing (no node)."""
    if isinstance(a, float) and a == 0.0:
        return b
    if isinstance(b, float) and b == 0.0:
        return a
    return a + b


def mul(a: "F | float", b: "F | float") -> "F | float":
    """a * b where either may be a plain float; exact zeros and ones build no node."""
    for x, y in ((a, b), (b, a)):
        if isinstance(x, float):
            if x == 0.0:
                return 0.0
            if x == 1.0:
                return y
    return a * b


def const(b: DagBuilder, x: float) -> F:
    return F(b, b.const(float(x)))


def _unary(name: str):
    def fn(x: F) -> F:
        return x.ap(name)
    fn.__name__ = name
    return fn


sin, cos, tan, exp, log, sqrt, abs_, floor, fract = (
    _unary(n) for n in ("sin", "cos", "tan", "exp", "log", "sqrt", "abs", "floor", "fract"))
erfc, expm1, log1p, sign, inversesqrt, atan = (
    _unary(n) for n in ("erfc", "expm1", "log1p", "sign", "inversesqrt", "atan"))


def where(c: F, a: F | float, b: F | float) -> F:
    """select: a real branch, so a NaN or inf in the unused side cannot leak."""
    return c.ap("select", a, b)


def fmax(a: F, b: F | float) -> F:
    return a.ap("max", b)


def fmin(a: F, b: F | float) -> F:
    return a.ap("min", b)


def clip(x: F, lo: float, hi: float) -> F:
    """x brought into [lo, hi] (max with lo, then min with hi; an infinite bound is left out,
    and a NaN x stays NaN: max and min keep their first operand)."""
    if lo > -math.inf:
        x = fmax(x, lo)
    if hi < math.inf:
        x = fmin(x, hi)
    return x


def Phi(z: F) -> F:
    """Standard normal CDF, as erfc so the upper tail keeps its precision."""
    return 0.5 * erfc(-z * (1.0 / SQRT2))


def phi(z: F) -> F:
    """Standard normal density."""
    return exp(-0.5 * z * z) * INV_SQRT_2PI
