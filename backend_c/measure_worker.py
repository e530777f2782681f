"""measure_worker: the serve loop of a MeasurePool worker, run as its own program.

    python -m shd_backend_c.measure_worker JOB_FD RESULT_FD [MEMORY_BYTES]

Assumes it was started by `shd_backend_c.measure.MeasurePool`: JOB_FD is the read end of a
pipe carrying pickled `Job`s and `InterleavedJob`s (and `None` to stop), RESULT_FD the write end of a pipe that
gets one `(status, value, outputs)` tuple per job, both framed by
`multiprocessing.connection.Connection`. Guarantees: libraries are loaded once per path and
kept loaded (dlopen caches by path anyway); an exception is reported as `("error", text,
None)` and the loop goes on; end of input or `None` ends the process with exit code 0.
Ctrl-C is ignored here: the parent decides when the worker stops. With MEMORY_BYTES the
process's address space is limited to it (RLIMIT_AS): a program that takes more fails here
(MemoryError: "out of memory"; or a refused malloc in C) instead of the machine running out.
"""
from __future__ import annotations

import os
import resource
import signal
import sys
import time
from multiprocessing.connection import Connection

import numpy as np

from .lifetime import die_with_parent
from .load import Program

PARENT_ENV = "SHD_MEASURE_PARENT"  # the pool's pid, set by MeasurePool
EXIT_NO_MEMORY = 3  # the exit code when a job does not fit in the memory limit


def serve(jobs: Connection, results: Connection) -> None:
    loaded: dict[str, Program] = {}
    while True:
        try:
            job = jobs.recv()
        except EOFError:
            return
        except MemoryError:  # the job's inputs do not fit: the pipe is out of step, so stop
            sys.exit(EXIT_NO_MEMORY)
        if job is None:
            return
        try:
            reply = ("ok", interleaved(job, loaded), None) if hasattr(job, "entries") \
                else single(job, loaded)
        except MemoryError:
            reply = ("error", "out of memory", None)
        except Exception as exc:  # noqa: BLE001 - reported to the caller as a failed measurement
            reply = ("error", f"{type(exc).__name__}: {exc}", None)
        try:
            try:
                results.send(reply)
            except MemoryError:  # the outputs fit, but not a pickled copy of them as well
                reply = None
                results.send(("error", "out of memory", None))
        except (BrokenPipeError, OSError):
            return  # the parent is gone


def single(job, loaded: dict) -> tuple:
    """A Job: warm-up runs, then the minimum of `repeats` timed runs; the outputs if asked."""
    prog = _load(loaded, job.lib_path, job.layout)
    n = job.varying.shape[1]
    out = np.empty((job.layout.outputs, n))
    for _ in range(job.warmup):
        prog.run(job.varying, job.uniform, 0, job.threads, out)
    best = float("inf")
    for _ in range(max(1, job.repeats)):
        start = time.perf_counter()
        prog.run(job.varying, job.uniform, 0, job.threads, out)
        best = min(best, time.perf_counter() - start)
    return ("ok", best / max(n, 1), out if job.want_outputs else None)


def _load(loaded: dict, path: str, layout) -> Program:
    prog = loaded.get(path)
    if prog is None:
        prog = loaded[path] = Program(path, layout)
    return prog


def interleaved(job, loaded: dict) -> np.ndarray:
    """Seconds per point (entries, rounds): round after round of one timed run of each
    entry, each right after an untimed run of the same entry."""
    runs = [(_load(loaded, e.lib_path, e.layout), e,
             np.empty((e.layout.outputs, e.varying.shape[1]))) for e in job.entries]
    times = np.empty((len(runs), max(1, job.rounds)))
    for r in range(times.shape[1]):
        for k, (prog, e, out) in enumerate(runs):
            # an untimed run first: the others' runs evicted this program's code and arrays
            # from the caches, and a frame rendered after another of the same program (a
            # renderer's next frame, `shd render`'s timed run) finds them there
            prog.run(e.varying, e.uniform, 0, e.threads, out)
            start = time.perf_counter()
            prog.run(e.varying, e.uniform, 0, e.threads, out)
            times[k, r] = (time.perf_counter() - start) / max(e.varying.shape[1], 1)
    return times


def main(argv: list[str]) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # a hanging variant would not notice its pipe closing
    die_with_parent(int(os.environ.get(PARENT_ENV, "0")))
    job_fd, result_fd = int(argv[0]), int(argv[1])
    # a crashing variant is a result, not a core file (writing one can take a minute)
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    if len(argv) > 2:
        limit = int(argv[2])
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    serve(Connection(job_fd, writable=False), Connection(result_fd, readable=False))


if __name__ == "__main__":
    main(sys.argv[1:])
