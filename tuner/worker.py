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
