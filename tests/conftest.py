"""Test-session set-up shared by every test file."""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True, scope="session")
def _isolated_map_cache(tmp_path_factory):
    """Maps that plan() builds or caches go to a temporary folder, never the user's cache."""
    mp = pytest.MonkeyPatch()
    mp.setenv("CSPACE_OMPL_CACHE", str(tmp_path_factory.mktemp("map_cache")))
    yield
    mp.undo()
