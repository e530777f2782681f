import os
import shutil

import numpy as np
import pytest

from executor_tasks import build_and_measure, square
from shd_lang.diagnostics import InputError
from shd_tuner.executors import executor_workers, make_executor

no_gcc = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")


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


@pytest.mark.gcc
@no_gcc
def test_process_pool_can_build_and_measure():
    with make_executor("process", 1) as executor:
        ok, reason, seconds, outputs = executor.submit(build_and_measure, 5.0).result()
    assert ok, reason
    np.testing.assert_array_equal(outputs, 5.0 * np.linspace(0.0, 1.0, 100))
