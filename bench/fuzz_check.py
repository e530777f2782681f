"""fuzz_check: run one fuzz input through the front end the way a user hits it, and say how it
ended: a valid program, a located error, or a failure.

The input is written into a mirror of the repository's .shd files (so its relative imports
resolve as they would beside its seed file), then:

1. `shd check FILE` through the CLI's own `main()` (output captured): exit 0 or 1 only; on 1
   every `error:` line must name FILE:LINE:COL inside a file that exists, at a line and
   column the file has, and the quoted source line must be that line.
2. If it checked and `deep` is on, what the other commands do with it: a program with `main`
   (whose DAG `shd check` built and the harness keeps) is printed as `shd dag` prints it; a shader with `shade` is
   bound to a scene (`compile_scene`, geometry and parallax picked by the input's id); then
   `lower` with one rule for every node (picked by id; DAGs up to MAX_LOWER_NODES), the
   interpreter at one point (plain and smoothed DAG) and C emission of both (no gcc). A `ShdError` here must be located too.

A failure is anything else: an exception that is not a `ShdError` (a traceback), exit code 70
or 2, an error without a place, a place outside the file, a hang (`Hang`, raised by an interval
timer after `Limits.seconds_for(input)` of CPU time, plus DEEP_SECONDS_PER_NODE per DAG node
past `shd check` and LOWER_SECONDS_PER_NODE more if the DAG is lowered), or memory (`MemoryError`, or a peak RSS above `max_rss_mb`).
Each failure gets a signature -- stage, exception type, innermost frame in our code, message
with names and numbers blanked -- so that repeated hits of one bug count once.
"""
from __future__ import annotations

import contextlib
import io
import re
import resource
import signal
import time
import traceback
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MAIN_NAME = "__fuzz__.shd"
# DAGs larger than this are evaluated and emitted but not lowered: the largest test program
# has 10,046 nodes, and a smoothing rule can make 27 nodes of one (gaussian abs), so a 90,000-
# node DAG from 30,000 nested abs() of a vec3 lowers to 2.4 million nodes -- linear, but
# beyond any per-input limit. The bench counts how many valid programs were not lowered.
MAX_LOWER_NODES = 12_000
# Lowering, then evaluating and emitting the lowered DAG, costs up to 2.05 ms of CPU per node
# of the DAG (dorn on 10,012 nested abs(), idle machine: lower 14.4 s, eval 1.5 s, emit 4.6 s;
# the other rules cost less -- exact 0.31 ms and mc 0.09 ms per node to lower): a DAG that is
# lowered gets this much more CPU time per node, about 1.5 times that.
LOWER_SECONDS_PER_NODE = 3e-3
# Every DAG that goes past `shd check` is printed, evaluated and emitted: 36 us of CPU a node
# (108,004 nodes from a vec4 loop: dag 0.91 s, eval 0.49 s, emit 2.46 s). It gets this much.
DEEP_SECONDS_PER_NODE = 1e-4
RULES = ("gaussian", "dorn", "box", "tent", "exact", "gaussian:rho=affine", "truncated", "mc:4")
SEED_DIRS = ("examples", "stdlib", "tests/programs")


@dataclass(frozen=True)
class Input:
    id: int
    source: str  # examples, stdlib, tests/programs, hypothesis, generated
    origin: str  # the seed file (relative to the repository) or the generator's name
    kind: str  # the mutation kind or the generator
    data: bytes  # the main file's bytes
    reldir: str = "."  # the main file's directory in the mirror
    # Other files next to it (path relative to reldir -> bytes; a path ending in '/' is a
    # directory), e.g. the other half of an import cycle.
    extra: tuple[tuple[str, bytes], ...] = ()


@dataclass
class Result:
    id: int
    outcome: str  # "valid", "error" or "failure"
    stage: str  # the stage that ended it (check, dag, scene, lower, eval, emit, done)
    mode: str = ""  # what a checked program was taken as: entry, scene or library
    failure: str = ""  # exception, internal, usage, unlocated, bad-location, hang, crash, memory
    signature: str = ""
    detail: str = ""
    error_shape: str = ""  # a located error's first message, names and numbers blanked
    seconds: float = 0.0  # wall time
    cpu_seconds: float = 0.0
    maxrss_kb: int = 0
    nodes: int = 0
    rule: str = ""


class Hang(BaseException):
    """Raised by the interval timer: the input ran past its time limit. A BaseException, so
    that the CLI's last line of defence (`except Exception`) does not turn it into exit 70."""


