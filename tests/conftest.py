"""Shared fixtures of the suite (helper functions live in :mod:`tests.helpers`)."""

from __future__ import annotations

import pytest

from tests.helpers import SHARED


@pytest.fixture(scope="session")
def shared_data():
    """The shared data folder (real scans, ChArUco captures): the shared/ folder must
    sit beside the repository, so a missing one fails the test rather than skipping it."""
    d = SHARED / "data"
    if not d.is_dir():
        pytest.fail(f"shared data not found at {d}: the shared/ folder must sit beside the repo")
    return d
