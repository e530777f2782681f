"""measure: run and time compiled programs in isolated, recycled worker processes.

A crash (say a segfault) or a hang in generated code costs one measurement, recorded as a
failure with its reason, never the caller: the worker is killed or found dead, a fresh one
is started, and the next measurement works. Timing is the minimum of k runs after a warm-up,
reported in seconds per point.

The worker is a plain subprocess (`python -m shd_backend_c.measure_worker`, see there), not a
multiprocessing child, so a pool also works inside daemonic processes such as Dask workers.
It talks to the pool over two pipes and inherits no other file descriptors; its stdin is
/dev/null and both its stdout and stderr go to the caller's stderr, so a chatty program can
neither fill a pipe nobody reads nor mix into the caller's stdout. Every worker is reaped;
one still running when the pool is garbage-collected or the interpreter exits is killed.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import weakref
from dataclasses import dataclass
from multiprocessing.connection import Connection

import numpy as np

from shd_lang.binding import Layout

from .measure_worker import EXIT_NO_MEMORY, PARENT_ENV


@dataclass
class Measurement:
    ok: bool
    seconds_per_point: float | None = None
    outputs: np.ndarray | None = None
    reason: str | None = None
    runs: np.ndarray | None = None  # an interleaved timing's seconds per point (entries, rounds)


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


@dataclass(frozen=True)
class Timed:
    """One program of an interleaved timing, run on these inputs with `threads` threads."""
    lib_path: str
    layout: Layout
    varying: np.ndarray
    uniform: np.ndarray
    threads: int = 1


@dataclass(frozen=True)
class InterleavedJob:
    """Time several programs side by side: `rounds` rounds that time each once in turn
    (A B C A B C ...), so that a change in the machine's speed during the job (another
    process, the clock) falls on every program alike. Each timed run comes right after an
    untimed run of the same program, so it finds its code and arrays in the caches as a
    program timed on its own would."""
    entries: tuple[Timed, ...]
    rounds: int = 5


class MeasurePool:
    """One worker process at a time, restarted after a failure or every `recycle` jobs.
    `memory_limit` (bytes) bounds the worker's address space; None: no limit."""

    def __init__(self, timeout: float = 60.0, recycle: int = 100,
                 memory_limit: int | None = None):
        self.timeout, self.recycle, self.memory_limit = timeout, recycle, memory_limit
        self._proc: subprocess.Popen | None = None
        self._jobs_out = self._results_in = None
        self._reaper = None
        self._jobs = 0

    def _start(self) -> None:
        job_r, job_w = os.pipe()
        res_r, res_w = os.pipe()
        try:
            self._proc = subprocess.Popen(
                [sys.executable, "-m", "shd_backend_c.measure_worker", str(job_r), str(res_w),
                 *([str(int(self.memory_limit))] if self.memory_limit else [])],
                stdin=subprocess.DEVNULL, stdout=_stderr_fd(), pass_fds=(job_r, res_w),
                close_fds=True, env={**os.environ, PARENT_ENV: str(os.getpid())})
        except BaseException:
            for fd in (job_w, res_r):
                os.close(fd)
            raise
        finally:
            os.close(job_r)
            os.close(res_w)
        self._jobs_out = Connection(job_w, readable=False)
        self._results_in = Connection(res_r, writable=False)
        self._reaper = weakref.finalize(self, _kill, self._proc)
        self._jobs = 0

    def _stop(self, kill: bool = False) -> None:
        if self._proc is None:
            return
        if kill:
            self._proc.kill()
        else:
            try:
                self._jobs_out.send(None)
            except OSError:
                pass
        try:
            self._proc.wait(5)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()
        self._reaper.detach()
        self._jobs_out.close()
        self._results_in.close()
        self._proc = self._jobs_out = self._results_in = self._reaper = None

    def measure(self, job: "Job | InterleavedJob", timeout: float | None = None) -> Measurement:
        if self._proc is None or self._jobs >= self.recycle or self._proc.poll() is not None:
            self._stop()
            self._start()
        self._jobs += 1
        limit = self.timeout if timeout is None else timeout
        try:
            self._jobs_out.send(job)
            if not self._results_in.poll(limit):
                self._stop(kill=True)
                return Measurement(False, reason=f"timed out after {limit:g} s")
            status, value, outputs = self._results_in.recv()
        except (EOFError, OSError):  # the worker died: its pipes broke
            try:
                code = self._proc.wait(5)
            except subprocess.TimeoutExpired:
                code = None
            self._stop(kill=True)
            return Measurement(False, reason=_death(code) + self._memory_note(code))
        if status != "ok":
            if value == "out of memory":
                value += self._memory_note(None)
            return Measurement(False, reason=value)
        if isinstance(job, InterleavedJob):
            return Measurement(True, runs=value)
        return Measurement(True, value, outputs)

    def _memory_note(self, code: int | None) -> str:
        """A hint for deaths that running out of memory causes (a refused malloc aborts; the
        kernel's OOM killer sends SIGKILL)."""
        if code is not None and code not in (-signal.SIGABRT, -signal.SIGKILL,
                                             EXIT_NO_MEMORY):
            return ""
        if self.memory_limit:
            return f" (the measuring process is limited to {self.memory_limit / 2**30:.3g} GiB)"
        return " (out of memory?)" if code == -signal.SIGKILL else ""

    def close(self) -> None:
        self._stop()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _stderr_fd() -> int:
    """Our fd 2 for the worker's stdout (its stderr is inherited), or /dev/null if closed."""
    try:
        os.fstat(2)
    except OSError:
        return subprocess.DEVNULL
    return 2


def _kill(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.kill()
    proc.wait()


def _death(code: int | None) -> str:
    if code == EXIT_NO_MEMORY:
        return "out of memory: the job's inputs did not fit"
    if code is not None and code < 0:
        try:
            return f"crashed: killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"crashed: killed by signal {-code}"
    return f"crashed: worker exited with code {code}"