@dataclass
class Limits:
    # CPU time (a loaded machine must not turn slow inputs into hangs), plus seconds_per_mb per
    # MB of input: parsing is linear but not fast, so time must be allowed to grow with the
    # input -- linearly, which is what "bounded" means here. 30,000 nested if-blocks (571 KB)
    # took 19 s of CPU to parse on a 2.0 GHz Xeon with both cores busy (33 s/MB; lark 320-440
    # us a level at 5,000 to 40,000 levels), about 10 s/MB on an idle EPYC.
    seconds: float = 10.0
    seconds_per_mb: float = 40.0
    max_rss_mb: float = 1500.0
    deep: bool = True  # run the stages after `shd check`
    # The pool kills a worker still busy after wall_factor times its CPU limit plus grace
    # seconds: its timer did not fire (stuck outside Python) or the machine is starved.
    wall_factor: float = 6.0
    grace: float = 5.0

    def seconds_for(self, inp: Input) -> float:
        size = len(inp.data) + sum(len(d) for _, d in inp.extra)
        return self.seconds + self.seconds_per_mb * size / 1e6

    def most_seconds_for(self, inp: Input | None = None) -> float:
        """The most CPU time an input (of no size if None) can be given, whatever its DAG:
        the wall-clock watchdog's allowance. The deep stages' share is that of a lowered DAG
        of the largest size lowered, or of an unlowered one of 200,000 nodes (150,000 steps
        of vec4 lanes), whichever is more."""
        base = self.seconds if inp is None else self.seconds_for(inp)
        deep = max(deep_seconds(MAX_LOWER_NODES), deep_seconds(200_000))
        return base + (deep if self.deep else 0.0)

    def describe(self) -> str:
        """The limit in words, for --help and the summary (after the base seconds)."""
        return (f"plus {self.seconds_per_mb:g} s per MB of input, plus "
                f"{DEEP_SECONDS_PER_NODE * 1e3:g} ms per DAG node past check and "
                f"{LOWER_SECONDS_PER_NODE * 1e3:g} ms more if it is lowered")


def deep_seconds(nodes: int) -> float:
    """CPU time the stages after `shd check` get for a DAG of `nodes` nodes: linear in it,
    more if it is small enough to be lowered."""
    lowered = nodes <= MAX_LOWER_NODES
    return nodes * (DEEP_SECONDS_PER_NODE + (LOWER_SECONDS_PER_NODE if lowered else 0.0))


# ---- writing the input where its imports resolve ------------------------------------------
def make_mirror(dest: Path) -> Path:
    """Copy every .shd under SEED_DIRS into `dest`, keeping relative paths."""
    for top in SEED_DIRS:
        for p in (ROOT / top).rglob("*.shd"):
            q = dest / p.relative_to(ROOT)
            q.parent.mkdir(parents=True, exist_ok=True)
            q.write_bytes(p.read_bytes())
    return dest


@contextlib.contextmanager
def materialized(inp: Input, mirror: Path):
    """Write the input's files into the mirror; remove them (and new directories) after."""
    base = (mirror / inp.reldir).resolve()
    base.mkdir(parents=True, exist_ok=True)
    made: list[Path] = []
    try:
        for name, data in ((MAIN_NAME, inp.data), *inp.extra):
            path = base / name
            for parent in reversed(path.parents):
                if not parent.exists():
                    parent.mkdir()
                    made.append(parent)
            if name.endswith("/"):
                if not path.exists():
                    path.mkdir()
                    made.append(path)
            else:
                if not path.exists():
                    made.append(path)
                path.write_bytes(data)
        yield base / MAIN_NAME
    finally:
        for path in reversed(made):
            if path.is_dir():
                path.rmdir()
            elif path.exists():
                path.unlink()


# ---- signatures ------------------------------------------------------------------------------
_QUOTED = re.compile(r"'[^']*'|\"[^\"]*\"")
_NUMBER = re.compile(r"\b\d+(\.\d+)?(e[+-]?\d+)?\b|U\+[0-9A-F]{4}")


def shape(message: str) -> str:
    """A message with quoted text and numbers blanked: one bug, one shape."""
    text = _NUMBER.sub("N", _QUOTED.sub("'…'", message.strip().splitlines()[0] if message.strip() else ""))
    return text[:120]


def root_cause(exc: BaseException) -> BaseException:
    """The original exception: lark's VisitError wraps a callback's, `raise ... from` chains."""
    seen = set()
    while id(exc) not in seen:
        seen.add(id(exc))
        inner = getattr(exc, "orig_exc", None) or exc.__cause__
        if inner is None:
            break
        exc = inner
    return exc


