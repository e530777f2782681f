"""Test-session set-up: hypothesis profiles, one build cache for every xdist worker, and the
rule that nothing is skipped in silence.

- `HYPOTHESIS_PROFILE=ci` (the default when `CI` is set): derandomised, no deadline.
- Built libraries go to one temporary cache per run, made by the controlling process before
  any xdist worker starts, so identical C is compiled once per run whichever worker needs
  it first (the cache renames finished libraries into place, so workers need no locks).
  A user's ~/.cache/shd is never touched; `SHD_CACHE_DIR` set by hand is respected.
- `tiny_tune_master` tunes checkerboard on the plane with helpers.TINY once per run, in a
  directory every worker shares (the first worker to need it tunes, under a file lock, and
  the others wait for it); tests that need a finished tune copy it (helpers.copy_tune, or
  the `tiny_tune` fixture) instead of tuning again.
- `SHD_FAIL_ON_SKIP=1` (set by .ci/run) turns any skipped test, and any expected failure,
  into a failed run, unless the skip's reason starts with "hardware:" (a limit of the
  machine, not a missing install: CI installs every extra).
"""
import fcntl
import os
import shutil
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

# 30 examples: the fixed (derandomised) draws of the property tests still reach their strategies'
# special points (breakpoints, +-1e6, sigmas from 1e-6 to 1e3); the dev profile draws more.
settings.register_profile("ci", derandomize=True, deadline=None, max_examples=30,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("dev", deadline=None, max_examples=100)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci" if os.environ.get("CI") else "dev"))

HARDWARE_SKIP = "hardware:"
SHARED = "_SHD_TEST_SHARED"  # a directory of this run's, for what workers share
_OWN = "_SHD_TEST_OWN"  # what the controller made, to remove at the end


def _is_worker(config) -> bool:
    return hasattr(config, "workerinput")


def pytest_configure(config):
    if _is_worker(config) or SHARED in os.environ:
        return  # workers inherit the controller's directories through the environment
    os.environ[SHARED] = tempfile.mkdtemp(prefix="shd-test-")
    if "SHD_CACHE_DIR" not in os.environ:
        os.environ["SHD_CACHE_DIR"] = os.path.join(os.environ[SHARED], "cache")
    os.environ[_OWN] = os.environ[SHARED]


def pytest_unconfigure(config):
    own = os.environ.pop(_OWN, None)
    if own and not _is_worker(config):
        if os.environ.get("SHD_CACHE_DIR", "").startswith(own + os.sep):
            os.environ.pop("SHD_CACHE_DIR")
        os.environ.pop(SHARED, None)
        shutil.rmtree(own, ignore_errors=True)


def shared_dir(name: str) -> Path:
    """A directory of this test run, the same for every worker."""
    path = Path(os.environ[SHARED]) / name
    path.mkdir(parents=True, exist_ok=True)
    return path


@pytest.fixture(scope="module")
def glctx():
    """The headless OpenGL context (backend_glsl/gl.py), or a skip saying what to install."""
    from shd_backend_glsl import gl

    try:
        return gl.context()
    except gl.GlUnavailable as e:
        pytest.skip(f"needs OpenGL 3.3 through EGL: {e}")


@pytest.fixture(scope="session")
def tiny_tune_master() -> Path:
    """A finished tune (checkerboard on the plane, helpers.TINY, Dorn's search and ours),
    made once per run. Read it, never write to it: copy_tune() it first."""
    from helpers import CHECKER, TINY
    from shd_cli import main

    root = shared_dir("tiny-tune")
    out = root / "checkerboard-plane-none"
    with open(root / "lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # another worker may be tuning it: wait for it
        if not (root / "done").exists():
            shutil.rmtree(out, ignore_errors=True)  # what a failed attempt left
            assert main(["tune", CHECKER, "--scene", "plane", *TINY, "-o", str(out)]) == 0
            (root / "done").touch()
    return out


@pytest.fixture
def tiny_tune(tiny_tune_master, tmp_path) -> Path:
    """A copy of tiny_tune_master of this test's own, to resume or add to."""
    from helpers import copy_tune

    return copy_tune(tiny_tune_master, tmp_path / tiny_tune_master.name)


def _silent_skips(terminalreporter) -> list:
    """(test id, reason) of every skip (and expected failure) not owed to the hardware."""
    out = []
    for rep in terminalreporter.stats.get("xfailed", []):
        out.append((rep.nodeid, f"xfail: {getattr(rep, 'wasxfail', '')}"))
    for rep in terminalreporter.stats.get("skipped", []):
        reason = rep.longrepr[2] if isinstance(rep.longrepr, tuple) else str(rep.longrepr)
        reason = reason.removeprefix("Skipped: ")
        if not reason.startswith(HARDWARE_SKIP):
            out.append((rep.nodeid, reason))
    return out


@pytest.hookimpl(trylast=True)
def pytest_terminal_summary(terminalreporter, exitstatus, config):
    if _is_worker(config) or not os.environ.get("SHD_FAIL_ON_SKIP"):
        return
    bad = _silent_skips(terminalreporter)
    if bad:
        terminalreporter.section("skipped without a hardware reason (SHD_FAIL_ON_SKIP)", red=True)
        for nodeid, reason in bad:
            terminalreporter.line(f"{nodeid}: {reason}")


def pytest_sessionfinish(session, exitstatus):
    # pytest_terminal_summary runs after this hook, so the count is made here as well.
    config = session.config
    if _is_worker(config) or not os.environ.get("SHD_FAIL_ON_SKIP"):
        return
    reporter = config.pluginmanager.get_plugin("terminalreporter")
    if reporter is not None and _silent_skips(reporter) and session.exitstatus == 0:
        session.exitstatus = pytest.ExitCode.TESTS_FAILED
