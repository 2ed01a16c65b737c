"""Shared test set-up: the suite never reads or writes the user's ~/.cache/brdfx."""

import pytest


@pytest.fixture(scope="session", autouse=True)
def private_cache(tmp_path_factory):
    """Point $BRDFX_CACHE (fits, derived results) at a folder of this test session."""
    mp = pytest.MonkeyPatch()
    mp.setenv("BRDFX_CACHE", str(tmp_path_factory.mktemp("brdfx-cache")))
    yield
    mp.undo()