def _our_frames(tb) -> list[tuple[str, str]]:
    frames = []
    for fr in traceback.extract_tb(tb):
        path = Path(fr.filename)
        try:
            rel = path.resolve().relative_to(ROOT)
        except ValueError:
            continue
        if rel.parts[0] in ("bench", "tests", ".venv"):
            continue
        frames.append((str(rel), fr.name))
    return frames


# Frames a hang is not about: the helpers every statement and expression goes through. A
# hang's signature is the innermost frame outside them -- for the type checker, the loop
# being unrolled or the call being inlined -- since where the timer happened to strike
# among the helpers is chance.
_HELPER_FILES = {"lang/dag.py", "lang/values.py", "lang/passes/fold.py", "lang/frag.py",
                 "lang/ops.py", "lang/types.py", "lang/builtins.py", "lang/diagnostics.py"}
_HELPER_FUNCTIONS = {("lang/exprs.py", f) for f in (
    "eval", "combine", "binary", "unary", "call", "construct", "member", "index",
    "const_index", "int_binary", "err")} | {("lang/typecheck.py", f) for f in (
        "exec_block", "exec_stmt", "exec_scoped", "exec_decl", "exec_assign", "exec_if",
        "exec_return", "merge", "read_var", "lookup", "convert", "error", "inline",
        "bind_params", "lvalue_path", "check_speculatively", "<lambda>", "snapshot")}


def hang_site(frames: list[tuple[str, str]]) -> tuple[str, str]:
    """Where a hang is, from our frames listed outermost first."""
    for file, fn in reversed(frames):
        if file in _HELPER_FILES or (file, fn) in _HELPER_FUNCTIONS or fn.startswith("<"):
            continue
        return file, fn
    return frames[-1] if frames else ("?", "?")


def exception_signature(stage: str, exc: BaseException) -> tuple[str, str]:
    """(signature, detail) of an exception: stage, type, innermost frame of ours, shape."""
    cause = root_cause(exc)
    frames = _our_frames(cause.__traceback__)
    if isinstance(cause, Hang):
        where = hang_site(frames)
        detail = "".join(traceback.format_exception(type(cause), cause, cause.__traceback__))
        return f"{stage}: hang in {where[0]}:{where[1]}", detail[-4000:]
    if isinstance(cause, RecursionError) and frames:
        # Every frame of a deep recursion is a candidate for the innermost: take the
        # function that repeats most, which names the recursion.
        where = Counter(frames).most_common(1)[0][0]
    else:
        where = frames[-1] if frames else ("?", "?")
    name = type(cause).__name__
    message = "" if isinstance(cause, RecursionError) else f": {shape(str(cause))}"
    sig = f"{stage}: {name} in {where[0]}:{where[1]}{message}"
    detail = "".join(traceback.format_exception(type(cause), cause, cause.__traceback__))
    return sig, detail[-4000:]


# ---- checking what the user sees ----------------------------------------------------------
_TRACEBACK = re.compile(r"^Traceback \(most recent call last\):", re.M)  # not a quoted line
_HEADER = re.compile(r"^(?P<loc>\S.*?): (?P<kind>error|warning|note): (?P<msg>.*)$")
_LOC = re.compile(r"^(?P<file>.+):(?P<line>\d+):(?P<col>\d+)$")


def source_text(path: Path) -> str | None:
    """A file's text as the compiler reads it (BOM dropped, CR and CRLF ends as LF)."""
    try:
        data = path.read_bytes()
    except OSError:
        return None
    text = data.decode("utf-8", errors="replace").removeprefix("\ufeff")
    return text.replace("\r\n", "\n").replace("\r", "\n")


def check_place(file: str, line: int, col: int, texts: dict[str, str] | None,
                shown: str | None) -> tuple[str, str] | None:
    """Why FILE:LINE:COL (and the source line shown under it) is wrong, as (what, detail),
    or None if it is right."""
    text = texts.get(file) if texts is not None else None
    if text is None:
        text = source_text(Path(file))
    if text is None:
        return "no such file", file
    lines = text.split("\n")
    if not 1 <= line <= len(lines):
        return "line outside the file", f"line {line} of {len(lines)}"
    if not 1 <= col <= len(lines[line - 1]) + 2:
        return "column outside the line", f"column {col} of {len(lines[line - 1])} characters"
    if shown is not None and shown != lines[line - 1].expandtabs(1):
        cut = shown.removeprefix("...").removesuffix("...")  # a window of a long line
        if len(cut) == len(shown) or cut not in lines[line - 1].expandtabs(1):
            return "quotes another line", f"shows {shown[:60]!r} as line {line}: {lines[line - 1][:60]!r}"
    return None


