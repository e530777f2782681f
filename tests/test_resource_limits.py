"""The tuner keeps working when a variant crashes, hangs, runs out of memory or produces
garbage; a measuring process has a memory limit; one tune at a time per directory."""
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from shd_backend_c import api as backend
from shd_backend_c.build import build
from shd_backend_c.measure import Job, MeasurePool
from shd_cli import main
from shd_lang.compile import compile_source
from shd_lang.diagnostics import InputError
from shd_tuner.dirlock import LOCK_NAME, locked

from faults import emit_faulty, faulty
from helpers import tiny

ROOT = Path(__file__).resolve().parent.parent
CHECKER = str(ROOT / "examples" / "checkerboard.shd")
GIB = 2 ** 30


def _lib(fault=None):
    dag = compile_source("float main(float x) { return x * 2.0; }", "m.shd")
    source, layout = emit_faulty(dag, kind=fault)
    return str(build(source)), layout


def _job(lib, layout, n=10):
    return Job(lib, layout, np.ones((1, n)), np.zeros(0), repeats=1, warmup=0,
               want_outputs=True)


@pytest.mark.gcc
def test_a_variant_that_runs_out_of_memory_fails_alone(capfd):
    good, layout = _lib()
    oom, _ = _lib("oom")  # takes 4 GiB; the limit is 0.5 GiB (the least shd tune allows)
    with MeasurePool(timeout=60, memory_limit=GIB // 2) as pool:
        m = pool.measure(_job(oom, layout))
        assert not m.ok and "killed by SIGABRT" in m.reason and "limited to 0.5 GiB" in m.reason
        # inputs too big for the limit (0.5 GiB of them): refused by the worker, not the machine
        big = pool.measure(_job(good, layout, 1 << 26))
        assert not big.ok and big.reason.startswith("out of memory") and "0.5 GiB" in big.reason
        ok = pool.measure(_job(good, layout))
        assert ok.ok and np.array_equal(ok.outputs, np.full((1, 10), 2.0))
    assert "Traceback" not in capfd.readouterr().err


@pytest.mark.gcc
def test_garbage_outputs_come_back_as_they_are():
    lib, layout = _lib("garbage")
    with MeasurePool(timeout=60) as pool:
        m = pool.measure(_job(lib, layout, 6))
    assert m.ok and np.isnan(m.outputs[0, 0]) and np.isinf(m.outputs[0, 1])
    assert m.outputs[0, 2] == 1e300


@pytest.mark.gcc
def test_the_evaluator_survives_every_kind_of_bad_variant():
    """One batch: good, segfault, hang, out of memory, garbage, good. The bad ones are
    failures with their reason (garbage: measured, with a large error and its NaNs
    counted); the good ones are measured as if alone, and the evaluator goes on."""
    from shd_lang.scene import Scene, compile_scene
    from shd_tuner.evaluate import CEvaluator
    from shd_tuner.executors import make_executor
    from shd_tuner.problem import Problem, TuningSet

    dag, binding = compile_scene(CHECKER, Scene("plane", "none"))
    problem = Problem.build(dag, binding, TuningSet(40, 24, 200, 48))
    kinds = [None, "segv", "hang", "oom", "garbage", None]

    class Faulty(CEvaluator):
        def _screen(self, genomes, interpret):  # each fault its own program, all built
            return [("ok", f"fault-{g[0]}", {"add": 1.0}, None, 0, 0.0) for g in genomes]

        def program(self, genome):
            v = self.problem.variant(genome[1:])
            return (faulty(backend.source(v), kinds[genome[0]]), v.layout,
                    v.pack(self.problem.values()))

    from shd_tuner.genome import Gene

    base = problem.space.uniform(Gene("gaussian"))
    other = problem.space.uniform(Gene("exact"))
    with make_executor(None, 2) as ex:
        ev = Faulty(problem, ex, timeout=3, repeats=1, memory=GIB)
        start = time.monotonic()
        # the faults go into the all-exact program, which compiles in a fifth of the time
        fits = ev.evaluate([(0, *base), (1, *other), (2, *other), (3, *other), (4, *other),
                            (5, *other)])
        wall = time.monotonic() - start
        again = ev.evaluate([(5, *other)])  # the executor still works (and remembers)
        alone = CEvaluator(problem, ex, timeout=60, repeats=1).evaluate([base])[0]
    good, segv, hang, oom, garbage, good2 = fits
    assert good.ok and good2.ok and again[0].ok
    assert good.error == pytest.approx(alone.error)
    assert not segv.ok and "SIGSEGV" in segv.reason
    assert not hang.ok and "timed out after 3 s" in hang.reason
    assert not oom.ok and "limited to 1 GiB" in oom.reason
    assert garbage.ok and garbage.nan > 0 and garbage.error > 5 * good.error
    assert wall < 60  # the hang cost its timeout, not the batch


def test_a_directory_in_use_is_refused_and_nothing_is_written(tmp_path, capsys):
    out = tmp_path / "t"
    with locked(out):
        rc = main(["tune", CHECKER, "--scene", "plane", "--size", "40x24", "--points", "100",
                   "--truth-samples", "16", "--population", "4", "--generations", "1",
                   "--quiet", "-o", str(out)])
        err = capsys.readouterr().err
    assert rc == 1 and "is in use by another shd tune (pid " in err and "Traceback" not in err
    assert sorted(p.name for p in out.iterdir()) == [LOCK_NAME]


def test_the_lock_is_released_however_the_holder_ends(tmp_path):
    out = tmp_path / "t"
    holder = subprocess.Popen([sys.executable, "-c", (
        "import sys, time; from pathlib import Path; from shd_tuner.dirlock import locked\n"
        "with locked(Path(sys.argv[1])):\n    print('held', flush=True); time.sleep(60)"),
        str(out)], stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "held"
    with pytest.raises(InputError, match=r"in use by another shd tune \(pid \d+, since "):
        with locked(out):
            pass
    holder.kill()  # no clean-up runs: the kernel drops the lock
    holder.wait()
    with locked(out):
        pass


TINY = [*tiny(generations=1, repeats=1), "--no-dorn"]


@pytest.mark.gcc
def test_two_tunes_started_together_into_one_directory(tmp_path):
    out = tmp_path / "both"
    cmd = [sys.executable, "-m", "shd_cli", "tune", CHECKER, "--scene", "plane", *TINY,
           "-o", str(out)]
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    results = [(p.wait(300), *p.communicate()) for p in procs]
    codes = sorted(r[0] for r in results)
    errs = "".join(r[2] for r in results)
    assert codes == [0, 1] and "in use by another shd tune" in errs and "Traceback" not in errs
    data = json.loads((out / "frontier.json").read_text())  # whole, and readable
    assert data["ours"] and len(json.loads((out / "tune.json").read_text())["sessions"]) == 1
    for line in (out / "archive.jsonl").read_text().splitlines():
        json.loads(line)


@pytest.mark.parametrize("memory, message", [
    ("-1", "--variant-memory must be a number of GiB >= 0"),
    ("nan", "--variant-memory must be a number of GiB >= 0"),
    ("0.1", "needs at least 0.5 GiB"),
])
def test_variant_memory_mistakes(tmp_path, capsys, memory, message):
    rc = main(["tune", CHECKER, "--variant-memory", memory, "-o", str(tmp_path / "t")])
    assert rc == 2 and message in capsys.readouterr().err and not (tmp_path / "t").exists()


@pytest.mark.gcc
def test_a_measuring_process_ends_with_its_parent_even_mid_hang(tmp_path):
    import os
    import signal

    hang, layout = _lib("hang")
    script = tmp_path / "parent.py"
    script.write_text(
        "import sys, numpy as np\n"
        "from shd_backend_c.measure import Job, MeasurePool\n"
        "from shd_lang.binding import Layout\n"
        "pool = MeasurePool(timeout=600)\n"
        "pool._start()\n"
        "print(pool._proc.pid, flush=True)\n"
        f"layout = Layout(*{tuple(getattr(layout, f) for f in layout.__dataclass_fields__)!r})\n"
        f"pool.measure(Job({hang!r}, layout, np.ones((1, 4)), np.zeros(0), repeats=1,"
        " warmup=0), 600)\n")
    parent = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    child = int(parent.stdout.readline())
    time.sleep(1.0)  # the job is sent and the variant spins
    os.kill(parent.pid, signal.SIGKILL)
    parent.wait()
    for _ in range(100):
        if not _alive(child):
            break
        time.sleep(0.1)
    else:
        os.kill(child, signal.SIGKILL)
        pytest.fail("the measuring process outlived its parent")


def _alive(pid: int) -> bool:
    """Running (a zombie is dead: an orphan waits for init to reap it)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False
    return "\nState:\tZ" not in status
