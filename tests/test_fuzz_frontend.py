"""The CI share of front-end fuzzing (bench/fuzz_frontend.py runs the big one): seeded
mutations of every example, stdlib and corpus program, and hypothesis-generated programs,
each through the CLI's `shd check` (and for a share of the valid ones, DAG printing, scenes,
lowering, the interpreter and C emission) in this process. Each must end as a valid program
or a located error. The checker is tested too: a front end broken on purpose must be caught,
and the worker pool must survive a crash and a hang."""
import random
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))

import fuzz_check as fc  # noqa: E402
from fuzz_mutate import SMALL, Mutator  # noqa: E402
from fuzz_programs import programs  # noqa: E402

MUTATIONS = 1600
CHUNKS = 16  # of 100 inputs (every kind of mutation); the default run takes chunk 0, slow all
DEEP_EVERY = 10  # one input in 10 also goes through the stages after `shd check`
GENERATED, GENERATED_SLOW = 30, 150  # hypothesis programs: default run, slow run


@pytest.fixture(scope="module")
def mirror(tmp_path_factory):
    return fc.make_mirror(tmp_path_factory.mktemp("mirror"))


@pytest.fixture(scope="module")
def mutator():
    return Mutator(sizes=SMALL)


def describe(inp: fc.Input, res: fc.Result) -> str:
    return (f"input {inp.id} ({inp.kind} of {inp.origin}): {res.failure}: {res.signature}\n"
            f"{inp.data[:300]!r}\n{res.detail[-1500:]}")


# Twice the bench's CPU limit. Twice, one input failed a run here and passed when it was run
# again, once while the bench's workers took both cores: the same work takes more CPU time on
# a busy machine. A real hang still ends, and the bench keeps its 10 s limit.
CPU_LIMIT = 20.0


def run(inp: fc.Input, mirror: Path, deep: bool = True, seconds: float = CPU_LIMIT) -> fc.Result:
    return fc.check(inp, mirror, fc.Limits(seconds=seconds, deep=deep))


def program(text: str, id: int = 0) -> fc.Input:
    return fc.Input(id, "test", "test", "test", text.encode())


@pytest.mark.parametrize("chunk", [pytest.param(c, marks=[pytest.mark.slow] if c else [])
                                   for c in range(CHUNKS)])
def test_mutated_programs_end_valid_or_located(mirror, mutator, chunk):
    failures, outcomes = [], {"valid": 0, "error": 0, "failure": 0}
    for i in range(chunk, MUTATIONS, CHUNKS):
        inp = mutator.make(i, random.Random(f"ci:{i}"))
        res = run(inp, mirror, deep=i % DEEP_EVERY == 0)
        outcomes[res.outcome] += 1
        if res.outcome == "failure":
            failures.append(describe(inp, res))
    assert not failures, "\n\n".join(failures)
    # Both outcomes are reached: a mutator that broke everything (or nothing) tests little.
    count = sum(outcomes.values())
    assert outcomes["valid"] > count / 20 and outcomes["error"] > count / 2, outcomes


GENERATED_PROGRAMS = st.sampled_from((0.0, 0.03, 0.1)).flatmap(lambda bad: programs(bad=bad))


def valid_or_located(mirror, text):
    res = run(program(text), mirror)
    assert res.outcome != "failure", describe(program(text), res)


@settings(max_examples=GENERATED, deadline=None, suppress_health_check=list(HealthCheck))
@given(GENERATED_PROGRAMS)
def test_generated_programs_end_valid_or_located(mirror, text):
    valid_or_located(mirror, text)


@pytest.mark.slow
@settings(max_examples=GENERATED_SLOW, deadline=None, suppress_health_check=list(HealthCheck))
@given(GENERATED_PROGRAMS)
def test_generated_programs_end_valid_or_located_more(mirror, text):
    valid_or_located(mirror, text)


def test_generated_programs_are_often_valid(mirror):
    """A strategy whose programs all fail type checking would test the error paths only."""
    from fuzz_frontend import hypothesis_batch

    texts = hypothesis_batch(seed=3, n=60, bad=0.0)
    valid = sum(run(program(t), mirror, deep=False).outcome == "valid" for t in texts)
    assert valid >= len(texts) // 2, f"{valid} of {len(texts)} valid"


# ---- the checker catches what it must ----------------------------------------------------
IF_PROGRAM = "float main(float x) {\n  float y = x;\n  if (x < 0.5) { y = 2.0 * x; }\n  return y;\n}\n"


def test_a_valid_program_goes_through_every_stage(mirror):
    res = run(program(IF_PROGRAM, id=0), mirror)
    assert (res.outcome, res.stage, res.mode) == ("valid", "done", "entry") and res.nodes > 3


