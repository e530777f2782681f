"""The REPL's state: declared inputs, defined and loaded functions, the chosen rules.

Every typed entry is compiled as its own source file named `<input-N>`, so an error points
at the line and column *within what was typed*. An expression is wrapped in a function whose
parameters are the declared inputs; its return type is found by compiling it as a float first
and, if the checker reports another type, once more with that type.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from shd_lang import syntax as S
from shd_lang.builtins import BUILTINS
from shd_lang.dag import Dag
from shd_lang.diagnostics import (CompileError, Diagnostic, InternalError, SourceMap,
                                  Span)
from shd_lang.interp import evaluate
from shd_lang.loader import load_program, read_source
from shd_lang.ops import OPS
from shd_lang.rules import registry
from shd_lang.rules.schedule import ChoiceError, RuleChoice, Schedule
from shd_lang.typecheck import build_dag
from shd_lang.types import BOOL, BY_NAME, Type

ENTRY = "__repl"
MC_SHOWN = "mc:32"  # the comparison table's Monte-Carlo row: a group of 32 samples
_RETURNED = re.compile(rf"the value returned from '{ENTRY}' has type (\w+), expected float")
DECLARATION = re.compile(r"^\s*([A-Za-z_]\w*)\s*(~|=(?!=))\s*(.*?)\s*$", re.S)
_PLUS_MINUS = re.compile(r"±|\+-|\+/-")


class ReplError(Exception):
    """A mistake in a REPL command (not in shd source): printed as `error: ...`."""


@dataclass(frozen=True)
class Input:
    name: str
    type: Type
    mean: tuple[float, ...]
    sigma: tuple[float, ...]

    @property
    def random(self) -> bool:
        return any(s > 0 for s in self.sigma)

    def describe(self) -> str:
        def vec(v):
            return fmt(v[0]) if len(v) == 1 else f"{self.type}({', '.join(map(fmt, v))})"
        sigma = "" if not self.random else f" ± {vec(self.sigma) if len(set(self.sigma)) > 1 else fmt(self.sigma[0])}"
        return f"{self.type} {self.name} ~ {vec(self.mean)}{sigma}"


@dataclass
class Expression:
    """The last expression typed: its text, file name and typed DAG."""

    text: str
    file: str
    dag: Dag


def fmt(x: float) -> str:
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return f"{x:.6g}"


@dataclass
class Session:
    inputs: dict[str, Input] = field(default_factory=dict)
    # typed definitions and loaded files' modules, by file name
    defined: dict[str, S.Module] = field(default_factory=dict)
    loaded: dict[str, list[S.Module]] = field(default_factory=dict)
    sources: SourceMap = field(default_factory=SourceMap)
    default: RuleChoice = RuleChoice("gaussian")
    per_op: dict[str, RuleChoice] = field(default_factory=dict)
    truth_samples: int = 200_000
    show_all: bool = True  # every rule's row, or only the chosen rules' row
    last: Expression | None = None
    count: int = 0

    # ---- names of typed entries ------------------------------------------------------------
    def next_file(self) -> str:
        self.count += 1
        return f"<input-{self.count}>"

    def modules(self) -> list[S.Module]:
        seen, out = set(), []
        for mods in self.loaded.values():
            for m in mods:
                if m.file not in seen:
                    seen.add(m.file)
                    out.append(m)
        return out + list(self.defined.values())

    # ---- functions ---------------------------------------------------------------------------
    def define(self, text: str, file: str) -> list[str]:
        """Add the functions (and consts) of one typed definition; returns their names. A
        name typed again replaces its earlier definition."""
        modules, _ = load_program(text, file, self.sources)
        mine = [m for m in modules if m.file == file][0]
        names = [i.name for i in mine.items if not isinstance(i, S.Import)]
        if not names:
            raise ReplError("nothing defined: expected a function like "
                            "'float f(float x) { return x * x; }'")
        before = (dict(self.defined), dict(self.loaded))
        self.defined = {f: replace(m, items=tuple(i for i in m.items if getattr(i, "name", None)
                                                  not in names))
                        for f, m in self.defined.items()}
        self.defined[file] = mine
        extra = [m for m in modules if m.file != file]
        if extra:
            self.loaded[file] = extra
        try:
            build_dag(self.modules(), None, self.sources)
        except CompileError:
            self.defined, self.loaded = before
            raise
        return names

    def load(self, path: str) -> list[str]:
        p = Path(path).expanduser()
        text = read_source(p)  # located messages for a missing file, a directory, binary
        modules, _ = load_program(text, str(p), self.sources)
        before = self.loaded.get(str(p))
        self.loaded[str(p)] = modules
        try:
            build_dag(self.modules(), None, self.sources)
        except CompileError:
            if before is None:
                self.loaded.pop(str(p))
            else:
                self.loaded[str(p)] = before
            raise
        return [i.name for m in modules if m.file == str(p) for i in m.items
                if isinstance(i, S.Function)]

    def functions(self) -> list[S.Function]:
        return [i for m in self.modules() for i in m.items if isinstance(i, S.Function)]

    def forget(self, name: str) -> str:
        if name in self.inputs:
            del self.inputs[name]
            return f"forgot input {name}"
        for f, m in self.defined.items():
            if any(getattr(i, "name", None) == name for i in m.items):
                self.defined[f] = replace(m, items=tuple(i for i in m.items
                                                         if getattr(i, "name", None) != name))
                try:
                    build_dag(self.modules(), None, self.sources)
                except CompileError as exc:
                    self.defined[f] = m
                    users = sorted({d.span.file for d in exc.diagnostics if d.span})
                    raise ReplError(f"'{name}' is still used (by {', '.join(users)}); forget "
                                    "those first") from None
                return f"forgot {name}"
        raise ReplError(f"no input or typed function named '{name}'")

    # ---- expressions -------------------------------------------------------------------------
    def compile_expression(self, text: str, file: str, params: list[Input] | None = None) -> Dag:
        """The typed DAG of `ENTRY(inputs...) { return text; }`, errors located in `text`."""
        if params is None:  # the declared inputs the expression uses
            dag = self.compile_expression(text, file, list(self.inputs.values()))
            used = _used_inputs(dag)
            if len(used) == len(dag.inputs):
                return dag
            params = [p for p in self.inputs.values() if p.name in used]
        head = ", ".join(f"{p.type} {p.name}" for p in params)
        ret = "float"
        for _ in range(2):
            wrapped = f"{ret} {ENTRY}({head}) {{ return\n{text}\n; }}\n"
            try:
                modules, _ = load_program(wrapped, file, self.sources)
                dag = build_dag(self.modules() + [m for m in modules if m.file == file], ENTRY,
                                self.sources)
                self.sources.add(file, text)
                return dag
            except CompileError as exc:
                found = [m for d in exc.diagnostics if (m := _RETURNED.fullmatch(d.message))]
                if ret == "float" and len(exc.diagnostics) == 1 and found:
                    ret = found[0].group(1)
                    continue
                self.sources.add(file, text)
                raise CompileError([_unwrap(d, file, text) for d in exc.diagnostics],
                                   self.sources) from None
        raise InternalError("the expression's type was not settled in two tries")

    def constant(self, text: str, file: str) -> tuple[Type, tuple[float, ...]]:
        """Value of a constant expression (a declaration's mean or sigma)."""
        dag = self.compile_expression(text, file, params=[])
        if dag.inputs:
            raise ReplError(f"'{text}' is not a constant")
        return dag.out_type, tuple(float(v) for v in evaluate(dag, {}, 1)[:, 0])

    # ---- declarations ------------------------------------------------------------------------
    def declare(self, text: str, file: str) -> Input:
        m = DECLARATION.match(text)
        if m is None:
            raise InternalError(f"declare() was given a line that is not a declaration: {text!r}")
        name, op, rest = m.groups()
        if not rest:
            raise ReplError(f"'{name} {op}' needs a value, e.g. {name} ~ 0.3 ± 0.25")
        parts = _PLUS_MINUS.split(rest)
        if op == "=" and len(parts) > 1:
            raise ReplError(f"'{name} = ...' declares a fixed value; use '{name} ~ MEAN ± SIGMA' "
                            "for a random one")
        if len(parts) > 2:
            raise ReplError("one '±' only: NAME ~ MEAN ± SIGMA")
        mtype, mean = self.constant(parts[0].strip(), file)
        sigma = (0.0,) * len(mean)
        if len(parts) == 2:
            stype, s = self.constant(parts[1].strip(), file)
            if len(s) == 1:
                s = s * len(mean)
            if len(s) != len(mean) or stype == BOOL:
                raise ReplError(f"the sigma of a {mtype} needs 1 or {len(mean)} numbers, got a "
                                f"{stype}")
            if any(not math.isfinite(v) or v < 0 for v in s):
                raise ReplError(f"sigma must be finite and >= 0, got {', '.join(map(fmt, s))}")
            sigma = s
        if mtype == BOOL and any(v > 0 for v in sigma):
            raise ReplError(f"'{name}' is a bool and cannot be random")
        if any(not math.isfinite(v) for v in mean):
            raise ReplError(f"the mean of '{name}' is {', '.join(map(fmt, mean))}: give a finite "
                            "number")
        _check_name(name, self)
        inp = Input(name, mtype, mean, sigma)
        self.inputs[name] = inp
        return inp

    # ---- rules -----------------------------------------------------------------------------
    def custom(self) -> bool:
        """Do the chosen rules differ from every uniform row of the comparison table?"""
        return bool(self.per_op) or str(self.default) not in registry.UNIFORM_RULES + (MC_SHOWN,)

    def marked(self) -> str:
        return "current" if self.custom() else str(self.default)

    def schedule(self, dag: Dag) -> Schedule:
        return Schedule(self.default, {nid: self.per_op[n.op] for nid, n in dag.nodes.items()
                                       if n.op in self.per_op})

    def describe_rules(self) -> str:
        ops = ", ".join(f"{op}={c}" for op, c in sorted(self.per_op.items()))
        return f"rule {self.default}" + (f"; per op: {ops}" if ops else "")

    def set_rule(self, words: list[str]) -> str:
        if not words:
            return self.describe_rules()
        if words == ["reset"]:
            self.default, self.per_op = RuleChoice("gaussian"), {}
            return self.describe_rules()
        for word in words:
            op, eq, rule = word.partition("=")
            if eq and op in OPS:
                choice = _parse_choice(rule)
                if registry.get(op, choice.name) is None:
                    raise ReplError(f"rule '{choice.name}' does not apply to '{op}' (its rules: "
                                    f"{', '.join(registry.rules_for(op))})")
                self.per_op[op] = choice
            elif eq and "=" not in rule and ":" not in op:
                raise ReplError(f"unknown op '{op}' (try ':rules' for the ops and their rules)")
            else:
                choice = _parse_choice(word)
                self.default = choice
        return self.describe_rules()


KEYWORDS = {"if", "else", "for", "return", "const", "import", "true", "false"}


def _check_name(name: str, session: Session) -> None:
    if name in BY_NAME or name in KEYWORDS:
        raise ReplError(f"'{name}' is a {'type name' if name in BY_NAME else 'keyword'}; choose "
                        "another input name")
    if name in BUILTINS or name in {f.name for f in session.functions()} or name == ENTRY:
        raise ReplError(f"'{name}' is a function name; choose another input name")


def _parse_choice(text: str) -> RuleChoice:
    try:
        choice = RuleChoice.parse(text)
        registry.check_choice(choice)
    except ChoiceError as exc:
        raise ReplError(str(exc)) from None
    return choice


def _used_inputs(dag: Dag) -> set[str]:
    """Names of the inputs the outputs depend on."""
    seen, stack, names = set(), list(dag.outputs), set()
    while stack:
        nid = stack.pop()
        if nid in seen:
            continue
        seen.add(nid)
        node = dag.nodes[nid]
        if node.op == "input":
            names.add(node.attrs[0])
        stack.extend(node.args)
    return names


def _unwrap(d: Diagnostic, file: str, text: str) -> Diagnostic:
    """Move a diagnostic from the wrapper's coordinates to those of the typed text."""
    def fix(span: Span | None) -> Span | None:
        if span is None or span.file != file:
            return span
        last = text.count("\n") + 2
        end = len(text.splitlines()[-1]) + 1 if text.strip() else 1

        def line_col(line, col):
            if line < 2:
                return 1, 1
            if line > last:
                return last - 1, end
            return line - 1, col
        l0, c0 = line_col(span.line, span.col)
        l1, c1 = line_col(span.end_line, span.end_col)
        if (l1, c1) <= (l0, c0):
            l1, c1 = l0, c0 + 1
        return Span(file, l0, c0, l1, c1)
    return replace(d, span=fix(d.span), notes=tuple(replace(n, span=fix(n.span)) for n in d.notes))


def inputs_of(dag: Dag, session: Session, means: dict | None = None):
    """(means, sigmas) for the DAG's inputs from the declarations (or given means)."""
    vals = {}
    for d in dag.inputs:
        inp = session.inputs[d.name]
        vals[d.name] = np.asarray(means[d.name] if means and d.name in means else inp.mean, float)
    sig = {d.name: session.inputs[d.name].sigma for d in dag.inputs
           if session.inputs[d.name].random}
    return vals, sig
