"""What the REPL does with each entry: declarations, definitions, expressions and the
`:commands`. Each handler prints its result; errors propagate to the loop, which reports
them and carries on."""
from __future__ import annotations

import difflib
import shlex

import numpy as np

from shd_backend_c.api import source
from shd_lang.binding import Binding
from shd_lang.diagnostics import InputError
from shd_lang.interp import evaluate
from shd_lang.ops import OPS
from shd_lang.rules import registry
from shd_lang.variant import Choice, variant

from ..dag_listing import dag_lines

from . import compare
from .pixel import pixel
from .plot import plot
from .reader import FUNC_HEAD
from .session import DECLARATION, Expression, ReplError, Session, inputs_of

HELP = [
    ("x ~ 0.3 ± 0.25", "declare a random input (Gaussian; '+-' works too); vectors: "
     "p ~ vec2(0.1, 0.2) ± 0.05 or ± vec2(0.05, 0.1)"),
    ("k = 2.0", "declare a fixed input (sigma 0)"),
    ("float f(float x) { return x * x; }", "define a function (several lines are fine; "
     "typing a name again replaces it)"),
    ("fract(x * 3.0)", "an expression of the inputs: its smoothed mean and std under every "
     "rule, the ground truth and each rule's error"),
    (":rule gaussian", "the rule for the 'current' row, :smoothed and :c (also mc:16, "
     "gaussian:rho=affine)"),
    (":rule pow=exact", "per op: every 'pow' node uses 'exact' ('reset' clears, no argument "
     "shows)"),
    (":show chosen", "show only the chosen rules' row beside the truth (':show all': every "
     "rule, the default)"),
    (":rules fract", "list the ops and their rules (or one op's)"),
    (":inputs", "list the declared inputs"),
    (":functions", "list the typed and loaded functions"),
    (":forget x", "remove an input or a typed function"),
    (":load examples/rings.shd", "load a file's functions (then call them in expressions)"),
    (":dag", "the typed DAG of the last expression"),
    (":smoothed", "the smoothed DAG of the last expression under the current rules"),
    (":c", "the C code emitted for the smoothed last expression"),
    (":plot x -1 2 out.png", "plot the last expression against its smoothed versions as x's "
     "mean sweeps [-1, 2] (a PNG, like the paper's Figure 3)"),
    (":pixel examples/checkerboard.shd 240 160 scene=plane parallax=ripples t=0",
     "evaluate a shader at a pixel of a scene: every rule against the ground truth "
     "(sigma 0.5 px)"),
    (":truth 100000", "samples in each of the ground truth's two estimates when several lanes "
     "are random"),
    (":help", "this list"),
    (":quit", "leave (so does end of input, Ctrl-D)"),
]


def help_text() -> str:
    width = max(len(e) for e, _ in HELP if len(e) < 40)
    lines = ["Type declarations, functions and expressions in shd; commands start with ':'."]
    for example, what in HELP:
        if len(example) > width:
            lines += [f"  {example}", f"  {'':<{width}}  {what}"]
        else:
            lines.append(f"  {example:<{width}}  {what}")
    return "\n".join(lines)


def handle(session: Session, text: str, out) -> bool:
    """Run one entry; returns False when the REPL should stop."""
    stripped = text.strip()
    if stripped.startswith(":"):
        return command(session, stripped[1:], out)
    file = session.next_file()
    if FUNC_HEAD.match(stripped) or stripped.startswith("import "):
        names = session.define(text, file)
        print(f"defined {', '.join(names)}", file=out)
    elif DECLARATION.match(stripped) and not stripped.startswith(("(", "-")):
        inp = session.declare(stripped, file)
        print(inp.describe(), file=out)
    else:
        evaluate_expression(session, text, file, out)
    return True


def evaluate_expression(session: Session, text: str, file: str, out) -> None:
    dag = session.compile_expression(text, file)
    session.last = Expression(text, file, dag)
    means, sigmas = inputs_of(dag, session)
    if not sigmas:
        value = evaluate(dag, means, 1)[:, 0]
        print(f"{dag.out_type} {compare.vec(value)}  (no random input: nothing to smooth; declare "
              "one with x ~ MEAN ± SIGMA)", file=out)
        return
    print(f"{dag.out_type}, smoothed over {_randoms(session, dag)}", file=out)
    print(compare.report(session, dag, means, sigmas), file=out)


def _randoms(session: Session, dag) -> str:
    return ", ".join(session.inputs[d.name].describe() for d in dag.inputs
                     if session.inputs[d.name].random)


