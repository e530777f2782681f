"""measure: run and time compiled programs in isolated, recycled worker processes.

A crash (say a segfault) or a hang in generated code costs one measurement, recorded as a
failure with its reason, never the caller: the worker is killed or found dead, a fresh one
is started, and the next measurement works. Timing is the minimum of k runs after a warm-up,
reported in seconds per point.
"""
from __future__ import annotations

import multiprocessing as mp
import signal
import time
from dataclasses import dataclass

import numpy as np

from .emit import Layout


@dataclass
class Measurement:
    ok: bool
    seconds_per_point: float | None = None
    outputs: np.ndarray | None = None
    reason: str | None = None


@dataclass(frozen=True)
class Job:
    lib_path: str
    layout: Layout
    varying: np.ndarray
    uniform: np.ndarray
    repeats: int = 5
    warmup: int = 1
    threads: int = 1
    want_outputs: bool = False


def _serve(conn) -> None:
    from .load import Program

    loaded: dict[str, Program] = {}
    while True:
        try:
            job = conn.recv()
        except EOFError:
            return
        if job is None:
            return
        try:
            prog = loaded.get(job.lib_path)
            if prog is None:
                prog = loaded[job.lib_path] = Program(job.lib_path, job.layout)
            n = job.varying.shape[1]
            out = np.empty((job.layout.outputs, n))
            for _ in range(job.warmup):
                prog.run(job.varying, job.uniform, 0, job.threads, out)
            best = float("inf")
            for _ in range(max(1, job.repeats)):
                start = time.perf_counter()
                prog.run(job.varying, job.uniform, 0, job.threads, out)
                best = min(best, time.perf_counter() - start)
            conn.send(("ok", best / max(n, 1), out if job.want_outputs else None))
        except Exception as exc:  # noqa: BLE001 - reported to the caller as a failed measurement
            conn.send(("error", f"{type(exc).__name__}: {exc}", None))


class MeasurePool:
    """One worker process at a time, restarted after a failure or every `recycle` jobs."""

    def __init__(self, timeout: float = 60.0, recycle: int = 100):
        self.timeout, self.recycle = timeout, recycle
        self._ctx = mp.get_context("spawn")
        self._proc = None
        self._conn = None
        self._jobs = 0

    def _start(self) -> None:
        parent, child = self._ctx.Pipe()
        self._proc = self._ctx.Process(target=_serve, args=(child,), daemon=True)
        self._proc.start()
        child.close()
        self._conn, self._jobs = parent, 0

    def _stop(self, kill: bool = False) -> None:
        if self._proc is None:
            return
        if kill:
            self._proc.kill()
        else:
            try:
                self._conn.send(None)
            except (BrokenPipeError, OSError):
                pass
        self._proc.join(5)
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join()
        self._conn.close()
        self._proc = self._conn = None

    def measure(self, job: Job, timeout: float | None = None) -> Measurement:
        if self._proc is None or self._jobs >= self.recycle or not self._proc.is_alive():
            self._stop()
            self._start()
        self._jobs += 1
        limit = self.timeout if timeout is None else timeout
        try:
            self._conn.send(job)
            if not self._conn.poll(limit):
                self._stop(kill=True)
                return Measurement(False, reason=f"timed out after {limit:g} s")
            status, value, outputs = self._conn.recv()
        except (EOFError, BrokenPipeError, ConnectionResetError, OSError):
            self._proc.join(5)
            code = self._proc.exitcode
            self._stop(kill=True)
            return Measurement(False, reason=_death(code))
        if status != "ok":
            return Measurement(False, reason=value)
        return Measurement(True, value, outputs)

    def close(self) -> None:
        self._stop()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _death(code: int | None) -> str:
    if code is not None and code < 0:
        try:
            return f"crashed: killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"crashed: killed by signal {-code}"
    return f"crashed: worker exited with code {code}"
