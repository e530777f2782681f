import os

from hypothesis import HealthCheck, settings

settings.register_profile("ci", derandomize=True, deadline=None, max_examples=60,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("dev", deadline=None, max_examples=100)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci" if os.environ.get("CI") else "dev"))


import pytest  # noqa: E402


@pytest.fixture(autouse=True, scope="session")
def _isolated_build_cache(tmp_path_factory):
    """Built libraries go to a per-session cache, not the user's ~/.cache/shd."""
    if "SHD_CACHE_DIR" not in os.environ:
        os.environ["SHD_CACHE_DIR"] = str(tmp_path_factory.mktemp("shd-cache"))
    yield
