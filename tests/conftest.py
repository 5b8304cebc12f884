"""Shared fixtures. Reference data lives beside the repo in ../shared/data (absent on a
user's clone): tests that need it take the `shared_data` fixture and skip without it."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO.parent / "shared" / "data"


@pytest.fixture
def shared_data() -> Path:
    if not (SHARED_DATA / "real").is_dir():
        pytest.skip("reference data ../shared/data is absent")
    return SHARED_DATA
