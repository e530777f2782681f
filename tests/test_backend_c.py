"""The C backend against the interpreter, the build cache, and failure isolation."""
import functools
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings

from corpus import PROGRAMS, corpus_points
from faults import emit_faulty
from cunits import Library
from slices import BIG_PROGRAMS, COVER, corpus_params, plain_params
from gen import INPUTS, expressions
from helpers import compile_dag, evaluate_c
from shd_backend_c import build as buildmod
from shd_backend_c.build import BuildError, build, cache_key
from shd_backend_c.emit import emit
from shd_backend_c.measure import Job, MeasurePool
from shd_lang.compile import compile_file, compile_source
from shd_lang.interp import evaluate
from shd_lang.rules.lower import lower
from shd_lang.rules.schedule import Schedule
from shd_lang.types import BOOL

pytestmark = [pytest.mark.gcc,
              pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")]
ROOT = Path(__file__).resolve().parent.parent
GOLDEN = Path(__file__).parent / "golden"
# The documented tolerance between C and the interpreter: numpy's and libm's transcendental
# functions may differ in the last ulp and long chains amplify that a little (rtol 1e-11,
# atol 1e-12). Monte-Carlo variances are E[f^2] - E[f]^2 over samples whose normals may
# differ by an ulp, so they agree to 1e-10 of the squared scale of the values instead
# (the scale capped at 1e150, where squares would overflow).
# NaN and infinities must agree exactly.
RTOL, ATOL = 1e-11, 1e-12


def assert_agree(a, b, msg="", mc=False):
    assert np.array_equal(np.isnan(a), np.isnan(b)), f"NaN mismatch {msg}"
    finite = np.isfinite(a) & np.isfinite(b)
    assert np.array_equal(np.isinf(a), np.isinf(b)) and np.array_equal(a[np.isinf(a)], b[np.isinf(b)]), msg
    atol = ATOL
    if mc and finite.any():
        # Past 1e150 the squares overflow (those lanes are inf in both); keep the bound finite.
        scale = min(float(np.max(np.abs(b[finite]))), 1e150)
        atol = 1e-10 * (1.0 + scale * scale)
    np.testing.assert_allclose(a[finite], b[finite], rtol=RTOL, atol=atol, err_msg=msg)


BY_STEM = {p.stem: p for p in PROGRAMS}


@functools.cache
def corpus_case(stem: str, rule: str | None):
    """(DAG, inputs, n) of a corpus program, plain (rule None) or lowered under `rule`."""
    dag, inputs, n = corpus_points(BY_STEM[stem])
    if rule is not None:
        dag = lower(dag, Schedule.uniform(rule), {d.name: 0.05 for d in dag.inputs
                                                  if d.type != BOOL}).dag
    return dag, inputs, n


@functools.cache
def corpus_library(stems: tuple[str, ...], rule: str | None) -> Library:
    return Library([corpus_case(s, rule)[0] for s in stems])


def corpus_c(stem: str, rule: str | None, batch: tuple[str, ...]) -> np.ndarray:
    """The program through C: built with the rest of `batch` in one library (one gcc run for
    the default run's slice), or alone when it is not in the batch."""
    dag, inputs, n = corpus_case(stem, rule)
    if stem not in batch:
        return evaluate_c(dag, inputs, n)
    return corpus_library(batch, rule).evaluate(batch.index(stem), inputs, n)


def test_prelude_compiles_on_its_own(tmp_path):
    r = subprocess.run(["gcc", "-std=c11", "-Wall", "-Wextra", "-Werror", "-pedantic",
                        "-fsyntax-only", "-x", "c", str(ROOT / "backend_c" / "prelude.h")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("path", plain_params(PROGRAMS))
def test_corpus_plain_c_matches_interpreter(path):
    dag, inputs, n = corpus_case(path.stem, None)
    small = tuple(p.stem for p in PROGRAMS if p.stem not in BIG_PROGRAMS)
    assert_agree(corpus_c(path.stem, None, small), evaluate(dag, inputs, n), path.name)


def smoothed_agree(path, rule):
    dag, inputs, n = corpus_case(path.stem, rule)
    assert_agree(corpus_c(path.stem, rule, COVER[rule]), evaluate(dag, inputs, n),
                 f"{path.name} {rule}", mc=rule.startswith("mc"))


# Every program under every rule; the default run takes slices.COVER (every op under each rule).
@pytest.mark.parametrize("path, rule", corpus_params(PROGRAMS, every_program=False, backend="c"))
def test_smoothed_c_matches_interpreter(path, rule):
    smoothed_agree(path, rule)


POINTS = {name: np.linspace(-3.0, 3.0, 25) * (i + 1) + 0.1 * i for i, name in enumerate(INPUTS)}


@settings(max_examples=25)
@given(expressions)
def test_random_programs_c_matches_interpreter(expr):
    dag = compile_source(f"float main(float x, float y, float z) {{ return {expr[0]}; }}")
    assert_agree(evaluate_c(dag, POINTS), evaluate(dag, POINTS), expr[0])


@pytest.mark.parametrize("rule", ["gaussian", "exact", "dorn", "mc:4"])
@settings(max_examples=8)
@given(expr=expressions)
def test_random_programs_smoothed_c_matches_interpreter(rule, expr):
    dag = compile_source(f"float main(float x, float y, float z) {{ return {expr[0]}; }}")
    sm = lower(dag, Schedule.uniform(rule), {"x": 0.2, "y": 0.1})
    assert_agree(evaluate_c(sm.dag, POINTS), evaluate(sm.dag, POINTS), f"{rule}: {expr[0]}",
                 mc=rule.startswith("mc"))


def test_threads_do_not_change_results():
    dag = compile_file(ROOT / "examples" / "rings.shd")
    sm = lower(dag, Schedule.uniform("mc:8"), {"x": 0.5, "y": 0.5})
    n = 5000
    pts = {"x": np.linspace(0, 480, n), "y": np.linspace(0, 320, n), "t": np.full(n, 0.3)}
    a = evaluate_c(sm.dag, pts, threads=1)
    assert np.array_equal(a, evaluate_c(sm.dag, pts, threads=2))


def test_uniforms_are_hoisted_out_of_the_point_loop():
    dag = compile_source("float main(float x, float t) { return x * sin(t * 3.0); }")
    source, layout = emit(dag, varying=["x"])
    loop_start = source.index("for (int64_t i = 0")
    assert source.index("sin(") < loop_start and layout.uniform == (("t", 0),)
    prog = compile_dag(dag, varying=["x"])
    out = prog.run(np.array([[1.0, 2.0]]), np.array([0.5]))
    assert out[0].tolist() == evaluate(dag, {"x": [1.0, 2.0], "t": 0.5})[0].tolist()


def test_emitted_text_is_deterministic_and_ignores_whitespace_edits():
    src = "float main(float x) { return fract(x * 3.0) + sin(x); }"
    a = emit(lower(compile_source(src, "p.shd"), Schedule.uniform("gaussian"), {"x": 0.1}).dag)[0]
    b = emit(lower(compile_source(src, "p.shd"), Schedule.uniform("gaussian"), {"x": 0.1}).dag)[0]
    c = emit(lower(compile_source(src.replace(" ", "  "), "p.shd"), Schedule.uniform("gaussian"),
                   {"x": 0.1}).dag)[0]
    strip = lambda t: "\n".join(l for l in t.splitlines() if not l.startswith("#line"))  # noqa: E731
    assert a == b and strip(a) == strip(c)
    assert '#line 1 "p.shd"' in a


@pytest.mark.parametrize("name,src,rule", [
    ("plain_rings", (ROOT / "examples" / "rings.shd").read_text(), None),
    ("mc_fract", "float main(float x) { return fract(x * 4.0) * x; }", "mc:4"),
])
def test_golden_emitted_c(name, src, rule):
    dag = compile_source(src, f"{name}.shd")
    if rule:
        dag = lower(dag, Schedule.uniform(rule), {"x": 0.5}).dag
    text = emit(dag)[0]
    golden = GOLDEN / f"{name}.c"
    if os.environ.get("SHD_UPDATE_GOLDEN"):
        golden.parent.mkdir(exist_ok=True)
        golden.write_text(text)
    assert golden.exists(), "run with SHD_UPDATE_GOLDEN=1 to create the golden file"
    assert text == golden.read_text(), "emitted C changed: review, then SHD_UPDATE_GOLDEN=1"


def test_second_build_compiles_nothing(monkeypatch):
    source = emit(compile_source("float main(float x) { return x * 41.5; }"))[0]
    lib = build(source)
    monkeypatch.setenv("SHD_FORBID_COMPILE", "1")
    assert build(source) == lib
    with pytest.raises(BuildError, match="compilation forbidden"):
        build(source + "\n/* changed */\n")


def test_cache_key_covers_flags_and_source():
    source = "int x;"
    assert cache_key(source) != cache_key(source, buildmod.FLAGS + ("-g",))
    assert cache_key(source) != cache_key(source + " ")
    assert cache_key(source) == cache_key(source)


def test_parallel_builds_of_one_source(tmp_path):
    code = ("import sys; from shd_backend_c.build import build; "
            "print(build(open(sys.argv[1]).read()))")
    src = tmp_path / "prog.c"
    src.write_text(emit(compile_source("float main(float x) { return x * 7.25 + 1.0; }"))[0])
    env = dict(os.environ, SHD_CACHE_DIR=str(tmp_path / "cache"))
    procs = [subprocess.Popen([sys.executable, "-c", code, str(src)], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    outs = [p.communicate(timeout=120) for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    assert outs[0][0] == outs[1][0] and Path(outs[0][0].strip()).exists()


def test_build_error_shows_stderr_and_keeps_source():
    with pytest.raises(BuildError) as info:
        build("this is not C;\n")
    assert "error" in info.value.stderr and info.value.source_path.exists()
    assert str(info.value.source_path) in str(info.value)


def test_crash_and_hang_are_failed_measurements_and_the_next_one_works():
    dag = compile_source("float main(float x) { return sin(x) * 2.0; }")
    varying = np.linspace(0.0, 1.0, 1000)[None, :]
    with MeasurePool(timeout=20) as pool:
        results = {}
        for fault in (None, "segv", "hang", None):
            source, layout = emit_faulty(dag, kind=fault)
            job = Job(str(build(source)), layout, varying, np.zeros(0), repeats=3, want_outputs=True)
            results.setdefault(fault, []).append(pool.measure(job, timeout=3 if fault else 60))
    ok_first, ok_last = results[None]
    assert ok_first.ok and ok_last.ok and ok_last.seconds_per_point > 0
    np.testing.assert_array_equal(ok_last.outputs[0], 2.0 * np.sin(varying[0]))
    assert not results["segv"][0].ok and "SIGSEGV" in results["segv"][0].reason
    assert not results["hang"][0].ok and "timed out" in results["hang"][0].reason


def _measure_in_daemon(lib_path, layout, varying, queue):
    """Runs in a daemonic process, as a Dask worker does: MeasurePool must still start."""
    try:
        with MeasurePool(timeout=60) as pool:
            m = pool.measure(Job(lib_path, layout, varying, np.zeros(0), repeats=1,
                                 want_outputs=True))
        queue.put((m.ok, m.reason, m.outputs))
    except BaseException as exc:  # noqa: BLE001 - reported to the test
        queue.put((False, f"{type(exc).__name__}: {exc}", None))


def test_measure_pool_works_inside_a_daemonic_process():
    import multiprocessing as mp

    source, layout = emit(compile_source("float main(float x) { return x * 3.0; }"))
    varying = np.linspace(0.0, 1.0, 100)[None, :]
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    proc = ctx.Process(target=_measure_in_daemon, daemon=True,
                       args=(str(build(source)), layout, varying, queue))
    proc.start()
    try:
        ok, reason, outputs = queue.get(timeout=120)
    finally:
        proc.join(30)
    assert ok, reason
    np.testing.assert_array_equal(outputs[0], 3.0 * varying[0])
    assert proc.exitcode == 0


@pytest.mark.skipif(not Path("/proc/self/fd").exists(), reason="needs /proc")
def test_measure_worker_holds_only_its_pipes_and_is_reaped():
    source, layout = emit(compile_source("float main(float x) { return x; }"))
    leaked = os.open(os.devnull, os.O_RDONLY)
    os.set_inheritable(leaked, True)  # close_fds must still keep it out of the worker
    try:
        with MeasurePool() as pool:
            assert pool.measure(Job(str(build(source)), layout, np.zeros((1, 10)), np.zeros(0))).ok
            pid = pool._proc.pid
            fds = sorted(int(fd) for fd in os.listdir(f"/proc/{pid}/fd"))
    finally:
        os.close(leaked)
    assert fds[:3] == [0, 1, 2] and len(fds) == 5 and leaked not in fds
    assert not Path(f"/proc/{pid}").exists()  # exited and waited for: no zombie


def test_cli_backend_c_matches_interp(capsys, tmp_path):
    from shd_cli import main

    args = ["eval", str(ROOT / "examples" / "rings.shd"), "-i", "x=100:0.5", "-i", "y=20.5:0.5",
            "-i", "t=0", "--json"]
    assert main(args) == 0
    interp = capsys.readouterr().out
    assert main(args + ["--backend", "c"]) == 0
    assert capsys.readouterr().out == interp
    out = tmp_path / "r.c"
    assert main(["emit-c", str(ROOT / "examples" / "rings.shd"), "--sigma", "x=0.5",
                 "--varying", "x,y", "-o", str(out)]) == 0
    assert "SHD_EXPORT int shd_eval(" in out.read_text()


def test_a_compiler_timeout_kills_the_whole_compiler_process_group(tmp_path):
    """Killing only the gcc driver on a timeout used to leave cc1 running as an orphan."""
    import time

    from shd_backend_c.build import BuildError, _run_compiler

    pid_file = tmp_path / "child.pid"
    fake = tmp_path / "fake-cc"
    fake.write_text(f"#!/bin/sh\nsleep 60 &\necho $! > {pid_file}\nwait\n")
    fake.chmod(0o755)
    start = time.monotonic()
    with pytest.raises(BuildError, match="ran longer than 0.5 s"):
        _run_compiler([str(fake)], 0.5)
    assert time.monotonic() - start < 10
    child = int(pid_file.read_text())
    for _ in range(100):  # the child is killed; give the kernel a moment
        try:
            with open(f"/proc/{child}/stat") as fh:
                if fh.read().split()[2] == "Z":  # a zombie awaiting its (init) parent is dead
                    break
        except FileNotFoundError:
            break  # reaped
        time.sleep(0.05)
    else:
        pytest.fail(f"the compiler's child {child} outlived the timeout")


LAZY_SRC = """
float heavy(float u, float v) { return exp(sin(u) * cos(v)) + log(abs(u * v) + 1.0) * tan(v - u); }
float main(float x, float y) {
  float shared = sin(x * y);                  // used on both sides of the outer select
  float a = x > 0.0 ? heavy(shared, y) + cos(y) : heavy(y, x) * shared;
  float b = y > 0.5 ? (x > 1.0 ? sqrt(abs(x)) * heavy(x, y) : a * heavy(a, x)) : 1.0 / (x - 2.0);
  float c = x < -1.0 ? heavy(sqrt(-x), y) : shared;  // sqrt(-x): NaN on the unused side
  return a + b + c + (x > y ? shared : -shared);   // too little work for a branch
}
"""


@pytest.mark.gcc
def test_select_branches_are_computed_lazily_and_agree_with_the_interpreter():
    dag = compile_source(LAZY_SRC)
    source, _ = emit(dag)
    assert source.count("if (") == 4  # each select with enough work of its own gets a branch
    rng = np.random.default_rng(3)
    pts = {"x": rng.uniform(-3, 3, 4000), "y": rng.uniform(-2, 2, 4000)}
    lazy = compile_dag(dag).run(np.stack([pts["x"], pts["y"]]))
    source_eager, layout = emit(dag, lazy=False)
    assert "if (" not in source_eager
    from shd_backend_c.load import Program

    eager = Program(build(source_eager), layout).run(np.stack([pts["x"], pts["y"]]))
    np.testing.assert_array_equal(lazy, eager)  # the same operations, just fewer of them
    assert_agree(lazy, evaluate(dag, pts), "lazy selects")


SHARED_SRC = """
float main(float x, float y) {
  bool far = abs(x) > 1.0;
  float w = exp(sin(x * y)) * log(y * y + 2.0);    // work that only the far side needs ...
  float m = far ? w * 2.0 : x;                     // ... shared by two selects on one test
  float v = far ? w * w + cos(w) : y;
  float n = far ? 0.5 : sqrt(abs(y) + 1.0);        // the other side can be lazy too
  return m + v * n;
}
"""


@pytest.mark.gcc
def test_selects_on_one_condition_share_their_branches():
    # what two selects on the same test share (w) is computed inside that test's branch,
    # not before both; the result is bit-identical to computing everything
    dag = compile_source(SHARED_SRC)
    source, _ = emit(dag)
    body = source[source.index("for (int64_t i"):]
    first_if = body.index("if (")
    assert "exp(" not in body[:first_if] and "log(" not in body[:first_if]
    assert body.count("exp(") == 1  # w is computed once, in the first far-side block
    rng = np.random.default_rng(5)
    pts = {"x": rng.uniform(-3, 3, 3000), "y": rng.uniform(-2, 2, 3000)}
    lazy = compile_dag(dag).run(np.stack([pts["x"], pts["y"]]))
    source_eager, layout = emit(dag, lazy=False)
    from shd_backend_c.load import Program

    eager = Program(build(source_eager), layout).run(np.stack([pts["x"], pts["y"]]))
    np.testing.assert_array_equal(lazy, eager)
    assert_agree(lazy, evaluate(dag, pts), "shared branches")
