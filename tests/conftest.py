"""Shared fixtures: paths to the repository's scenarios and to the real receiver recordings."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"


@pytest.fixture
def scenarios_dir() -> Path:
    return SCENARIOS


_DATA_CANDIDATES = (ROOT.parent / "shared" / "data", Path("/work/shared/data"))


@pytest.fixture(scope="session")
def data_dir() -> Path:
    """The real receiver recordings (shared/data beside the repository, with gpsd's and libsbp's licences)."""
    for cand in _DATA_CANDIDATES:
        if (cand / "gnss").is_dir():
            return cand / "gnss"
    pytest.skip("shared/data recordings not found")