def command(session: Session, text: str, out) -> bool:
    try:
        words = shlex.split(text)
    except ValueError as exc:
        raise ReplError(f"cannot split the command: {exc}") from None
    if not words:
        raise ReplError("a command name is missing after ':' (try :help)")
    name, args = words[0], words[1:]
    if name in ("q", "quit", "exit"):
        return False
    fn = COMMANDS.get(name)
    if fn is None:
        close = difflib.get_close_matches(name, list(COMMANDS), n=1)
        hint = f"; did you mean ':{close[0]}'?" if close else "; :help lists the commands"
        raise ReplError(f"unknown command ':{name}'{hint}")
    fn(session, args, out)
    return True


def _need_last(session: Session):
    if session.last is None:
        raise ReplError("no expression yet: type one first, e.g. fract(x * 3.0)")
    return session.last


def cmd_help(session, args, out):
    print(help_text(), file=out)


def cmd_rule(session, args, out):
    print(session.set_rule(args), file=out)


def cmd_show(session, args, out):
    if args not in (["all"], ["chosen"]):
        raise ReplError("usage: :show all | :show chosen")
    session.show_all = args == ["all"]
    print("tables show " + ("every rule" if session.show_all else "the chosen rules only"),
          file=out)


def cmd_rules(session, args, out):
    ops = args or sorted(op for op in OPS if registry.rules_for(op))
    for op in ops:
        if op not in OPS:
            raise ReplError(f"unknown op '{op}'")
        print(f"{op:<12} {', '.join(registry.rules_for(op)) or '(none: always exact)'}", file=out)


def cmd_inputs(session, args, out):
    if not session.inputs:
        print("no inputs yet (declare one: x ~ 0.3 ± 0.25)", file=out)
    for inp in session.inputs.values():
        print(inp.describe(), file=out)


def cmd_functions(session, args, out):
    fns = session.functions()
    if not fns:
        print("no functions yet (type one, or :load FILE.shd)", file=out)
    for f in fns:
        params = ", ".join(f"{p.type.name} {p.name}" for p in f.params)
        print(f"{f.ret.name} {f.name}({params})    {f.name_span}", file=out)


def cmd_forget(session, args, out):
    if len(args) != 1:
        raise ReplError("usage: :forget NAME")
    print(session.forget(args[0]), file=out)


def cmd_load(session, args, out):
    if len(args) != 1:
        raise ReplError("usage: :load FILE.shd")
    names = session.load(args[0])
    print(f"loaded {args[0]}: {', '.join(names) or 'no functions'}", file=out)


def cmd_dag(session, args, out):
    last = _need_last(session)
    print("\n".join(dag_lines(last.dag, f"{last.text.strip()}")), file=out)


def _smoothed(session):
    """The last expression and its variant under the session's rules."""
    last = _need_last(session)
    means, sigmas = inputs_of(last.dag, session)
    if not sigmas:
        raise ReplError("no random input in the last expression: nothing is smoothed")
    v = variant(last.dag, Binding.of_inputs(last.dag, sigmas),
                Choice.smooth(session.schedule(last.dag)), variance=True,
                sample_points={k: np.asarray(x, float).reshape(-1, 1) for k, x in means.items()})
    return last, v


def cmd_smoothed(session, args, out):
    last, v = _smoothed(session)
    print("\n".join(dag_lines(v.dag, f"{last.text.strip()}, {session.describe_rules()}")),
          file=out)


def cmd_c(session, args, out):
    _, v = _smoothed(session)
    print(source(v).rstrip(), file=out)


def cmd_truth(session, args, out):
    if len(args) != 1 or not args[0].isdigit() or int(args[0]) < 100:
        raise ReplError("usage: :truth N, with N >= 100 samples")
    session.truth_samples = int(args[0])
    print(f"ground truth: 2 x {session.truth_samples} pattern samples when several lanes are "
          "random", file=out)


def cmd_plot(session, args, out):
    if len(args) != 4:
        raise ReplError("usage: :plot INPUT LO HI OUT.png, e.g. :plot x -1 2 fract.png")
    name, lo, hi, path = args
    try:
        lo_v, hi_v = float(lo), float(hi)
    except ValueError:
        raise ReplError(f"LO and HI must be numbers, got '{lo}' and '{hi}'") from None
    if not (np.isfinite(lo_v) and np.isfinite(hi_v) and lo_v < hi_v):
        raise ReplError("the range needs finite LO < HI")
    print(plot(session, _need_last(session), name, lo_v, hi_v, path), file=out)


def cmd_pixel(session, args, out):
    print(pixel(session, args), file=out)


COMMANDS = {"help": cmd_help, "h": cmd_help, "rule": cmd_rule, "rules": cmd_rules, "show": cmd_show,
            "inputs": cmd_inputs, "functions": cmd_functions, "forget": cmd_forget,
            "load": cmd_load, "dag": cmd_dag, "smoothed": cmd_smoothed, "c": cmd_c,
            "truth": cmd_truth, "plot": cmd_plot, "pixel": cmd_pixel}

__all__ = ["handle", "help_text", "InputError"]
