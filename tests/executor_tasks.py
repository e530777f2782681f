"""Module-level tasks for the executor tests: a process pool or a Dask worker pickles a
function by its module and name, so they cannot live in a test function."""
import os
import socket

import numpy as np


def square(x):
    return x * x


def worker_env():
    return os.environ.get("SHD_CACHE_DIR")


def build_and_measure(scale):
    """Build a tiny program and measure it in a MeasurePool, wherever this runs."""
    from shd_backend_c.build import build
    from shd_backend_c.emit import emit
    from shd_backend_c.measure import Job, MeasurePool
    from shd_lang.compile import compile_source

    source, layout = emit(compile_source(f"float main(float x) {{ return x * {scale}; }}"))
    varying = np.linspace(0.0, 1.0, 100)[None, :]
    with MeasurePool(timeout=60) as pool:
        m = pool.measure(Job(str(build(source)), layout, varying, np.zeros(0), repeats=2,
                             want_outputs=True))
    return m.ok, m.reason, m.seconds_per_point, None if m.outputs is None else m.outputs[0]


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
