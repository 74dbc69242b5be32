"""Location of the real receiver recordings (shared/data beside the repository), as tests/drivers finds them."""

from __future__ import annotations

from pathlib import Path

import pytest

_CANDIDATES = (Path(__file__).resolve().parents[3] / "shared" / "data", Path("/work/shared/data"))


@pytest.fixture(scope="session")
def data_dir() -> Path:
    for cand in _CANDIDATES:
        if (cand / "gnss").is_dir():
            return cand / "gnss"
    pytest.skip("shared/data recordings not found")
