"""The real evaluator: genome → variant (shd_lang.variant) → C → (time, error).

Per batch, in three steps:
1. lower and emit each genome's variant here (pure Python, fast); a schedule that cannot be lowered is
   a failure with the compiler's message. Genomes whose C text is identical share one
   measurement (within the batch and across the whole tune, through `known`).
2. build and evaluate the unique programs on the tuning points in parallel on the executor;
   the error is the clamped RMSE against the tuning-set ground truth, a NaN or infinite
   value counting as maximally wrong (tuning_error).
3. time each program that worked, one task at a time, so no timing runs while other
   workers load the cores: single thread, minimum of `repeats` runs after a warm-up, in
   microseconds per point.
"""
from __future__ import annotations

from concurrent.futures import Executor
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from shd_backend_c import api as backend
from shd_lang.diagnostics import CompileError

from . import worker
from .archive import Fitness
from .genome import Genome
from .problem import Problem


@dataclass
class CEvaluator:
    problem: Problem
    executor: Executor
    timeout: float = 480.0  # the per-variant limit, seconds
    repeats: int = 5
    memory: int | None = None  # bytes a measuring process may take; None: no limit
    known: dict[str, Fitness] = field(default_factory=dict)  # by C hash
    measured: int = 0  # unique programs built and measured by this evaluator

    def program(self, genome: Genome) -> tuple[str, object, tuple]:
        """The genome's C source, its input layout and the tuning points packed for it."""
        v = self.problem.variant(genome)
        return backend.source(v), v.layout, v.pack(self.problem.values())

    def evaluate(self, genomes: Sequence[Genome]) -> list[Fitness]:
        p = self.problem
        results: list[Fitness | str] = []
        pending: dict[str, tuple] = {}  # c hash -> (source, layout, packed points, future)
        for g in genomes:
            try:
                source, layout, packed = self.program(g)
            except CompileError as exc:
                results.append(Fitness.failed("lowering error: " + exc.render().splitlines()[0]))
                continue
            except Exception as exc:  # noqa: BLE001 - a compiler bug costs one variant, not the tune
                results.append(Fitness.failed(f"internal error in shd (a bug): "
                                              f"{type(exc).__name__}: {exc}"))
                continue
            key = backend.key(source)
            results.append(key)
            if key in self.known or key in pending:
                continue
            fut = self.executor.submit(worker.run_outputs, source, layout, *packed,
                                       self.timeout, self.memory)
            pending[key] = (source, layout, packed, fut)
        errors: dict[str, tuple[float, int]] = {}
        for key, (source, layout, packed, fut) in pending.items():
            ok, value = _result(fut)
            if not ok:
                self.known[key] = Fitness.failed(str(value), key)
                continue
            errors[key] = tuning_error(value, p.truth)
        for key, (source, layout, packed, _) in pending.items():  # the timing phase, one at a time
            if key not in errors:
                continue
            fut = self.executor.submit(worker.run_timing, source, layout, *packed,
                                       self.timeout, self.repeats, 1, self.memory)
            ok, value = _result(fut)
            err, nan = errors[key]
            self.known[key] = (Fitness(value * 1e6, err, True, None, nan, key) if ok
                               else Fitness.failed(f"timing: {value}", key))
        self.measured += len(pending)
        return [r if isinstance(r, Fitness) else self.known[r] for r in results]


def tuning_error(values: np.ndarray, truth: np.ndarray) -> tuple[float, int]:
    """§9.3's clamped RMSE, except that a NaN or infinite value counts as maximally wrong
    (max(GT, 1 - GT), at least 1/2) instead of as 0 or its clamp: near a truth of 0 or 1 those
    would cost almost nothing, and the search would keep a variant that breaks. Returns
    (error, how many values were not finite)."""
    values = np.asarray(values, dtype=np.float64)
    t = np.clip(np.nan_to_num(np.asarray(truth, dtype=np.float64)), 0.0, 1.0)
    bad = ~np.isfinite(values)
    d = np.where(bad, np.maximum(t, 1.0 - t), np.clip(np.where(bad, 0.0, values), 0.0, 1.0) - t)
    return float(np.sqrt(np.mean(d * d))), int(bad.sum())


def _result(fut) -> tuple[bool, object]:
    try:
        return fut.result()
    except Exception as exc:  # noqa: BLE001 - a lost worker is a failed measurement, not a crash
        return False, f"worker failed: {type(exc).__name__}: {exc}"
