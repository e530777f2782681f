"""The real evaluator: genome → variant (shd_lang.variant) → (time, error).

Per batch, in four steps:
1. screen, in parallel on the executor (tuner/worker.screen): lower each genome, take its
   variant's content key and profile (its ops per point), and its tuning error from the
   interpreter (the reference semantics) on the tuning points; nothing is built. A schedule
   that cannot be lowered is a failure with the compiler's message. Genomes with the same program share one
   evaluation (within the batch and across the whole tune, through `known`).
2. decide which programs to build: all of them until the cost model (tuner/cost.py) has
   seen CALIBRATION timed variants; after that only those that could reach the search's
   frontier `front` even if they ran `slack` times faster than the model predicts. The others
   keep the interpreter's error and the predicted time, marked `estimated`: the search ranks
   them, no frontier holds them. The interpreter runs only while it saves more build time
   than it costs (`_interpret`); without it, every new program is built.
3. build and run the chosen programs on the tuning points in parallel (each worker lowers
   and emits its genome: this process only collects results); their error is the
   compiled program's (tuning_error: the clamped RMSE against the tuning-set ground truth, a
   NaN or infinite value counting as maximally wrong), exactly what evaluating every variant
   in full gives.
4. time each built program that worked, one task at a time, after every build and error run
   of the batch has finished, so no timing runs while other work loads the cores: single
   thread, the minimum of `repeats` runs after a warm-up, in microseconds per point.
"""
from __future__ import annotations

import time
from concurrent.futures import Executor
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from shd_backend_c import api as backend
from shd_backend_glsl.api import time_points
from shd_lang.diagnostics import InputError, InternalError

from . import worker
from .archive import Fitness
from .cost import CostModel, work
from .executors import executor_workers
from .genome import Genome
from .problem import Problem, tuning_error

PHASES = ("lower and interpret", "lower, emit, build, run", "time")
PROBE_VARIANTS = 16  # variants interpreted before deciding whether the interpreter pays
PROBE = 4  # when it does not pay, still interpret every PROBE-th batch, to notice a change


