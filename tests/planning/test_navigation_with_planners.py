"""Missions through obstacles with every map planner: the navigator's replanning loop end to end."""

from __future__ import annotations

from pathlib import Path

import pytest

from forestnav.sim.runner import simulate
from forestnav.sim.scenario import load_scenario

SC = Path(__file__).resolve().parents[2] / "scenarios"
PLANNERS = ("astar", "dstar_lite", "bug", "vector_field")


@pytest.mark.parametrize("planner", PLANNERS)
@pytest.mark.parametrize("name", ["three_obstacles_right", "three_obstacles_left", "complex"])
def test_planner_goes_round_the_obstacles_with_half_a_metre_to_spare(planner: str, name: str) -> None:
    s = simulate(load_scenario(SC / f"{name}.yaml"), planner=planner, seed=1).summary
    assert s["completed"] is True, s["stops"]
    assert s["collisions"] == 0
    assert s["min_clearance_m"] >= 0.5
    assert s["unsafe_events"] == 0


def test_detour_rejoins_the_line_after_the_last_obstacle() -> None:
    r = simulate(load_scenario(SC / "three_obstacles_right.yaml"), planner="astar", seed=1)
    tr = r.trace
    after = [abs(y) for x, y in zip(tr.x_m, tr.y_m, strict=True) if x > 27.0]
    assert after and max(after[-20:]) < 0.1  # back on the line y = 0 before the goal at x = 30
    assert min(tr.y_m) < -1.5  # and it did go round on the free (right, south) side


@pytest.mark.parametrize("planner", ["astar", "dstar_lite", "bug"])
def test_goal_inside_an_obstacle_is_moved_and_the_mission_completes(planner: str) -> None:
    s = simulate(load_scenario(SC / "planning" / "goal_in_obstacle.yaml"), planner=planner).summary
    assert s["completed"] is True and s["collisions"] == 0
    assert any("inside an obstacle" in n and "moved" in n for n in s["notes"])


@pytest.mark.parametrize("planner", ["astar", "dstar_lite"])
def test_fully_blocked_segment_ends_in_a_safe_stop_with_the_reason(planner: str) -> None:
    sc = load_scenario(SC / "planning" / "blocked_segment.yaml").with_world(duration_limit_s=40.0)
    s = simulate(sc, planner=planner).summary
    assert s["completed"] is False and s["collisions"] == 0
    assert s["stops"].get("no_path", 0) >= 1
    assert len(s["notes"]) == 1 and "no path" in s["notes"][0]
    assert s["distance_m"] < 0.5  # it never set off towards the pen
