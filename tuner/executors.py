"""executors: where the tuner's evaluations run, behind concurrent.futures.Executor.

`make_executor(spec, workers)` is a context manager yielding an Executor:

- `None` or `"process"`: a local `ProcessPoolExecutor` of `workers` (default: one per CPU)
  spawn-started processes, so nothing the parent holds (threads, loaded libraries) leaks in.
- `"tcp://HOST:PORT"`: the executor of a `distributed.Client` connected to that Dask
  scheduler (`pure=False`: every submit runs, nothing is deduplicated). `workers` is ignored;
  the cluster decides. On exit the client is closed; the cluster is left running.

Assumes submitted functions and their arguments are picklable and, for Dask, that the
cluster's workers can import shd (same version) and run gcc. Guarantees: a bad spec, a missing
`distributed` or an unreachable scheduler is an `InputError` with a readable message, raised
before anything is yielded; a normal exit waits for submitted work, an exception cancels what
has not started yet.
"""
from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
from collections.abc import Callable, Iterator
from concurrent.futures import Executor, ProcessPoolExecutor
from urllib.parse import urlsplit

from shd_backend_c.api import die_with_parent
from shd_lang.diagnostics import InputError

CONNECT_TIMEOUT = 10.0  # seconds to reach a Dask scheduler


class Counted(Executor):
    """An executor that also says how many submitted tasks it runs at once (`workers`)."""

    def __init__(self, inner: Executor, workers: Callable[[], int]):
        self.inner, self._workers = inner, workers

    @property
    def workers(self) -> int:
        return max(1, self._workers())

    def submit(self, fn, /, *args, **kwargs):
        return self.inner.submit(fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self.inner.shutdown(wait=wait, **({"cancel_futures": True} if cancel_futures else {}))


@contextlib.contextmanager
def make_executor(spec: str | None, workers: int | None,
                  connect_timeout: float = CONNECT_TIMEOUT) -> Iterator[Counted]:
    if spec is None or spec == "process":
        count = workers or os.cpu_count() or 1
        pool = ProcessPoolExecutor(max_workers=count,
                                   mp_context=multiprocessing.get_context("spawn"),
                                   initializer=_ignore_interrupts)
        with _cancel_on_error(pool, lambda: pool.shutdown(wait=False, cancel_futures=True)):
            yield Counted(pool, lambda: count)
    elif _is_tcp_address(spec):
        with _dask_client(spec, connect_timeout) as client:
            executor = client.get_executor(pure=False)
            with _cancel_on_error(executor, lambda: executor.shutdown(wait=False)):
                yield Counted(executor, lambda: sum(client.nthreads().values()))
    else:
        raise InputError(f"unknown executor {spec!r}: use 'process' (a local process pool, "
                         "the default) or tcp://HOST:PORT (the address of a Dask scheduler)")


def _ignore_interrupts() -> None:
    """In a pool worker: Ctrl-C at a terminal reaches the whole process group, but it is the
    tune's to handle (it shuts the pool down); a worker must not die printing a traceback.
    And a worker ends with its tune, even one killed with SIGKILL."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = multiprocessing.parent_process()
    die_with_parent(parent.pid if parent is not None else None)


def executor_workers(executor: Executor) -> int:
    """How many submitted tasks can run at once (1 for an executor that does not say)."""
    return executor.workers if isinstance(executor, Counted) else 1


def _is_tcp_address(spec: str) -> bool:
    try:
        parts = urlsplit(spec)
        return (parts.scheme == "tcp" and bool(parts.hostname) and parts.port is not None
                and parts.path == "" and not parts.query and not parts.fragment)
    except (ValueError, TypeError):  # a port out of range, or not a string
        return False


@contextlib.contextmanager
def _dask_client(address: str, timeout: float):
    try:
        from distributed import Client  # an optional dependency (the dask extra)
    except ImportError:
        raise InputError(f"--executor {address} needs Dask distributed: "
                         "pip install 'shd-smooth[dask]'") from None
    try:
        client = Client(address, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise InputError(f"cannot reach the Dask scheduler at {address}: {exc}") from None
    try:
        yield client
    finally:
        client.close()


@contextlib.contextmanager
def _cancel_on_error(executor: Executor, cancel):
    try:
        yield
    except BaseException:
        cancel()
        raise
    executor.shutdown(wait=True)