def check_cli_errors(err: str) -> tuple[str, str] | None:
    """Problems with a CLI error report: (failure kind, detail), or None if it is good."""
    lines = err.split("\n")
    errors = 0
    for i, text in enumerate(lines):
        m = _HEADER.match(text)
        if not m or m["kind"] != "error":
            continue
        errors += 1
        loc = _LOC.match(m["loc"])
        if loc is None:
            return "unlocated", text
        shown = lines[i + 1][2:] if i + 1 < len(lines) and lines[i + 1].startswith("  ") else None
        if loc["file"].startswith("<"):
            continue  # generated text (a scene driver) is not on disk
        problem = check_place(loc["file"], int(loc["line"]), int(loc["col"]), None, shown)
        if problem:
            return "bad-location", f"{problem[0]}: {m['msg']} ({problem[1]})"
    if errors == 0:
        return "unlocated", err.strip()[:500] or "exit code 1 and no message"
    return None


def check_diagnostics(exc) -> tuple[str, str] | None:
    """The same checks on a ShdError raised by a library call (it carries its sources)."""
    if not exc.diagnostics:
        return "unlocated", "ShdError without diagnostics"
    texts = exc.sources.texts if exc.sources is not None else None
    for d in exc.diagnostics:
        if d.span is None:
            return "unlocated", d.message
        if texts is not None and d.span.file in texts:
            problem = check_place(d.span.file, d.span.line, d.span.col, texts, None)
        elif d.span.file.startswith("<"):
            problem = None
        else:
            problem = check_place(d.span.file, d.span.line, d.span.col, None, None)
        if problem:
            return "bad-location", f"{problem[0]}: {d.message} ({problem[1]})"
    try:
        exc.render()
    except Exception as render_exc:  # noqa: BLE001 - rendering must not fail either
        return "exception", f"render: {type(render_exc).__name__}: {render_exc}"
    return None


def run_cli(argv: list[str]) -> tuple[int, str, str]:
    from shd_cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def _error_result(res: Result, stage: str, exc) -> Result:
    problem = check_diagnostics(exc)
    res.stage = stage
    if problem:
        res.outcome, res.failure = "failure", problem[0]
        res.signature = f"{stage}: {problem[0]}: {problem[1].split(':')[0]}"
        res.detail = problem[1]
    else:
        res.outcome = "error"
        res.error_shape = f"{stage}: {shape(exc.diagnostics[0].message)}"
    return res


def _exception_result(res: Result, stage: str, exc: BaseException) -> Result:
    res.outcome, res.stage = "failure", stage
    res.failure = "memory" if isinstance(root_cause(exc), MemoryError) else (
        "hang" if isinstance(exc, Hang) else "exception")
    res.signature, res.detail = exception_signature(stage, exc)
    return res


# ---- the stages ------------------------------------------------------------------------------
def check(inp: Input, mirror: Path, limits: Limits = Limits()) -> Result:
    """Run one input; never raises (except KeyboardInterrupt)."""
    res = Result(inp.id, "failure", "check")
    start, cpu = time.perf_counter(), time.process_time()
    previous = signal.signal(signal.SIGPROF, _on_alarm)
    signal.setitimer(signal.ITIMER_PROF, limits.seconds_for(inp))
    try:
        with materialized(inp, mirror) as path:
            _run(inp, path, limits, res)
    except Hang as exc:
        _exception_result(res, res.stage, exc)
    finally:
        signal.setitimer(signal.ITIMER_PROF, 0)
        signal.signal(signal.SIGPROF, previous)
    res.seconds = time.perf_counter() - start
    res.cpu_seconds = time.process_time() - cpu
    res.maxrss_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    if res.outcome != "failure" and res.maxrss_kb > limits.max_rss_mb * 1024:
        res.outcome, res.failure = "failure", "memory"
        res.signature = f"{res.stage}: memory above {limits.max_rss_mb:.0f} MB"
    return res


def _on_alarm(signum, frame):
    raise Hang("CPU time limit")


@contextlib.contextmanager
def keeping_results(module, name: str, kept: list):
    """Make `module.name` (a function) also append what it returns to `kept`."""
    real = getattr(module, name)

    def keep(*args, **kwargs):
        out = real(*args, **kwargs)
        kept.append(out)
        return out

    setattr(module, name, keep)
    try:
        yield
    finally:
        setattr(module, name, real)