@dataclass
class CEvaluator:
    problem: Problem
    executor: Executor
    timeout: float = 480.0  # the per-variant limit, seconds
    repeats: int = 5
    memory: int | None = None  # bytes a measuring process may take; None: no limit
    screen: bool = True  # False: build and time every variant (the full evaluation)
    time_on: str = "c"  # "glsl": time on the tuning points as GLSL draws, in this process
    known: dict[str, Fitness] = field(default_factory=dict)  # by program key
    model: CostModel = field(default_factory=CostModel)
    measured: int = 0  # programs built and timed by this evaluator
    screened: int = 0  # programs given the interpreter's error and a predicted time
    interpreted: int = 0  # programs the interpreter ran
    # wall seconds of each step, and the worker seconds of the interpreter and of building
    phases: dict[str, float] = field(default_factory=lambda: dict.fromkeys(PHASES, 0.0))
    interpret_seconds: float = 0.0
    build_seconds: float = 0.0
    batches: int = 0

    def program(self, genome: Genome) -> tuple[str, object, tuple]:
        """The genome's C source, its input layout and the tuning points packed for it."""
        v = self.problem.variant(genome)
        return backend.source(v), v.layout, v.pack(self.problem.values())

    def evaluate(self, genomes: Sequence[Genome],
                 front: Sequence[tuple[float, float]] = ()) -> list[Fitness]:
        """The genomes' fitnesses; `front`: the (time, error) points of the frontier the
        search has measured so far."""
        results: list[Fitness | str] = []
        todo: dict[str, tuple] = {}  # program key -> (genome, profile, interpreter error, nan)
        start = time.monotonic()
        interpret = self._interpret()
        for g, s in zip(genomes, self._screen(list(genomes), interpret)):
            if s[0] == "failed":
                results.append(Fitness.failed(s[1]))
                continue
            _, key, prof, err, nan, seconds = s
            results.append(key)
            if key not in self.known and key not in todo:
                todo[key] = (g, prof, err, nan)
                if interpret:
                    self.interpreted += 1
                    self.interpret_seconds += seconds
        self.phases["lower and interpret"] += time.monotonic() - start
        build = {}
        for key, (g, prof, err, nan) in todo.items():
            predicted = self.model.predict(prof) if self.model.ready else None
            if self.reaches(front, predicted, err):
                build[key] = (g, prof)
            else:
                self.known[key] = Fitness(predicted * 1e6, err, True, None, nan, key,
                                          estimated=True, work=work(prof))
                self.screened += 1
        self._measure(build)
        return [r if isinstance(r, Fitness) else self.known[r] for r in results]

    def stats(self) -> dict:
        """What this session's evaluations cost, for frontier.json: programs built and timed,
        interpreted, screened out; the wall seconds of each step; the cost model's fit."""
        m = self.model
        return {"built_and_timed": self.measured, "interpreted": self.interpreted,
                "screened_out": self.screened, "wall_seconds": dict(self.phases),
                "interpreter_seconds_per_variant": self.interpret_seconds / self.interpreted
                if self.interpreted else None,
                "build_seconds_per_variant": self.build_seconds / self.measured
                if self.measured else None,
                "cost_model": {"timed": len(m.ratios), "scale": m.scale if m.ratios else None,
                               "slack": m.slack if m.ratios else None,
                               "fit": m.method if m.ratios else None}}

    def reaches(self, front: Sequence[tuple[float, float]], predicted: float | None,
                err: float | None) -> bool:
        """Whether a program of this predicted time (seconds per point; None before the
        model is calibrated) and interpreter error could join the frontier: no measured
        point is both at least as accurate and faster than its predicted time divided by the
        model's slack."""
        if not self.screen or err is None or predicted is None:
            return True
        fastest = predicted / self.model.slack * 1e6
        return not any(t <= fastest and e <= err for t, e in front)

    def _interpret(self) -> bool:
        """Whether this batch's variants go through the interpreter first: only once the
        cost model is calibrated, and only while it pays, i.e. while the interpreter's time
        per variant is below the share of interpreted variants it spared from building times
        a build's time (checked again every PROBE-th batch when it did not pay: the Gabor
        noise of bricks costs the interpreter about as much as gcc)."""
        if not (self.screen and self.model.ready):
            return False
        self.batches += 1
        if self.interpreted < PROBE_VARIANTS or not self.measured:
            return True
        per_variant = self.interpret_seconds / self.interpreted
        saved = self.screened / self.interpreted * self.build_seconds / self.measured
        return per_variant < saved or self.batches % PROBE == 0

    def _screen(self, genomes: list[Genome], interpret: bool) -> list[tuple]:
        if not genomes:
            return []
        k = max(1, min(len(genomes), executor_workers(self.executor)))
        size = -(-len(genomes) // k)
        futures = [self.executor.submit(worker.screen, self.problem, genomes[i:i + size],
                                        interpret)
                   for i in range(0, len(genomes), size)]
        out = []
        for fut, lo in zip(futures, range(0, len(genomes), size)):
            ok, value = _result(fut, wrapped=False)
            out += value if ok else [("failed", value)] * len(genomes[lo:lo + size])
        return out

    def _submit_build(self, genome: Genome):
        """A future of (ok, (outputs, source, layout, varying, uniform)) or (ok, reason): in a
        worker, which lowers the genome itself; in this process through `program` when a
        subclass overrides it (the tests inject faulty C that way)."""
        if type(self).program is CEvaluator.program:
            return self.executor.submit(worker.build_and_run, self.problem, genome,
                                        self.timeout, self.memory)
        source, layout, (varying, uniform) = self.program(genome)
        fut = self.executor.submit(worker.run_outputs, source, layout, varying, uniform,
                                   self.timeout, self.memory)
        return _Then(fut, lambda value: (value, source, layout, varying, uniform))

    def _measure(self, build: dict[str, tuple[Genome, dict]]) -> None:
        p = self.problem
        pending: dict[str, tuple] = {}  # key -> (profile, future)
        start = time.monotonic()
        for key, (g, prof) in build.items():
            try:
                pending[key] = (prof, self._submit_build(g))
            except Exception as exc:  # noqa: BLE001 - a compiler bug costs one variant
                self.known[key] = Fitness.failed(worker.lowering_failure(exc), key)
        errors: dict[str, tuple[float, int]] = {}
        programs: dict[str, tuple] = {}  # key -> (source, layout, varying, uniform)
        for key, (_, fut) in pending.items():
            ok, value = _result(fut)
            if not ok:
                self.known[key] = Fitness.failed(str(value), key)
                continue
            errors[key] = tuning_error(value[0], p.truth)
            programs[key] = value[1:]
        wall = time.monotonic() - start
        self.phases["lower, emit, build, run"] += wall
        if pending:  # worker seconds: the wall time times the workers the builds kept busy
            self.build_seconds += wall * min(len(pending), executor_workers(self.executor))
        start = time.monotonic()
        for key, (source, layout, varying, uniform) in programs.items():  # timing, one at a time
            prof = pending[key][0]
            if self.time_on == "glsl":
                ok, value = self._time_glsl(build[key][0])
            else:
                fut = self.executor.submit(worker.run_timing, source, layout, varying, uniform,
                                           self.timeout, self.repeats, 1, self.memory)
                ok, value = _result(fut)
            err, nan = errors[key]
            if ok:
                self.model.observe(prof, value)
            self.known[key] = (Fitness(value * 1e6, err, True, None, nan, key, work=work(prof))
                               if ok else Fitness.failed(f"timing: {value}", key))
        self.measured += len(pending)
        self.phases["time"] += time.monotonic() - start


    def _time_glsl(self, genome: Genome) -> tuple[bool, object]:
        """(True, seconds per tuning point) of the genome's variant drawn as GLSL (the median
        of `repeats` draws over the tuning points), or (False, the reason)."""
        v = self.problem.variant(genome)
        n = self.problem.points.shape[1]
        try:
            runs = time_points(v, self.problem.values(), n, self.repeats)
        except (InputError, InternalError) as e:
            return False, str(e).splitlines()[0]
        return True, float(np.median(runs)) / n


class _Then:
    """A future whose result is fn(value) of an (ok, value) future's value when ok."""

    def __init__(self, fut, fn):
        self.fut, self.fn = fut, fn

    def result(self):
        ok, value = self.fut.result()
        return (True, self.fn(value)) if ok else (False, value)


def _result(fut, wrapped: bool = True) -> tuple[bool, object]:
    """A task's (ok, value); `wrapped`: the task itself returns (ok, value)."""
    try:
        value = fut.result()
    except Exception as exc:  # noqa: BLE001 - a lost worker is a failed measurement, not a crash
        return False, f"worker failed: {type(exc).__name__}: {exc}"
    return value if wrapped else (True, value)
