"""A short recorded run the report tests share: a leg past a box, then a turn (two goals, a rebuilt grid)."""

from __future__ import annotations

from pathlib import Path

import pytest

from forestnav.record.sim import SimRecording
from forestnav.sim.runner import simulate
from forestnav.sim.scenario import parse_scenario

# a short leg past a box 1.5 m to the left of the line, then a turn: obstacles, a grid and two goals in seconds
SCENARIO = """
name: report_leg
seed: 3
duration_limit_s: 60
start: {x: 0.0, y: 0.0, yaw_deg: 0.0}
waypoints:
  - [10, 0]
  - [10, 4]
obstacles:
  - {shape: box, x: 5.0, y: 2.2, length: 1.0, width: 1.0, yaw_deg: 0}
"""


@pytest.fixture(scope="session")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, object]]:
    path = tmp_path_factory.mktemp("rep") / "leg.mcap"
    sc = parse_scenario(SCENARIO, "report_leg.yaml")
    rec = SimRecording(sc, str(path))
    result = simulate(sc, on_tick=rec.on_tick, on_measurements=rec.on_measurements)
    rec.close(result.summary)
    return path, result.summary
