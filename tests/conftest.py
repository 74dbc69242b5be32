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


# Modules whose tests run processes against each other in real time (a simulated machine and drive, a browser on
# the dashboard): `make test` runs them on their own after the rest (`-m realtime`), so that a test on the other
# core cannot starve their timing (the link watchdog, the staleness timeouts)
REALTIME_MODULES = frozenset({
    "runtime/test_drive_hil.py", "commands/test_drive.py", "commands/test_sim_machine.py",
    "actuation/test_calibrate_drive_machine.py", "dashboard/test_machine.py", "dashboard/test_dashboard.py",
})  # fmt: skip


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "realtime: runs processes in real time; make test runs these alone")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        rel = Path(str(item.fspath)).resolve().relative_to(ROOT / "tests").as_posix()
        if rel in REALTIME_MODULES:
            item.add_marker(pytest.mark.realtime)
