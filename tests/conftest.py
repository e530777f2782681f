"""Test-session set-up: hypothesis profiles, one build cache for every xdist worker, and the
rule that nothing is skipped in silence.

- `HYPOTHESIS_PROFILE=ci` (the default when `CI` is set): derandomised, no deadline.
- Built libraries go to one temporary cache per run, made by the controlling process before
  any xdist worker starts, so identical C is compiled once per run whichever worker needs
  it first (the cache renames finished libraries into place, so workers need no locks).
  A user's ~/.cache/shd is never touched; `SHD_CACHE_DIR` set by hand is respected.
- `SHD_FAIL_ON_SKIP=1` (set by .ci/run) turns any skipped test, and any expected failure,
  into a failed run, unless the skip's reason starts with "hardware:" (a limit of the
  machine, not a missing install: CI installs every extra).
"""
import os
import shutil
import tempfile

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile("ci", derandomize=True, deadline=None, max_examples=60,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("dev", deadline=None, max_examples=100)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci" if os.environ.get("CI") else "dev"))

HARDWARE_SKIP = "hardware:"
_OWN_CACHE = "_SHD_TEST_OWN_CACHE"


def _is_worker(config) -> bool:
    return hasattr(config, "workerinput")


def pytest_configure(config):
    if _is_worker(config) or "SHD_CACHE_DIR" in os.environ:
        return  # workers inherit the controller's cache through the environment
    os.environ["SHD_CACHE_DIR"] = tempfile.mkdtemp(prefix="shd-test-cache-")
    os.environ[_OWN_CACHE] = os.environ["SHD_CACHE_DIR"]


def pytest_unconfigure(config):
    own = os.environ.pop(_OWN_CACHE, None)
    if own and not _is_worker(config):
        shutil.rmtree(own, ignore_errors=True)
        os.environ.pop("SHD_CACHE_DIR", None)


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
