"""Expression checking: syntax expression → typed Value of DAG lanes.

Iterative post-order walk (an explicit stack, no recursion), so 5,000-deep expressions
need no recursion-limit tricks. Every error is reported through the checker and yields the
poisoned ERR value, which silences follow-on errors from the same expression.
"""
from __future__ import annotations

import difflib
import math
from typing import TYPE_CHECKING

from . import syntax as S
from .builtins import BUILTINS, select_values
from .diagnostics import InternalError, Note, Span
from .types import BOOL, BY_NAME, FLOAT, INT, Type, int_fits, is_floaty, vec_of
from .values import ERR, Value, as_float, int_value, is_constant, lanewise

if TYPE_CHECKING:
    from .typecheck import CallFrame, Checker

_ARITH = {"+": "add", "-": "sub", "*": "mul", "/": "div"}
_COMPARE = {"<": "lt", "<=": "le", ">": "gt", ">=": "ge"}
_SWIZZLE_SETS = ("xyzw", "rgba", "stpq")


MAX_SUGGEST_LEN = 64  # difflib's cost grows with the product of the lengths


def suggest(name: str, candidates) -> tuple[Note, ...]:
    if len(name) > MAX_SUGGEST_LEN:
        return ()
    close = difflib.get_close_matches(
        name, [c for c in candidates if len(c) <= MAX_SUGGEST_LEN], n=1)
    return (Note(f"did you mean '{close[0]}'?"),) if close else ()


def swizzle_indices(field: str, width: int) -> list[int] | str:
    """Lane indices of a swizzle like 'xy' or 'rgb', or an error message."""
    for letters in _SWIZZLE_SETS:
        if all(ch in letters for ch in field):
            if len(field) > 4:
                return f"swizzle '.{field}' has more than 4 components"
            idx = [letters.index(ch) for ch in field]
            if max(idx) >= width:
                return f"swizzle '.{field}' names a component that a vec{width} does not have"
            return idx
    return f"'.{field}' is not a swizzle (use components from one of xyzw, rgba, stpq)"


