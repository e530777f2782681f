"""Dask distributed as the tuner's executor (the dask extra): an unreachable scheduler, tasks
and measuring pools on a real local cluster, and a whole tune through one."""
import json
import os
import time

import numpy as np
import pytest

distributed = pytest.importorskip("distributed")

from executor_tasks import build_and_measure, free_port, square, worker_env  # noqa: E402
from helpers import CHECKER, tiny  # noqa: E402
from shd_cli import main  # noqa: E402
from shd_lang.diagnostics import InputError  # noqa: E402
from shd_tuner.executors import executor_workers, make_executor  # noqa: E402


def test_unreachable_scheduler_is_an_input_error_and_quick():
    address = f"tcp://127.0.0.1:{free_port()}"
    start = time.perf_counter()
    with pytest.raises(InputError, match=f"cannot reach the Dask scheduler at {address}: "):
        with make_executor(address, None, connect_timeout=0.5):
            pass
    assert time.perf_counter() - start < 5


@pytest.mark.gcc
def test_dask_cluster_runs_tasks_and_measure_pools():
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


@pytest.mark.gcc
def test_tune_through_a_real_dask_cluster(tmp_path):
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        out = tmp_path / "dask"
        rc = main(["tune", CHECKER, "--scene", "plane", *tiny(generations=1, repeats=1), "--no-dorn",
                   "--executor", cluster.scheduler_address, "-o", str(out)])
        assert rc == 0
    data = json.loads((out / "frontier.json").read_text())
    assert data["search"]["ours"]["evaluated"] == 4 and data["search"]["ours"]["failures"] == 0
    assert data["ours"] and data["dorn"] == []
