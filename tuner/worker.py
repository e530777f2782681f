"""The tasks the tuner sends to its executor (a process pool, or Dask workers).

Each task takes the C source, not a library path, so it runs on any machine: it builds
(a content-hashed cache hit when the library already exists there) and runs the library in
the worker's isolated measuring process, so a crash or a hang in generated code comes back
as a failed result, never as a dead executor. Results are small tuples, never exceptions.
"""
from __future__ import annotations

import threading
import time

import numpy as np

from shd_backend_c import api as backend
from shd_backend_c.api import Job, MeasurePool, build_or_reason
from shd_lang.binding import Layout
from shd_lang.diagnostics import CompileError
from shd_lang.variant import Variant
from shd_render.points import run

from .cost import profile
from .problem import Problem, tuning_error

_LOCAL = threading.local()  # a measuring pool per thread: a pool is one pipe to one process


def _pool(memory: int | None = None) -> MeasurePool:
    """This thread's measuring pool, its worker's memory limited to `memory` bytes. Per
    thread, because executors may run tasks on several threads of one process (Dask workers
    do), and two jobs on one pool's pipe at once would swap their results."""
    pool = getattr(_LOCAL, "pool", None)
    if pool is not None and pool.memory_limit != memory:
        pool.close()
        pool = None
    if pool is None:
        pool = _LOCAL.pool = MeasurePool(memory_limit=memory)
    return pool


def lowering_failure(exc: Exception) -> str:
    """Why a genome could not be lowered, as its failed fitness says it: the compiler's
    message for a schedule that does not fit, or an internal error (a bug in shd)."""
    if isinstance(exc, CompileError):
        return "lowering error: " + exc.render().splitlines()[0]
    return f"internal error in shd (a bug): {type(exc).__name__}: {exc}"


def lowered(problem: Problem, genome) -> tuple[Variant | None, str | None]:
    """(the genome's variant, None), or (None, the reason it could not be lowered)."""
    try:
        return problem.variant(genome), None
    except Exception as exc:  # noqa: BLE001 - a compiler bug costs one variant, not the tune
        return None, lowering_failure(exc)


def screen(problem: Problem, genomes: list, interpret: bool = True) -> list[tuple]:
    """Each genome lowered and, if `interpret`, run by the interpreter on the tuning points;
    nothing is built: ("ok", the variant's content key, its profile (tuner/cost.py), its
    tuning error or None (not interpreted, or the interpreter could not run it), its
    non-finite count, the seconds the interpreter took), or ("failed", the reason)."""
    out = []
    for g in genomes:
        v, reason = lowered(problem, g)
        if v is None:
            out.append(("failed", reason))
            continue
        err, nan, start = None, 0, time.perf_counter()
        if interpret:
            try:
                values = run(v, problem.values(), problem.points.shape[1], "interp")
                err, nan = tuning_error(values, problem.truth)
            except Exception:  # noqa: BLE001 - the compiled program decides: it is built
                err, nan = None, 0
        out.append(("ok", v.key, dict(profile(v.dag)), err, nan, time.perf_counter() - start))
    return out


def build_and_run(problem: Problem, genome, timeout: float, memory: int | None = None
                  ) -> tuple[bool, object]:
    """Lower, emit, build and run a genome's variant on the tuning points: (True, (outputs,
    source, layout, varying, uniform)), the last four what timing it takes, or (False,
    reason)."""
    v, reason = lowered(problem, genome)
    if v is None:
        return False, reason
    source = backend.source(v)
    varying, uniform = v.pack(problem.values())
    ok, value = run_outputs(source, v.layout, varying, uniform, timeout, memory)
    return (True, (value, source, v.layout, varying, uniform)) if ok else (False, value)


def run_outputs(source: str, layout: Layout, varying: np.ndarray, uniform: np.ndarray,
                timeout: float, memory: int | None = None) -> tuple[bool, object]:
    """Build and evaluate once: (True, outputs (lanes, n)) or (False, reason)."""
    lib, reason = build_or_reason(source)
    if lib is None:
        return False, reason
    m = _pool(memory).measure(Job(lib, layout, varying, uniform, repeats=1, warmup=0,
                                  want_outputs=True), timeout)
    return (True, m.outputs) if m.ok else (False, m.reason)


def run_timing(source: str, layout: Layout, varying: np.ndarray, uniform: np.ndarray,
               timeout: float, repeats: int = 5, threads: int = 1,
               memory: int | None = None) -> tuple[bool, object]:
    """Build and time: (True, seconds per point, the minimum of `repeats` runs after a warm-up)
    or (False, reason)."""
    lib, reason = build_or_reason(source)
    if lib is None:
        return False, reason
    m = _pool(memory).measure(Job(lib, layout, varying, uniform, repeats=repeats, warmup=1,
                                  threads=threads), timeout)
    return (True, m.seconds_per_point) if m.ok else (False, m.reason)