class ExprChecker:
    def __init__(self, checker: "Checker"):
        self.c = checker
        self.b = checker.b

    def eval(self, root: S.Expr, frame: "CallFrame") -> Value:
        if self.c.out_of_steps:
            return ERR
        out: list[Value] = []
        stack: list[tuple[S.Expr, bool]] = [(root, False)]
        work = 1
        while stack:
            e, expanded = stack.pop()
            kids = S.children(e)
            if kids and not expanded:
                stack.append((e, True))
                stack.extend((k, False) for k in reversed(kids))
                continue
            args = out[len(out) - len(kids):] if kids else []
            del out[len(out) - len(kids):]
            if any(a.is_error for a in args):
                out.append(ERR)
            else:
                out.append(self.combine(e, args, frame))
            work += max(1, len(out[-1].lanes))
        # A step a lane: a vec4 operation builds four DAG nodes, and costs about four times a
        # float one. Inlined calls count their own statements as they run.
        return out[0] if self.c.step(work, root.span) else ERR

    def err(self, msg: str, span: Span | None, *notes: Note, value_dependent=False) -> Value:
        return self.c.error(msg, span, *notes, value_dependent=value_dependent)

    def combine(self, e: S.Expr, args: list[Value], frame: "CallFrame") -> Value:
        b = self.b
        match e:
            case S.Num(value=v, is_int=True):
                return int_value(v)
            case S.Num(value=v):
                return Value(FLOAT, (b.const(v, "f", e.span),))
            case S.BoolLit(value=v):
                return Value(BOOL, (b.const(v, "b", e.span),))
            case S.Name(id=name):
                return self.c.read_var(frame, name, e.span)
            case S.Unary():
                return self.unary(e, args[0])
            case S.Binary():
                return self.binary(e, args[0], args[1])
            case S.Ternary():
                spans = [e.cond.span, e.then.span, e.other.span]
                return select_values(self.c, args[0], args[1], args[2], spans, e.span,
                                     "the ternary operator")
            case S.Call():
                return self.call(e, args)
            case S.Member():
                return self.member(args[0], e.field, e.field_span)
            case S.Index():
                return self.index(args[0], args[1], e.index.span)
        raise InternalError(f"unknown expression {type(e).__name__}")

    # ---- operators -----------------------------------------------------------------------
    def unary(self, e: S.Unary, v: Value) -> Value:
        if e.op == "!":
            if v.type != BOOL:
                return self.err(f"'!' needs a bool operand, got {v.type}", e.span)
            return Value(BOOL, (self.b.apply("not", v.lanes, e.span),))
        if v.type == INT:
            if e.op == "+":
                return v
            return self.int_result(-v.int_value, f"-({v.int_value})", e.span)
        if not is_floaty(v.type):
            return self.err(f"unary '{e.op}' needs a number or vector, got {v.type}", e.span)
        return v if e.op == "+" else lanewise(self.b, "neg", [v], v.type, e.span)

    def binary(self, e: S.Binary, a: Value, c: Value) -> Value:
        op = e.op
        if a.is_error or c.is_error:
            return ERR
        types = f"{a.type} and {c.type}"  # as written, before int → float promotion
        if op in ("&&", "||"):
            if a.type != BOOL or c.type != BOOL:
                return self.err(f"'{op}' needs bool operands, got {a.type} and {c.type}", e.op_span)
            name = "and" if op == "&&" else "or"
            return Value(BOOL, (self.b.apply(name, (a.lanes[0], c.lanes[0]), e.span),))
        if a.type == INT and c.type == INT:
            return self.int_binary(e, a.int_value, c.int_value)
        a, c = as_float(self.b, a, e.left.span), as_float(self.b, c, e.right.span)
        if op in _ARITH:
            if not (is_floaty(a.type) and is_floaty(c.type)):
                return self.err(f"cannot apply '{op}' to {types}", e.op_span)
            if a.type.is_vector and c.type.is_vector and a.type != c.type:
                return self.err(f"cannot apply '{op}' to {a.type} and {c.type}: vector sizes "
                                "differ", e.op_span)
            out = a.type if a.type.is_vector else c.type
            return lanewise(self.b, _ARITH[op], [a, c], out, e.span)
        if op in _COMPARE:
            if a.type != FLOAT or c.type != FLOAT:
                hint = (Note("compare components, e.g. a.x < b.x"),) if (
                    a.type.is_vector or c.type.is_vector) else ()
                return self.err(f"'{op}' compares two floats, got {types}",
                                e.op_span, *hint)
            return Value(BOOL, (self.b.apply(_COMPARE[op], (a.lanes[0], c.lanes[0]), e.span),))
        # == and !=
        if a.type != c.type:
            return self.err(f"cannot compare {types.replace(' and ', ' with ')}", e.op_span)
        lanes = [self.b.apply("eq" if op == "==" else "ne", (x, y), e.span)
                 for x, y in zip(a.lanes, c.lanes)]
        total = lanes[0]
        for lane in lanes[1:]:
            total = self.b.apply("and" if op == "==" else "or", (total, lane), e.span)
        return Value(BOOL, (total,))

    def int_binary(self, e: S.Binary, x: int, y: int) -> Value:
        op = e.op
        if op in ("+", "-", "*"):
            r = x + y if op == "+" else x - y if op == "-" else x * y
            return self.int_result(r, f"{x} {op} {y}", e.span)
        if op == "/":
            if y == 0:
                return self.err("integer division by zero", e.span, value_dependent=True)
            q = abs(x) // abs(y)
            return self.int_result(q if (x >= 0) == (y >= 0) else -q, f"{x} / {y}", e.span)
        result = {"<": x < y, "<=": x <= y, ">": x > y, ">=": x >= y, "==": x == y,
                  "!=": x != y}[op]
        return Value(BOOL, (self.b.const(result, "b", e.span),))

    def int_result(self, r: int, what: str, span: Span) -> Value:
        if not int_fits(r):
            return self.err(f"integer overflow: {what} is outside the 64-bit range of "
                            "compile-time ints", span, value_dependent=True)
        return int_value(r)

    # ---- calls and constructors ------------------------------------------------------------
    def call(self, e: S.Call, args: list[Value]) -> Value:
        spans = [a.span for a in e.args]
        if e.callee in BY_NAME:
            return self.construct(BY_NAME[e.callee], args, spans, e.span)
        fn = self.c.functions.get(e.callee)
        if fn is not None:
            return self.c.call_function(fn, args, spans, e.span)
        handler = BUILTINS.get(e.callee)
        if handler is not None:
            return handler(self.c, args, spans, e.span)
        message = f"undefined function '{e.callee}'"
        if self.c.reported(message, e.callee_span):  # an unrolled loop asks again and again
            return ERR
        known = list(BUILTINS) + list(self.c.functions)
        return self.err(message, e.callee_span, *suggest(e.callee, known))

    def construct(self, t: Type, args: list[Value], spans: list[Span], span: Span) -> Value:
        b = self.b
        if t.name == "void":
            return self.err("'void' is not a value type", span)
        if not args:
            return self.err(f"'{t}(...)' needs at least one argument", span)
        if t in (FLOAT, BOOL, INT) and len(args) != 1:
            return self.err(f"'{t}(...)' takes one argument, got {len(args)}", span)
        v = args[0]
        if t == INT:
            if v.type == INT:
                return v
            if v.type in (FLOAT, BOOL) and is_constant(b, v):
                x = b.node(v.lanes[0]).value
                if not math.isfinite(x):
                    return self.err(f"int(...) of a non-finite value ({x})", span,
                                    value_dependent=True)
                if not int_fits(int(x)):
                    return self.err(f"int(...) of {x!r} is outside the 64-bit range of "
                                    "compile-time ints", span, value_dependent=True)
                return int_value(int(x))
            return self.err("int(...) needs a compile-time constant float or bool; ints exist "
                            "only at compile time", span)
        if t == FLOAT:
            if v.type == BOOL:
                one, zero = b.const(1.0, "f", span), b.const(0.0, "f", span)
                return Value(FLOAT, (b.apply("select", (v.lanes[0], one, zero), span),))
            v = as_float(b, v, spans[0])
            if v.type != FLOAT:
                return self.err(f"cannot convert {v.type} to float; pick a component, e.g. v.x",
                                span)
            return v
        if t == BOOL:
            if v.type == BOOL:
                return v
            v = as_float(b, v, spans[0])
            if v.type != FLOAT:
                return self.err(f"cannot convert {v.type} to bool", span)
            return Value(BOOL, (b.apply("ne", (v.lanes[0], b.const(0.0, "f", span)), span),))
        # vecN
        vals = [as_float(b, a, s) for a, s in zip(args, spans)]
        for a, s in zip(vals, spans):
            if not is_floaty(a.type):
                return self.err(f"cannot build a {t} from a {a.type}", s)
        if len(vals) == 1 and vals[0].type == FLOAT:
            return Value(t, vals[0].lanes * t.lanes)
        lanes = [lane for a in vals for lane in a.lanes]
        if len(vals) == 1 and len(lanes) >= t.lanes:
            return Value(t, tuple(lanes[: t.lanes]))
        if len(lanes) != t.lanes:
            return self.err(f"{t}(...) needs {t.lanes} components, got {len(lanes)}", span)
        return Value(t, tuple(lanes))

    # ---- swizzles and indexing -------------------------------------------------------------
    def member(self, v: Value, field: str, span: Span) -> Value:
        if not v.type.is_vector:
            return self.err(f"{v.type} has no member '.{field}'", span)
        idx = swizzle_indices(field, v.type.lanes)
        if isinstance(idx, str):
            return self.err(idx, span)
        return Value(vec_of(len(idx)), tuple(v.lanes[i] for i in idx))

    def index(self, v: Value, i: Value, span: Span) -> Value:
        k = self.const_index(v.type, i, span)
        return ERR if k is None else Value(FLOAT, (v.lanes[k],))

    def const_index(self, t: Type, i: Value, span: Span) -> int | None:
        if not t.is_vector:
            self.err(f"cannot index a {t}", span)
            return None
        if i.type != INT:
            self.err(f"a vector index must be a compile-time int, got {i.type}", span)
            return None
        if not 0 <= i.int_value < t.lanes:
            self.err(f"index {i.int_value} is out of range for {t}", span, value_dependent=True)
            return None
        return i.int_value