def test_a_located_error_is_not_a_failure(mirror):
    res = run(program("float main(float x) {\n  return x +;\n}\n"), mirror)
    assert res.outcome == "error" and "unexpected" in res.error_shape


def test_an_exception_in_the_type_checker_is_caught(mirror, monkeypatch):
    import shd_lang.typecheck as tc

    def boom(self, stmt, frame):
        raise KeyError("simulated bug")

    monkeypatch.setattr(tc.Checker, "exec_if", boom)
    res = run(program(IF_PROGRAM), mirror)
    assert (res.outcome, res.failure) == ("failure", "internal"), res
    assert "KeyError in lang/typecheck.py:exec_stmt" in res.signature


def test_an_error_without_a_place_is_caught(mirror, monkeypatch):
    import shd_lang.typecheck as tc

    real = tc.Checker.error
    monkeypatch.setattr(tc.Checker, "error",
                        lambda self, message, span, *notes, **kw: real(self, message, None, *notes, **kw))
    res = run(program("float main(float x) { return y; }"), mirror)
    assert (res.outcome, res.failure) == ("failure", "unlocated"), res


def test_a_wrong_place_is_caught(mirror, monkeypatch):
    import shd_lang.parser as parser
    from shd_lang.diagnostics import Span

    monkeypatch.setattr(parser, "_tok_span", lambda file, tok: Span(file, tok.line + 50,
                                                                   tok.column, tok.line + 50, 2))
    res = run(program("float main(float x) {\n  return x +;\n}\n"), mirror)
    assert (res.outcome, res.failure) == ("failure", "bad-location"), res
    assert "line outside the file" in res.signature


def test_a_wrong_source_line_is_caught(mirror, monkeypatch):
    from shd_lang.diagnostics import SourceMap

    monkeypatch.setattr(SourceMap, "line", lambda self, name, line: "float main() {")
    res = run(program("float main(float x) {\n  return x +;\n}\n"), mirror)
    assert (res.outcome, res.failure) == ("failure", "bad-location"), res
    assert "quotes another line" in res.signature


def test_a_hang_is_caught(mirror, monkeypatch):
    import shd_lang.typecheck as tc

    def spin(self, s, frame):
        while True:
            pass

    monkeypatch.setattr(tc.Checker, "exec_if", spin)
    res = run(program(IF_PROGRAM), mirror, seconds=0.5)
    assert (res.outcome, res.failure) == ("failure", "hang"), res
    assert res.signature.startswith("check: hang in lang/typecheck.py")


def test_a_failure_after_check_is_caught(mirror, monkeypatch):
    import shd_lang.variant as variant_module

    def broken(*args, **kwargs):
        raise ZeroDivisionError("simulated")

    monkeypatch.setattr(variant_module, "lower", broken)  # the lowering every variant does
    res = run(program(IF_PROGRAM), mirror)
    assert (res.outcome, res.failure, res.stage) == ("failure", "exception", "lower"), res


def test_memory_errors_are_failures(mirror, monkeypatch):
    import shd_lang.typecheck as tc

    def hungry(self, s, frame):
        raise MemoryError

    monkeypatch.setattr(tc.Checker, "exec_if", hungry)
    res = run(program(IF_PROGRAM), mirror)
    assert (res.outcome, res.failure) == ("failure", "memory"), res


def test_the_pool_survives_a_crash_and_a_hang(monkeypatch, tmp_path):
    """Worker processes: a crash and a hang outside Python (no CPU time, so only the pool's
    wall-clock limit ends it) are recorded, and fresh workers run the remaining inputs."""
    from faults import sleep_on_0_crash_on_2
    from fuzz_frontend import run_pool

    inputs = [program("float main(float x) { return x; }", id=i) for i in range(4)]
    got = {}
    limits = fc.Limits(seconds=0.3, deep=False, wall_factor=2.0, grace=1.0)
    run_pool(inputs, 1, limits, 4096, None, lambda inp, res: got.setdefault(inp.id, res),
             sleep_on_0_crash_on_2)
    assert [got[i].outcome for i in range(4)] == ["failure", "valid", "failure", "valid"]
    assert got[0].failure == "hang" and "hang" in got[0].signature
    assert got[2].failure == "crash" and "crash" in got[2].signature


def test_inputs_are_reproducible(mutator):
    a = [mutator.make(i, random.Random(f"r:{i}")) for i in range(50)]
    b = [mutator.make(i, random.Random(f"r:{i}")) for i in range(50)]
    assert a == b and len({x.kind for x in a}) > 8