def _run(inp: Input, path: Path, limits: Limits, res: Result) -> None:
    import shd_cli.commands
    from shd_lang.compile import check_file
    from shd_lang.diagnostics import ShdError

    kept: list = []  # what `shd check` compiled: (DAG or None, modules)
    with keeping_results(shd_cli.commands, "check_file", kept):
        code, out, err = run_cli(["check", str(path)])
    if _TRACEBACK.search(out + err) and code != 70:
        res.failure, res.signature, res.detail = "exception", "check: traceback printed", err[-2000:]
        return
    if code == 70:
        res.failure = "internal"
        try:  # the same call again, for the exception itself
            check_file(path)
        except ShdError:
            pass
        except Exception as exc:  # noqa: BLE001 - we are classifying it
            _exception_result(res, "check", exc)
            res.failure = "memory" if res.failure == "memory" else "internal"
            return
        res.signature = f"check: internal: {shape(err.split(chr(10))[0])}"
        res.detail = err[-4000:]
        return
    if code not in (0, 1):
        res.failure, res.signature, res.detail = "usage", f"check: exit code {code}", err[-2000:]
        return
    if code == 1:
        problem = check_cli_errors(err)
        if problem:
            res.failure = problem[0]
            # bad-location: what is wrong ("quotes another line"), not the message
            what = problem[1].split(":")[0] if problem[0] == "bad-location" else shape(problem[1])
            res.signature = f"check: {problem[0]}: {what}"
            res.detail = err[-4000:]
            return
        first = next(m["msg"] for t in err.split("\n") if (m := _HEADER.match(t)))
        res.outcome, res.error_shape = "error", f"check: {shape(first)}"
        return
    res.outcome, res.stage = "valid", "done"
    res.mode = "library"
    if not limits.deep:
        return
    try:
        _deep(inp, path, res, *kept[0])
    except ShdError as exc:
        _error_result(res, res.stage, exc)
    except Hang:
        raise
    except Exception as exc:  # noqa: BLE001 - a traceback is what we are looking for
        _exception_result(res, res.stage, exc)


def _deep(inp: Input, path: Path, res: Result, checked, modules) -> None:
    import numpy as np

    from shd_backend_c.api import source
    from shd_cli.dag_listing import dag_lines, signature
    from shd_lang import syntax as S
    from shd_lang.binding import Binding
    from shd_lang.interp import evaluate
    from shd_lang.scene import GEOMETRIES, PARALLAX, Scene, compile_scene
    from shd_lang.types import BOOL
    from shd_lang.variant import Choice, variant

    names = {i.name for m in modules if m.file == str(path) for i in m.items
             if isinstance(i, S.Function)}
    if checked is not None:  # it has a `main` (here or imported): `shd check` built its DAG
        res.mode, res.stage = "entry", "dag"
        dag = checked
        dag_lines(dag, f"{signature(dag)} in {path}")  # what `shd dag` prints
        means = {d.name: [0.0 if d.type == BOOL else 0.3 + 0.1 * i for i in range(d.type.lanes)]
                 for d in dag.inputs}
        sigmas = {d.name: [0.0 if d.type == BOOL else 0.25] * d.type.lanes for d in dag.inputs}
        binding = Binding.of_inputs(dag, sigmas)
    elif "shade" in names:
        res.mode, res.stage = "scene", "scene"
        scene = Scene(GEOMETRIES[inp.id % 3], PARALLAX[(inp.id // 3) % 3])
        dag, binding = compile_scene(path, scene)
        means = {"x": [120.3], "y": [80.7], "t": [0.25], "path": [float(inp.id % 2)]}
    else:
        return
    res.nodes = len(dag)
    variants = [variant(dag, binding)]
    left, _ = signal.getitimer(signal.ITIMER_PROF)
    if left > 0.0:  # the CPU limit grows with the DAG (linearly)
        signal.setitimer(signal.ITIMER_PROF, left + deep_seconds(res.nodes))
    if res.nodes <= MAX_LOWER_NODES:
        res.rule = RULES[inp.id % len(RULES)]
        res.stage = "lower"
        variants.append(variant(dag, binding, Choice.smooth(res.rule), variance=True,
                                sample_points={k: np.asarray(v, float) for k, v in means.items()}))
    res.stage = "eval"
    for v in variants:
        evaluate(v.dag, means)
    res.stage = "emit"
    for v in variants:
        source(v)
    res.stage = "done"
