"""Builtin functions (GLSL names and semantics): type rules and their scalarized expansion.

Functions with a primitive op map to it lane by lane; the rest (mix, dot, length, distance,
cross, normalize) expand into primitive ops here. Vector forms apply per lane, and a float
argument broadcasts against vector ones (a superset of GLSL's genType/float overloads).
"""
from __future__ import annotations

import math
from typing import Callable, Protocol

from .dag import DagBuilder
from .diagnostics import Span
from .types import BOOL, ERROR, FLOAT, INT, VEC3, Type, is_floaty
from .values import ERR, Value, as_float, lanewise, select_value


class Ctx(Protocol):
    b: DagBuilder

    def error(self, message: str, span: Span | None, *notes) -> Value: ...


Handler = Callable[[Ctx, list[Value], list[Span], Span], Value]

_UNARY = ["sin", "cos", "tan", "asin", "acos", "exp", "exp2", "log", "log2", "sqrt",
          "inversesqrt", "abs", "sign", "floor", "ceil", "fract"]
_BINARY = ["pow", "mod", "min", "max", "hmin", "hmax", "step", "gabor"]
_TERNARY = ["clamp", "smoothstep"]


def _arity(ctx: Ctx, name: str, args, call: Span, counts: tuple[int, ...]) -> bool:
    if len(args) in counts:
        return True
    want = " or ".join(str(c) for c in counts)
    plural = "" if counts == (1,) else "s"
    ctx.error(f"'{name}' takes {want} argument{plural}, got {len(args)}", call)
    return False


def _floats(ctx: Ctx, name: str, args: list[Value], spans: list[Span],
            call: Span) -> list[Value] | None:
    """Promote ints, require float/vecN, and check that vector sizes agree."""
    out, ok = [], True
    for i, (v, span) in enumerate(zip(args, spans), 1):
        v = as_float(ctx.b, v, span)
        if not is_floaty(v.type):
            ctx.error(f"argument {i} of '{name}' has type {v.type}; expected float or a vector", span)
            ok = False
        out.append(v)
    if not ok:
        return None
    sizes = {v.type for v in out if v.type.is_vector}
    if len(sizes) > 1:
        names = " and ".join(sorted(str(t) for t in sizes))
        ctx.error(f"arguments of '{name}' mix vector sizes ({names})", call)
        return None
    return out


def _float_args(ctx: Ctx, name: str, args, spans, call: Span, counts) -> list[Value] | None:
    """Arity, then float/vector argument checks: the start of most handlers."""
    if not _arity(ctx, name, args, call, counts):
        return None
    return _floats(ctx, name, args, spans, call)


def _result_type(args: list[Value]) -> Type:
    return next((v.type for v in args if v.type.is_vector), FLOAT)


def _map(opname: str, counts: tuple[int, ...]) -> Handler:
    def handler(ctx, args, spans, call):
        if not _arity(ctx, opname, args, call, counts):
            return ERR
        fl = _floats(ctx, opname, args, spans, call)
        if fl is None:
            return ERR
        return lanewise(ctx.b, opname, fl, _result_type(fl), call)
    return handler


def _atan(ctx, args, spans, call):
    fl = _float_args(ctx, "atan", args, spans, call, (1, 2))
    if fl is None:
        return ERR
    return lanewise(ctx.b, "atan" if len(fl) == 1 else "atan2", fl, _result_type(fl), call)


def _arith(ctx: Ctx, opname: str, a: Value, c: Value, span: Span) -> Value:
    return lanewise(ctx.b, opname, [a, c], _result_type([a, c]), span)


def _mix(ctx, args, spans, call):
    fl = _float_args(ctx, "mix", args, spans, call, (3,))
    if fl is None:
        return ERR
    x, y, t = fl
    one = Value(FLOAT, (ctx.b.const(1.0),))
    left = _arith(ctx, "mul", x, _arith(ctx, "sub", one, t, call), call)
    return _arith(ctx, "add", left, _arith(ctx, "mul", y, t, call), call)


def dot_lanes(ctx: Ctx, a: Value, c: Value, span: Span) -> Value:
    prods = [ctx.b.apply("mul", (x, y), span) for x, y in zip(a.lanes, c.lanes)]
    total = prods[0]
    for p in prods[1:]:
        total = ctx.b.apply("add", (total, p), span)
    return Value(FLOAT, (total,))


def _same_width(ctx: Ctx, name: str, args, spans, call, count: int) -> list[Value] | None:
    fl = _float_args(ctx, name, args, spans, call, (count,))
    if fl is None:
        return None
    if len({v.type for v in fl}) > 1:
        ctx.error(f"arguments of '{name}' must have the same type, got "
                  + " and ".join(str(v.type) for v in fl), call)
        return None
    return fl


