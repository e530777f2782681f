"""measure_worker: the serve loop of a MeasurePool worker, run as its own program.

    python -m shd_backend_c.measure_worker JOB_FD RESULT_FD

Assumes it was started by `shd_backend_c.measure.MeasurePool`: JOB_FD is the read end of a
pipe carrying pickled `Job`s (and `None` to stop), RESULT_FD the write end of a pipe that
gets one `(status, value, outputs)` tuple per job, both framed by
`multiprocessing.connection.Connection`. Guarantees: libraries are loaded once per path and
kept loaded (dlopen caches by path anyway); an exception is reported as `("error", text,
None)` and the loop goes on; end of input or `None` ends the process with exit code 0.
Ctrl-C is ignored here: the parent decides when the worker stops.
"""
from __future__ import annotations

import signal
import sys
import time
from multiprocessing.connection import Connection

import numpy as np


def serve(jobs: Connection, results: Connection) -> None:
    from .load import Program

    loaded: dict[str, Program] = {}
    while True:
        try:
            job = jobs.recv()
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
            reply = ("ok", best / max(n, 1), out if job.want_outputs else None)
        except Exception as exc:  # noqa: BLE001 - reported to the caller as a failed measurement
            reply = ("error", f"{type(exc).__name__}: {exc}", None)
        try:
            results.send(reply)
        except (BrokenPipeError, OSError):
            return  # the parent is gone


def main(argv: list[str]) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    job_fd, result_fd = (int(a) for a in argv)
    serve(Connection(job_fd, writable=False), Connection(result_fd, readable=False))


if __name__ == "__main__":
    main(sys.argv[1:])
