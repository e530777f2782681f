"""fold: constant folding and safe algebraic simplification while nodes are built.

Assumes: argument ids already exist in the builder. Guarantees: the returned node (or None,
meaning "build the op as asked") has the same value as the op for every input, including
NaN and infinities. So x*0 is never folded to 0 and x+0 is kept (-0 + 0 is +0); only
identities that hold for every double are used (x*1, x/1, select with a constant or
repeated operand, the and/or identities on bools). Constants are folded with the
interpreter's own numpy meaning, so folding cannot change a result.
"""
from __future__ import annotations

import numpy as np

from ..diagnostics import Span
from ..ops import OPS


def fold(builder, opname: str, args: tuple[str, ...], span: Span | None) -> str | None:
    nodes = [builder.node(a) for a in args]
    row = OPS[opname]
    if all(n.op == "const" for n in nodes):
        with np.errstate(all="ignore"):
            value = row.fn(*(np.float64(n.value) for n in nodes))
        kind = nodes[1].kind if row.result == "T" else row.result
        return builder.const(float(value), kind, span)
    if opname == "select":
        cond, a, b = nodes
        if cond.op == "const":
            return args[1] if cond.value != 0 else args[2]
        if args[1] == args[2]:
            return args[1]
        if a.kind == "b" and a.op == "const" and b.op == "const":
            if a.value == 1.0 and b.value == 0.0:
                return args[0]
    if opname == "mul":
        for mine, other in ((0, 1), (1, 0)):
            if nodes[mine].op == "const" and nodes[mine].value == 1.0:
                return args[other]
    if opname == "div" and nodes[1].op == "const" and nodes[1].value == 1.0:
        return args[0]
    if opname in ("and", "or"):
        identity = 1.0 if opname == "and" else 0.0
        for mine, other in ((0, 1), (1, 0)):
            if nodes[mine].op == "const":
                return args[other] if nodes[mine].value == identity else args[mine]
        if args[0] == args[1]:
            return args[0]
    if opname == "not" and nodes[0].op == "not":
        return nodes[0].args[0]
    return None
