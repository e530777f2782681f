"""The untyped syntax tree, straight from the parser. Every node carries a `Span`.

Nodes compare by identity (eq=False): trees can be thousands of levels deep and a generated
recursive __eq__/__hash__ would overflow the stack. Nothing hashes syntax nodes.
"""
from __future__ import annotations

from dataclasses import dataclass

from .diagnostics import Span

_node = dataclass(frozen=True, eq=False)


# ---- expressions -------------------------------------------------------------------------
@_node
class Num:
    value: float | int
    is_int: bool
    span: Span


@_node
class BoolLit:
    value: bool
    span: Span


@_node
class Name:
    id: str
    span: Span


@_node
class Unary:
    op: str  # "-", "+", "!"
    operand: "Expr"
    span: Span


@_node
class Binary:
    op: str  # + - * / < <= > >= == != && ||
    left: "Expr"
    right: "Expr"
    span: Span
    op_span: Span


@_node
class Ternary:
    cond: "Expr"
    then: "Expr"
    other: "Expr"
    span: Span


@_node
class Call:
    callee: str
    args: tuple["Expr", ...]
    span: Span
    callee_span: Span


@_node
class Member:
    obj: "Expr"
    field: str
    span: Span
    field_span: Span


@_node
class Index:
    obj: "Expr"
    index: "Expr"
    span: Span


Expr = Num | BoolLit | Name | Unary | Binary | Ternary | Call | Member | Index


def children(e: Expr) -> tuple[Expr, ...]:
    """Direct sub-expressions, in evaluation order."""
    match e:
        case Unary():
            return (e.operand,)
        case Binary():
            return (e.left, e.right)
        case Ternary():
            return (e.cond, e.then, e.other)
        case Call():
            return e.args
        case Member():
            return (e.obj,)
        case Index():
            return (e.obj, e.index)
    return ()


# ---- statements --------------------------------------------------------------------------
@_node
class TypeRef:
    name: str
    span: Span


@_node
class VarDecl:
    type: TypeRef
    name: str
    init: Expr | None
    is_const: bool
    span: Span
    name_span: Span


@_node
class Assign:
    target: Expr  # Name, Member (swizzle) or Index chains rooted at a Name
    op: str  # "=", "+=", "-=", "*=", "/="
    value: Expr
    span: Span


@_node
class If:
    cond: Expr
    then: "Stmt"
    other: "Stmt | None"
    span: Span


@_node
class For:
    var_type: TypeRef
    var: str
    start: Expr
    cond: Expr
    update: Assign
    body: "Stmt"
    span: Span


@_node
class Return:
    value: Expr | None
    span: Span


@_node
class Block:
    stmts: tuple["Stmt", ...]
    span: Span


Stmt = VarDecl | Assign | If | For | Return | Block


# ---- top level ---------------------------------------------------------------------------
@_node
class Param:
    type: TypeRef
    name: str
    span: Span


@_node
class Function:
    ret: TypeRef
    name: str
    params: tuple[Param, ...]
    body: Block
    span: Span
    name_span: Span


@_node
class ConstDecl:
    type: TypeRef
    name: str
    value: Expr
    span: Span
    name_span: Span


@_node
class Import:
    path: str
    span: Span


Item = Function | ConstDecl | Import


@_node
class Module:
    file: str
    items: tuple[Item, ...]
