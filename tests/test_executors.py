import os
import shutil
import socket
import time

import numpy as np
import pytest

from shd_lang.diagnostics import InputError
from shd_tuner.executors import executor_workers, make_executor

no_gcc = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")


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


@pytest.mark.parametrize("spec", [None, "process"])
def test_process_pool_runs_a_top_level_function(spec):
    with make_executor(spec, 2) as executor:
        assert list(executor.map(square, range(5))) == [0, 1, 4, 9, 16]
        assert executor_workers(executor) == 2


def test_process_pool_defaults_to_one_worker_per_cpu():
    with make_executor(None, None) as executor:
        assert executor_workers(executor) == os.cpu_count()


@pytest.mark.parametrize("spec", ["thread", "dask", "tcp://", "tcp://host", "tcp://:8786",
                                  "tcp://host:99999", "tcp://host:8786/path", "http://host:8786"])
def test_bad_specs_are_input_errors(spec):
    with pytest.raises(InputError, match="process.*tcp://HOST:PORT"):
        with make_executor(spec, None):
            pass


def test_tcp_without_distributed_says_how_to_install_it(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "distributed", None)  # makes `import distributed` fail
    with pytest.raises(InputError, match=r"needs Dask distributed: pip install 'shd-smooth\[dask\]'"):
        with make_executor("tcp://127.0.0.1:8786", None):
            pass


def test_unreachable_scheduler_is_an_input_error_and_quick():
    pytest.importorskip("distributed")
    address = f"tcp://127.0.0.1:{free_port()}"
    start = time.perf_counter()
    with pytest.raises(InputError, match=f"cannot reach the Dask scheduler at {address}: "):
        with make_executor(address, None, connect_timeout=0.5):
            pass
    assert time.perf_counter() - start < 5


@pytest.mark.gcc
@no_gcc
def test_process_pool_can_build_and_measure():
    with make_executor("process", 1) as executor:
        ok, reason, seconds, outputs = executor.submit(build_and_measure, 5.0).result()
    assert ok, reason
    np.testing.assert_array_equal(outputs, 5.0 * np.linspace(0.0, 1.0, 100))


@pytest.mark.gcc
@no_gcc
def test_dask_cluster_runs_tasks_and_measure_pools():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        with make_executor(cluster.scheduler_address, None) as executor:
            assert executor_workers(executor) == 1
            assert executor.submit(square, 7).result(timeout=60) == 49
            # Dask worker processes are daemonic: MeasurePool must not need multiprocessing
            ok, reason, seconds, outputs = executor.submit(build_and_measure, 3.0).result(
                timeout=120)
            assert ok, reason
            assert seconds > 0
            np.testing.assert_array_equal(outputs, 3.0 * np.linspace(0.0, 1.0, 100))
            # ... and it builds into this session's cache, not the user's
            assert executor.submit(worker_env).result(timeout=60) == os.environ["SHD_CACHE_DIR"]
        # closing the executor closed its client, not the cluster
        with make_executor(cluster.scheduler_address, None) as executor:
            assert executor.submit(square, 3).result(timeout=60) == 9
