"""typecheck: syntax modules → the typed scalar DAG of one entry function.

Guarantees: user functions are inlined at each call (recursion is an error), constant-bound
`for` loops are unrolled, `if`/`else` and early `return` are both evaluated and merged with
`select` under the branch condition, vectors are scalarized into lanes, constants are folded
and equal subexpressions share one node. Every type error is collected; at the end a single
CompileError carries all of them, sorted by position. Functions that are never called are
checked too, with placeholder inputs (int parameters get 0).

Code that is never built — the untaken side of an `if` on a compile-time constant, the body
of a loop that runs zero times, statements after a `return`, uncalled functions — is still
checked *speculatively*: on a throwaway copy of the state, reporting only the errors that do
not depend on compile-time int values (an out-of-range `v[i]` in a branch that the value of
`i` rules out is not an error).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

from . import syntax as S
from .builtins import BUILTINS
from .dag import Dag, DagBuilder, InputDecl, NodeId
from .diagnostics import CompileError, Diagnostic, Note, SourceMap, Span
from .exprs import ExprChecker, suggest, swizzle_indices
from .types import BOOL, BY_NAME, ERROR, INT, VOID, Type, vec_of
from .values import ERR, Value, as_float, int_value, is_constant, select_value

MAX_UNROLL = 10_000  # iterations of one loop
# Blocks, if/for statements and inlined calls inside each other. Statements and inlining are
# checked recursively (about 9 Python frames a level at worst), so this also keeps the
# checker far from Python's recursion limit.
MAX_NESTING = 64
# Statements run plus the lanes of every expression node checked (a vec4 node is 4; an
# inlined call counts CALL_STEPS more), over the whole program. Loops are unrolled and calls
# inlined, so a short program can ask for any amount of work (nested loops, functions that
# call the next one twice); this bounds the time and the DAG's size. A step costs about
# 17-25 us of CPU (loops_more, the largest test program, takes 100,000 steps in 1.7 s; the
# stdlib's largest, saddle, 15,000), so the limit is about 4 s. Fuzzing found 2.7 KB programs
# checking for 10 s at 300,000 steps a node, and vec4 loops for 16 s.
MAX_STEPS = 150_000
CALL_STEPS = 4
_COMPOUND = {"+=": "+", "-=": "-", "*=": "*", "/=": "/"}


@dataclass(frozen=True)
class Var:
    type: Type
    value: Value
    state: str  # "ok", "uninit" (never assigned) or "maybe" (assigned on some paths only)
    is_const: bool
    span: Span


@dataclass
class CallFrame:
    """One inlined function activation: its scopes and what it has returned so far."""

    fn: S.Function | None
    ret_type: Type
    scopes: list[dict[str, Var]]
    ret: Value | None
    ret_cond: NodeId  # bool node: "this activation has already returned"

    def snapshot(self) -> "CallFrame":
        return CallFrame(self.fn, self.ret_type, [dict(s) for s in self.scopes], self.ret,
                     self.ret_cond)


@dataclass
class Checker:
    sources: SourceMap
    b: DagBuilder = field(default_factory=DagBuilder)
    functions: dict[str, S.Function] = field(default_factory=dict)
    consts: dict[str, Var] = field(default_factory=dict)
    diagnostics: list[Diagnostic] = field(default_factory=list)
    call_stack: list[str] = field(default_factory=list)

    def __post_init__(self):
        self.exprs = ExprChecker(self)
        self._seen: set[tuple] = set()
        self.true = self.b.const(True, "b")
        self.speculative = 0  # > 0 while checking code that is never built
        self.cycles: set[frozenset] = set()
        self.nesting = 0  # blocks, if/for statements and inlined calls around the current one
        self.too_deep_reported = False
        self.steps = 0
        self.out_of_steps = False  # MAX_STEPS was reached: stop checking, one error said why
        self.expanding: list[tuple[str, Span]] = []  # loops being unrolled, calls inlined

    def step(self, n: int, span: Span) -> bool:
        """Count n steps of work. Once MAX_STEPS is passed, report it (once) and say False."""
        if self.out_of_steps:
            return False
        self.steps += n
        if self.steps <= MAX_STEPS:
            return True
        self.out_of_steps = True
        kind, where = self.expanding[0] if self.expanding else ("", span)
        what = {"loop": "unrolling this loop", "call": "inlining this call"}.get(kind, "here")
        notes = [Note("inside it, " + ("this loop" if k == "loop" else "this call"), s)
                 for k, s in self.expanding[1:4]]
        self.error(f"program too large: unrolling its loops and inlining its calls takes more "
                   f"than {MAX_STEPS:,} steps; the limit was reached {what}", where, *notes)
        return False

    # ---- diagnostics -----------------------------------------------------------------------
    def error(self, message: str, span: Span | None, *notes: Note,
              value_dependent: bool = False) -> Value:
        """Record an error. `value_dependent` errors follow from compile-time int values and
        are dropped in speculatively checked (never built) code."""
        if value_dependent and self.speculative:
            return ERR
        key = (message, span)
        if key not in self._seen:
            self._seen.add(key)
            self.diagnostics.append(Diagnostic(message, span, tuple(notes)))
        return ERR

    def reported(self, message: str, span: Span | None) -> bool:
        """Whether this error was recorded already (so its notes need not be worked out)."""
        return (message, span) in self._seen

    def check_speculatively(self, frame: CallFrame, run) -> None:
        """Type-check code that will not be built, on a throwaway copy of `frame`."""
        self.speculative += 1
        try:
            copy = frame.snapshot()
            copy.ret_cond = self.b.const(False, "b")
            run(copy)
        finally:
            self.speculative -= 1

    def resolve_type(self, ref: S.TypeRef, what: str) -> Type:
        t = BY_NAME.get(ref.name)
        if t is None or t == VOID:
            self.error(f"{what} cannot have type '{ref.name}'", ref.span)
            return ERROR
        return t

    # ---- top level ---------------------------------------------------------------------------
    def declare(self, modules: list[S.Module]) -> None:
        """Register names in source order; then evaluate consts, which may call any function."""
        where: dict[str, Span] = {}
        consts = []
        for item in (i for m in modules for i in m.items if not isinstance(i, S.Import)):
            span = item.name_span
            if item.name in where or item.name in BUILTINS or item.name in BY_NAME:
                prev = where.get(item.name)
                note = (Note("previously defined here", prev),) if prev else (
                    Note(f"'{item.name}' is a builtin"),)
                self.error(f"redefinition of '{item.name}'", span, *note)
                continue
            where[item.name] = span
            if isinstance(item, S.Function):
                self.functions[item.name] = item
            else:
                consts.append(item)
        for item in consts:
            self.declare_const(item)

    def declare_const(self, item: S.ConstDecl) -> None:
        t = self.resolve_type(item.type, f"const '{item.name}'")
        frame = CallFrame(None, VOID, [], None, self.true)
        v = self.convert(self.exprs.eval(item.value, frame), t, item.value.span,
                         f"the value of const '{item.name}'")
        if not v.is_error and not is_constant(self.b, v):
            self.error(f"the value of const '{item.name}' is not a compile-time constant",
                       item.value.span)
            v = ERR
        self.consts[item.name] = Var(t, v, "ok", True, item.name_span)

    def convert(self, v: Value, t: Type, span: Span, what: str) -> Value:
        """Implicit conversion for assignment, arguments and returns (int → float only)."""
        if v.is_error or t == ERROR:
            return ERR
        if v.type == INT and t != INT:
            v = as_float(self.b, v, span)
        if v.type != t:
            return self.error(f"{what} has type {v.type}, expected {t}", span)
        return v

    # ---- functions -------------------------------------------------------------------------
    def bind_params(self, fn: S.Function, args: list[Value], spans: list[Span]) -> dict | None:
        scope: dict[str, Var] = {}
        for i, (p, a, s) in enumerate(zip(fn.params, args, spans), 1):
            t = self.resolve_type(p.type, f"parameter '{p.name}'")
            v = self.convert(a, t, s, f"argument {i} of '{fn.name}'")
            if v.is_error and not a.is_error and t != ERROR:
                self.diagnostics[-1] = replace(self.diagnostics[-1], notes=(
                    Note(f"parameter '{p.name}' declared here", p.span),))
            if p.name in scope:
                self.error(f"duplicate parameter '{p.name}'", p.span)
            scope[p.name] = Var(t, v, "ok", False, p.span)
        return scope

    def call_function(self, fn: S.Function, args: list[Value], spans: list[Span],
                      span: Span) -> Value:
        if fn.name in self.call_stack:
            cycle = self.call_stack[self.call_stack.index(fn.name):]
            if frozenset(cycle) in self.cycles:
                return ERR
            self.cycles.add(frozenset(cycle))
            chain = " -> ".join(cycle + [fn.name])
            return self.error(f"recursive call to '{fn.name}' ({chain}): functions are "
                              "inlined, so recursion is not supported", span,
                              Note(f"'{fn.name}' is defined here", fn.name_span))
        if not self.step(CALL_STEPS, span):
            return ERR
        if self.nesting >= MAX_NESTING:
            return self.too_deep(span)
        if len(args) != len(fn.params):
            return self.error(f"'{fn.name}' takes {len(fn.params)} argument"
                              f"{'' if len(fn.params) == 1 else 's'}, got {len(args)}", span,
                              Note(f"'{fn.name}' is defined here", fn.name_span))
        if any(a.is_error for a in args):
            return ERR
        return self.inline(fn, self.bind_params(fn, args, spans), span)

    def too_deep(self, span: Span, frame: CallFrame | None = None) -> Value:
        """Report nesting past MAX_NESTING; the function (`frame`) counts as returned, so no
        follow-on "not every path returns" error."""
        if frame is not None:
            frame.ret, frame.ret_cond = ERR, self.true
        if self.too_deep_reported:  # once: every function checked on its own would repeat it
            return ERR
        self.too_deep_reported = True
        return self.error(f"nested too deeply: more than {MAX_NESTING} levels of blocks, "
                          "if/for statements and inlined function calls", span)

    def inline(self, fn: S.Function, scope: dict[str, Var], span: Span) -> Value:
        ret_type = self.resolve_type(fn.ret, f"function '{fn.name}'")
        frame = CallFrame(fn, ret_type, [scope], None, self.b.const(False, "b"))
        inlined = bool(self.call_stack)  # not a function checked on its own
        if inlined:
            self.expanding.append(("call", span))
        self.call_stack.append(fn.name)
        self.nesting += 1
        try:
            self.exec_block(fn.body, frame, new_scope=False)
        finally:
            self.nesting -= 1
            self.call_stack.pop()
            if inlined:
                self.expanding.pop()
        if ret_type == ERROR or self.out_of_steps:
            return ERR
        if frame.ret_cond != self.true:
            self.error(f"not every path through '{fn.name}' returns a value", fn.name_span)
            return ERR
        if frame.ret is None:
            return ERR
        return frame.ret

    # ---- statements --------------------------------------------------------------------------
    def exec_block(self, block: S.Block, frame: CallFrame, new_scope: bool = True) -> None:
        if new_scope:
            frame.scopes.append({})
        for i, stmt in enumerate(block.stmts):
            if frame.ret_cond == self.true:  # unreachable after a return on every path
                rest = S.Block(block.stmts[i:], stmt.span)
                self.check_speculatively(frame, lambda f: self.exec_block(rest, f))
                break
            self.exec_stmt(stmt, frame)
        if new_scope:
            frame.scopes.pop()

    def exec_stmt(self, stmt: S.Stmt, frame: CallFrame) -> None:
        if not self.step(1, stmt.span):
            return
        match stmt:
            case S.VarDecl():
                self.exec_decl(stmt, frame)
            case S.Assign():
                self.exec_assign(stmt, frame)
            case S.Return():
                self.exec_return(stmt, frame)
            case _ if self.nesting >= MAX_NESTING:
                self.too_deep(stmt.span, frame)
            case _:
                self.nesting += 1
                try:
                    match stmt:
                        case S.Block():
                            self.exec_block(stmt, frame)
                        case S.If():
                            self.exec_if(stmt, frame)
                        case S.For():
                            self.exec_for(stmt, frame)
                finally:
                    self.nesting -= 1

    def exec_decl(self, d: S.VarDecl, frame: CallFrame) -> None:
        t = self.resolve_type(d.type, f"variable '{d.name}'")
        scope = frame.scopes[-1]
        if d.name in scope:
            self.error(f"redeclaration of '{d.name}'", d.name_span,
                       Note("previously declared here", scope[d.name].span))
        if d.init is None:
            if d.is_const:
                self.error(f"const '{d.name}' needs a value", d.name_span)
            scope[d.name] = Var(t, ERR, "uninit", d.is_const, d.name_span)
            return
        v = self.convert(self.exprs.eval(d.init, frame), t, d.init.span,
                         f"the value of '{d.name}'")
        if d.is_const and not v.is_error and not is_constant(self.b, v):
            self.error(f"the value of const '{d.name}' is not a compile-time constant",
                       d.init.span)
        scope[d.name] = Var(t, v, "ok", d.is_const, d.name_span)

    def lookup(self, frame: CallFrame, name: str) -> tuple[dict[str, Var] | None, Var | None]:
        for scope in reversed(frame.scopes):
            if name in scope:
                return scope, scope[name]
        return None, self.consts.get(name)

    def read_var(self, frame: CallFrame, name: str, span: Span) -> Value:
        _, var = self.lookup(frame, name)
        if var is None:
            if name in self.functions or name in BUILTINS:
                return self.error(f"'{name}' is a function; call it with {name}(...)", span)
            message = f"undefined name '{name}'"
            if self.reported(message, span):  # an unrolled loop asks again and again
                return ERR
            known = [n for s in frame.scopes for n in s] + list(self.consts)
            return self.error(message, span, *suggest(name, known))
        if var.state == "uninit":
            return self.error(f"'{name}' is used before it is assigned", span,
                              Note("declared here", var.span))
        if var.state == "maybe":
            return self.error(f"'{name}' may be used before it is assigned: it is assigned on "
                              "only some paths", span, Note("declared here", var.span))
        return var.value

    def lvalue_path(self, target: S.Expr) -> tuple[str, S.Expr, list] | None:
        """Root name of an assignment target and its chain of swizzles/indices."""
        chain: list = []
        while not isinstance(target, S.Name):
            match target:
                case S.Member() | S.Index():
                    chain.append(target)
                    target = target.obj
                case _:
                    self.error("this cannot be assigned to", target.span)
                    return None
        return target.id, target, list(reversed(chain))

    def exec_assign(self, a: S.Assign, frame: CallFrame) -> None:
        path = self.lvalue_path(a.target)
        if path is None:
            return
        name, root, chain = path
        scope, var = self.lookup(frame, name)
        if var is None:
            self.read_var(frame, name, root.span)
            return
        if var.is_const or scope is None:
            self.error(f"cannot assign to const '{name}'", root.span,
                       Note("declared here", var.span))
            return
        if var.state == "ok" and var.value.is_error:
            self.exprs.eval(a.value, frame)  # report its errors; the target is already poisoned
            return
        # Resolve the lanes the target names.
        lanes = list(range(max(var.type.lanes, 1)))
        t = var.type
        for link in chain:
            if not t.is_vector:
                self.error(f"cannot assign to a component of {t}", link.span)
                return
            if isinstance(link, S.Member):
                idx = swizzle_indices(link.field, len(lanes))
                if isinstance(idx, str) or len(set(idx)) != len(idx):
                    self.error(idx if isinstance(idx, str) else
                               f"swizzle '.{link.field}' repeats a component, so it cannot be "
                               "assigned to", link.field_span)
                    return
            else:
                k = self.exprs.const_index(t, self.exprs.eval(link.index, frame), link.index.span)
                if k is None:
                    return
                idx = [k]
            lanes = [lanes[i] for i in idx]
            t = vec_of(len(lanes))
        value = self.exprs.eval(a.value, frame)
        target = name + "".join(f".{l.field}" if isinstance(l, S.Member) else "[...]" for l in chain)
        if a.op != "=" or chain:
            if var.state != "ok":
                self.read_var(frame, name, root.span)
                scope[name] = replace(var, value=ERR, state="ok")  # report it once
                return
        if a.op != "=":
            current = var.value if not chain else Value(t, tuple(var.value.lanes[i] for i in lanes))
            value = self.exprs.binary(S.Binary(_COMPOUND[a.op], a.target, a.value, a.span,
                                               a.span), current, value)
        value = self.convert(value, t, a.value.span, f"the value assigned to '{target}'")
        if value.is_error:
            return
        if not chain:
            scope[name] = replace(var, value=value, state="ok")
            return
        new = list(var.value.lanes)
        for i, lane in zip(lanes, value.lanes):
            new[i] = lane
        scope[name] = replace(var, value=Value(var.type, tuple(new)))

    def exec_if(self, s: S.If, frame: CallFrame) -> None:
        cond = self.exprs.eval(s.cond, frame)
        if cond.is_error:
            return
        if cond.type != BOOL:
            self.error(f"the condition of 'if' must be bool, got {cond.type}", s.cond.span)
            return
        c = cond.lanes[0]
        if self.b.is_const(c):
            taken, dead = (s.then, s.other) if self.b.node(c).value else (s.other, s.then)
            if dead is not None:
                self.check_speculatively(frame, lambda f: self.exec_scoped(dead, f))
            if taken is not None:
                self.exec_scoped(taken, frame)
            return
        then = frame.snapshot()
        self.exec_scoped(s.then, then)
        other = frame.snapshot()
        if s.other is not None:
            self.exec_scoped(s.other, other)
        self.merge(frame, c, then, other, s.span)

    def exec_scoped(self, stmt: S.Stmt, frame: CallFrame) -> None:
        frame.scopes.append({})
        self.exec_stmt(stmt, frame)
        frame.scopes.pop()

    def merge(self, frame: CallFrame, c: NodeId, then: CallFrame, other: CallFrame, span: Span) -> None:
        b = self.b
        for depth, scope in enumerate(frame.scopes):
            for name in scope:
                v1, v2 = then.scopes[depth][name], other.scopes[depth][name]
                if v1 == v2:
                    scope[name] = v1
                elif then.ret_cond == self.true:
                    scope[name] = v2
                elif other.ret_cond == self.true:
                    scope[name] = v1
                elif v1.state != "ok" or v2.state != "ok":
                    both_unset = v1.state == "uninit" and v2.state == "uninit"
                    keep = v1 if v1.state == "ok" else v2
                    scope[name] = replace(keep, state="uninit" if both_unset else "maybe")
                elif v1.type == INT:
                    self.error(f"int variable '{name}' changes under a runtime condition; ints "
                               "exist only at compile time", span)
                    scope[name] = replace(v1, value=ERR)
                elif v1.value.is_error or v2.value.is_error:
                    scope[name] = replace(v1, value=ERR)
                else:
                    scope[name] = replace(v1, value=select_value(b, c, v1.value, v2.value, span))
        if then.ret is None or other.ret is None:
            frame.ret = then.ret if other.ret is None else other.ret
        elif then.ret.is_error or other.ret.is_error:
            frame.ret = ERR
        else:
            frame.ret = select_value(b, c, then.ret, other.ret, span)
        frame.ret_cond = b.apply("select", (c, then.ret_cond, other.ret_cond), span)

    def exec_for(self, s: S.For, frame: CallFrame) -> None:
        t = self.resolve_type(s.var_type, f"loop variable '{s.var}'")
        start = self.convert(self.exprs.eval(s.start, frame), t, s.start.span,
                             f"the start value of '{s.var}'")
        if start.is_error:
            return
        if not is_constant(self.b, start):
            self.error("the start value of a loop must be a compile-time constant (loops are "
                       "unrolled)", s.start.span)
            return
        frame.scopes.append({s.var: Var(t, start, "ok", False, s.var_type.span)})
        self.expanding.append(("loop", s.span))
        try:
            self.unroll(s, frame)
        finally:
            self.expanding.pop()
            frame.scopes.pop()

    def unroll(self, s: S.For, frame: CallFrame) -> None:
        for count in range(MAX_UNROLL + 1):
            if self.out_of_steps:
                break
            cond = self.exprs.eval(s.cond, frame)
            if cond.is_error:
                break
            if cond.type != BOOL:
                self.error(f"the condition of 'for' must be bool, got {cond.type}", s.cond.span)
                break
            if not self.b.is_const(cond.lanes[0]):
                self.error("the condition of a for loop must be a compile-time constant: loops "
                           "are unrolled, so their bounds must be known", s.cond.span)
                break
            if not self.b.node(cond.lanes[0]).value:
                if count == 0:  # a zero-trip loop: its body is still checked
                    self.check_speculatively(frame, lambda f: self.exec_scoped(s.body, f))
                break
            if count == MAX_UNROLL:
                self.error(f"loop runs more than {MAX_UNROLL} iterations (loops are unrolled)",
                           s.span, value_dependent=True)
                break
            self.exec_scoped(s.body, frame)
            if frame.ret_cond == self.true:
                break
            self.exec_assign(s.update, frame)

    def exec_return(self, r: S.Return, frame: CallFrame) -> None:
        if frame.fn is None:
            return
        if r.value is None:
            self.error(f"'{frame.fn.name}' must return a {frame.ret_type}", r.span)
            v = ERR
        else:
            v = self.convert(self.exprs.eval(r.value, frame), frame.ret_type, r.value.span,
                             f"the value returned from '{frame.fn.name}'")
        if frame.ret is None or v.is_error or frame.ret.is_error:
            frame.ret = v if frame.ret is None or v.is_error else frame.ret
        else:
            frame.ret = select_value(self.b, frame.ret_cond, frame.ret, v, r.span)
        frame.ret_cond = self.true

    # ---- whole program ---------------------------------------------------------------------
    def placeholders(self, fn: S.Function, prefix: str) -> tuple[list[Value], list[InputDecl]]:
        values, decls = [], []
        for p in fn.params:
            t = self.resolve_type(p.type, f"parameter '{p.name}'")
            if t in (ERROR, INT):
                values.append(ERR if t != INT else int_value(0))
                continue
            kind = "b" if t == BOOL else "f"
            lanes = tuple(self.b.input(prefix + p.name, i, kind, p.span) for i in range(t.lanes))
            values.append(Value(t, lanes))
            decls.append(InputDecl(p.name, t, lanes, p.span))
        return values, decls


def build_dag(modules: list[S.Module], entry: str | None, sources: SourceMap) -> Dag | None:
    """Type-check every module and build the DAG of `entry`. Raises CompileError.

    With entry=None the modules are only checked (a library has no entry) and None returned.
    """
    ck = Checker(sources)
    ck.declare(modules)
    for fn in ck.functions.values():
        if ck.out_of_steps:
            break
        if fn.name != entry:
            values, _ = ck.placeholders(fn, f"#{fn.name}.")
            call = lambda f, fn=fn, values=values: ck.call_function(  # noqa: E731
                fn, values, [p.span for p in fn.params], fn.name_span)
            if any(p.type.name == "int" for p in fn.params):
                ck.check_speculatively(CallFrame(None, VOID, [], None, ck.true), call)
            else:
                call(None)
    fn = ck.functions.get(entry) if entry is not None else None
    decls: list[InputDecl] = []
    out = ERR
    if entry is not None and fn is None:
        names = ", ".join(sorted(ck.functions)) or "none"
        first = modules[-1].file if modules else "<input>"
        ck.error(f"no entry function '{entry}'", Span(first, 1, 1, 1, 2),
                 Note(f"functions defined: {names}"), *suggest(entry, ck.functions))
    elif fn is not None and not ck.out_of_steps:
        for p in fn.params:
            if p.type.name == "int":
                ck.error(f"entry parameter '{p.name}' cannot be int: ints exist only at "
                         "compile time", p.span)
        values, decls = ck.placeholders(fn, "")
        out = ck.call_function(fn, values, [p.span for p in fn.params], fn.name_span)
        if not out.is_error and out.type == INT:
            ck.error(f"entry function '{entry}' cannot return int", fn.ret.span)
    if ck.diagnostics:
        diags = sorted(ck.diagnostics, key=lambda d: (d.span is None, d.span and
                       (d.span.file, d.span.line, d.span.col)))
        raise CompileError(diags, sources)
    if fn is None:
        return None
    return ck.b.finish(decls, out.lanes, out.type, entry, sources)
