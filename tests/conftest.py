"""Shared test set-up: single-threaded BLAS, a private cache folder."""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import pytest  # noqa: E402


@pytest.fixture(scope="session", autouse=True)
def _cache_dir(tmp_path_factory):
    """Keep the FE/mode cache of the test run apart from the user's, unless set."""
    if "FLEXMBS_CACHE_DIR" not in os.environ:
        os.environ["FLEXMBS_CACHE_DIR"] = str(tmp_path_factory.mktemp("flexmbs-cache"))
    yield
