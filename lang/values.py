"""Typed values during DAG construction: a type plus one DAG node per scalar lane.

`int` values exist only at compile time and carry a Python int instead of lanes. The
helpers here convert, broadcast and apply ops lane by lane; that is where vectors are
scalarized.
"""
from __future__ import annotations

from dataclasses import dataclass

from .dag import DagBuilder, NodeId
from .diagnostics import Span
from .types import BOOL, ERROR, FLOAT, INT, Type


@dataclass(frozen=True)
class Value:
    type: Type
    lanes: tuple[NodeId, ...] = ()
    int_value: int | None = None  # only for type int

    @property
    def is_error(self) -> bool:
        return self.type == ERROR


ERR = Value(ERROR)


def int_value(k: int) -> Value:
    return Value(INT, (), int(k))


def const_float(b: DagBuilder, x: float, span: Span | None = None) -> Value:
    return Value(FLOAT, (b.const(x, "f", span),))


def as_float(b: DagBuilder, v: Value, span: Span | None = None) -> Value:
    """int constants promote to float (GLSL's implicit conversion); others are unchanged."""
    if v.type == INT:
        return const_float(b, float(v.int_value), span)
    return v


def is_constant(b: DagBuilder, v: Value) -> bool:
    return v.type == INT or (bool(v.lanes) and all(b.is_const(n) for n in v.lanes))


def lanewise(b: DagBuilder, opname: str, args: list[Value], out: Type, span: Span | None) -> Value:
    """Apply a scalar op lane by lane; scalar arguments broadcast over vector ones."""
    width = max(len(a.lanes) for a in args)
    lanes = []
    for i in range(width):
        lane_args = [a.lanes[i] if len(a.lanes) > 1 else a.lanes[0] for a in args]
        lanes.append(b.apply(opname, lane_args, span))
    return Value(out, tuple(lanes))


def select_value(b: DagBuilder, cond: NodeId, a: Value, other: Value, span: Span | None) -> Value:
    """Lane-wise select between two values of the same type."""
    if a.type == INT:
        return a
    lanes = tuple(b.apply("select", (cond, x, y), span) for x, y in zip(a.lanes, other.lanes))
    return Value(a.type, lanes)


__all__ = ["Value", "ERR", "int_value", "const_float", "as_float", "is_constant", "lanewise",
           "select_value", "BOOL", "FLOAT"]
