"""The tasks the tuner sends to its executor (a process pool, or Dask workers).

Each task takes the C source, not a library path, so it runs on any machine: it builds
(a content-hashed cache hit when the library already exists there) and runs the library in
the worker's isolated measuring process, so a crash or a hang in generated code comes back
as a failed result, never as a dead executor. Results are small tuples, never exceptions.
"""
from __future__ import annotations

import numpy as np

from shd_backend_c.api import Job, MeasurePool, build_or_reason
from shd_lang.binding import Layout
from shd_lang.diagnostics import CompileError
from shd_render.points import run

from .cost import work
from .problem import Problem, tuning_error

_POOL: MeasurePool | None = None


def _pool(memory: int | None = None) -> MeasurePool:
    """This process's measuring pool, its worker's memory limited to `memory` bytes."""
    global _POOL
    if _POOL is not None and _POOL.memory_limit != memory:
        _POOL.close()
        _POOL = None
    if _POOL is None:
        _POOL = MeasurePool(memory_limit=memory)
    return _POOL


def screen(problem: Problem, genomes: list) -> list[tuple]:
    """Each genome lowered and run by the interpreter on the tuning points, nothing built:
    ("ok", the variant's content key, its static work, its tuning error or None where the
    interpreter could not run it, its non-finite count), or ("failed", the reason)."""
    out = []
    for g in genomes:
        try:
            v = problem.variant(g)
        except CompileError as exc:
            out.append(("failed", "lowering error: " + exc.render().splitlines()[0]))
            continue
        except Exception as exc:  # noqa: BLE001 - a compiler bug costs one variant, not the tune
            out.append(("failed", f"internal error in shd (a bug): {type(exc).__name__}: {exc}"))
            continue
        try:
            values = run(v, problem.values(), problem.points.shape[1], "interp")
            err, nan = tuning_error(values, problem.truth)
        except Exception:  # noqa: BLE001 - the compiled program decides; it is built and run
            err, nan = None, 0
        out.append(("ok", v.key, work(v.dag), err, nan))
    return out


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
