"""Shared fixtures: paths to the repository's scenarios and to the real receiver recordings."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

# pytest puts tests/ on sys.path, where tests/coverage (mirroring forestnav.coverage) would answer `import coverage`
# as a namespace package when coverage.py is not installed, and numba's optional coverage.py support then fails on
# it at import: an absent coverage.py must stay absent
_spec = importlib.util.find_spec("coverage") if "coverage" not in sys.modules else None
if _spec is not None and _spec.origin is None:
    sys.modules["coverage"] = None  # type: ignore[assignment]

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
