"""Fixtures of the bag tests: the CLI in-process, a recorded run, a machine and a mission file."""

from __future__ import annotations

from pathlib import Path

import pytest
from bagdata import Cli

from forestnav.cli import main

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"
MACHINE_YAML = "name: test_machine\nmounts: {antenna_fwd_m: 0.0, antenna_left_m: 0.0}\ncontrol_rate_hz: 20\n"
MISSION_YAML = "name: east_line\ndatum: {lat: 40.2033, lon: -8.4103}\ndeclination_deg: 0.0\nwaypoints: [[30, 0]]\n"


@pytest.fixture
def cli(capsys: pytest.CaptureFixture[str]) -> Cli:
    """`forestnav ARGS` in-process: (exit code, stdout lines, stderr)."""

    def run(*argv: str) -> tuple[int, list[str], str]:
        code = main([str(a) for a in argv])
        out, err = capsys.readouterr()
        return code, out.strip().splitlines(), err

    return run


@pytest.fixture(scope="session")
def square_record(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """`forestnav run scenarios/square.yaml --record` (64 s of simulated driving, 1279 ticks)."""
    path = tmp_path_factory.mktemp("bags_record") / "square.mcap"
    assert main(["run", str(SCENARIOS / "square.yaml"), "--record", str(path), "--json"]) == 0
    return path


@pytest.fixture
def setup_files(tmp_path: Path) -> tuple[Path, Path]:
    """A machine.yaml (antenna at the reference point, 20 Hz) and a mission.yaml (one line 30 m east of the datum)."""
    machine, mission = tmp_path / "machine.yaml", tmp_path / "mission.yaml"
    machine.write_text(MACHINE_YAML, encoding="utf-8")
    mission.write_text(MISSION_YAML, encoding="utf-8")
    return machine, mission