def _dot(ctx, args, spans, call):
    fl = _same_width(ctx, "dot", args, spans, call, 2)
    return ERR if fl is None else dot_lanes(ctx, fl[0], fl[1], call)


def _length_of(ctx: Ctx, v: Value, call: Span) -> Value:
    d = dot_lanes(ctx, v, v, call)
    return Value(FLOAT, (ctx.b.apply("sqrt", d.lanes, call),))


def _length(ctx, args, spans, call):
    fl = _same_width(ctx, "length", args, spans, call, 1)
    return ERR if fl is None else _length_of(ctx, fl[0], call)


def _distance(ctx, args, spans, call):
    fl = _same_width(ctx, "distance", args, spans, call, 2)
    if fl is None:
        return ERR
    return _length_of(ctx, _arith(ctx, "sub", fl[0], fl[1], call), call)


def _normalize(ctx, args, spans, call):
    fl = _same_width(ctx, "normalize", args, spans, call, 1)
    if fl is None:
        return ERR
    return _arith(ctx, "div", fl[0], _length_of(ctx, fl[0], call), call)


def _cross(ctx, args, spans, call):
    fl = _same_width(ctx, "cross", args, spans, call, 2)
    if fl is None:
        return ERR
    if fl[0].type != VEC3:
        return ctx.error(f"'cross' takes two vec3 arguments, got {fl[0].type}", call)
    (a0, a1, a2), (b0, b1, b2) = fl[0].lanes, fl[1].lanes
    b = ctx.b

    def term(p, q, r, s):
        return b.apply("sub", (b.apply("mul", (p, q), call), b.apply("mul", (r, s), call)), call)

    return Value(VEC3, (term(a1, b2, a2, b1), term(a2, b0, a0, b2), term(a0, b1, a1, b0)))


def _scaled(factor: float, name: str) -> Handler:
    def handler(ctx, args, spans, call):
        fl = _float_args(ctx, name, args, spans, call, (1,))
        if fl is None:
            return ERR
        k = Value(FLOAT, (ctx.b.const(factor),))
        return _arith(ctx, "mul", fl[0], k, call)
    return handler


def _round(ctx, args, spans, call):
    """round(x) = floor(x + 0.5): halves round up (GLSL leaves the direction open)."""
    fl = _float_args(ctx, "round", args, spans, call, (1,))
    if fl is None:
        return ERR
    half = Value(FLOAT, (ctx.b.const(0.5),))
    return lanewise(ctx.b, "floor", [_arith(ctx, "add", fl[0], half, call)], fl[0].type, call)


def _trunc(ctx, args, spans, call):
    """trunc(x) = sign(x) * floor(|x|): rounds toward zero."""
    fl = _float_args(ctx, "trunc", args, spans, call, (1,))
    if fl is None:
        return ERR
    x = fl[0]
    mag = lanewise(ctx.b, "floor", [lanewise(ctx.b, "abs", [x], x.type, call)], x.type, call)
    return _arith(ctx, "mul", lanewise(ctx.b, "sign", [x], x.type, call), mag, call)


def _select(ctx, args, spans, call):
    if not _arity(ctx, "select", args, call, (3,)):
        return ERR
    return select_values(ctx, args[0], args[1], args[2], spans, call, "select")


def select_values(ctx: Ctx, cond: Value, a: Value, other: Value, spans, call, what: str) -> Value:
    """Shared by select(), the ternary operator: a bool scalar picks lanes of a or other."""
    if cond.type != BOOL:
        return ctx.error(f"the condition of {what} must be bool, got {cond.type}", spans[0])
    if a.type == INT and other.type == INT and ctx.b.is_const(cond.lanes[0]):
        return a if ctx.b.node(cond.lanes[0]).value else other
    # Under a runtime condition two int sides become floats: ints exist only at compile time.
    a, other = as_float(ctx.b, a, spans[1]), as_float(ctx.b, other, spans[2])
    if a.type != other.type:
        return ctx.error(f"the two sides of {what} have different types ({a.type} and "
                         f"{other.type})", call)
    return select_value(ctx.b, cond.lanes[0], a, other, call)


BUILTINS: dict[str, Handler] = {
    **{n: _map(n, (1,)) for n in _UNARY},
    **{n: _map(n, (2,)) for n in _BINARY},
    **{n: _map(n, (3,)) for n in _TERNARY},
    "atan": _atan, "mix": _mix, "dot": _dot, "length": _length, "distance": _distance,
    "normalize": _normalize, "cross": _cross, "select": _select, "round": _round,
    "trunc": _trunc, "radians": _scaled(math.pi / 180.0, "radians"),
    "degrees": _scaled(180.0 / math.pi, "degrees"),
}

__all__ = ["BUILTINS", "Ctx", "select_values", "dot_lanes", "ERROR"]
