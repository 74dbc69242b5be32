"""Missions through obstacles with every map planner: the navigator's replanning loop end to end."""

from __future__ import annotations

import dataclasses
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
    sc = sc.with_profile(mission=dataclasses.replace(sc.profile.mission, skip_unreachable_after_s=None))  # never skip
    s = simulate(sc, planner=planner).summary
    assert s["completed"] is False and s["collisions"] == 0
    assert s["stops"].get("no_path", 0) >= 1
    assert len(s["notes"]) == 1 and "no path" in s["notes"][0]
    assert s["distance_m"] < 0.5  # it never set off towards the pen


@pytest.mark.parametrize("planner", ["astar", "dstar_lite"])
def test_fully_blocked_goal_is_skipped_after_the_default_20_s_and_the_mission_ends(planner: str) -> None:
    sc = load_scenario(SC / "planning" / "blocked_segment.yaml")
    s = simulate(sc, planner=planner).summary
    assert (s["goals_reached"], s["goals_skipped"], s["goals_total"]) == (0, 1, 1)
    assert s["completed"] is True and s["collisions"] == 0  # every goal reached or skipped
    assert 20.0 <= s["sim_time_s"] <= 21.5  # skipped 20 s after its first failed plan (0.1 s), not at the 120 s limit
    assert [n.split(":")[0] for n in s["notes"]] == ["goal 1", "goal 1"]
    assert "no path" in s["notes"][0] and s["notes"][1].startswith("goal 1: skipped after 20 s with no path")
    assert s["distance_m"] < 0.5


@pytest.mark.parametrize("planner", ["astar", "dstar_lite"])
def test_a_goal_inside_an_obstacle_with_a_waypoint_after_it_lets_the_mission_complete(planner: str) -> None:
    # the second of three waypoints lies in a 1.2 m boulder: the machine stops where it can still turn
    # (it used to stop at the safety zone's edge, facing the boulder, and wait there until the time limit)
    s = simulate(load_scenario(SC / "planning" / "goal_in_obstacle_next.yaml"), planner=planner).summary
    assert (s["completed"], s["goals_reached"], s["goals_total"], s["goals_skipped"]) == (True, 3, 3, 0)
    assert s["collisions"] == 0 and s["min_clearance_m"] >= 0.5
    assert s["sim_time_s"] < 100.0  # of a 200 s limit: no waiting at the moved goal
    assert len(s["notes"]) == 1 and "stopping 3.62 m back along the line at (15.00, 8.38) m" in s["notes"][0]
    assert s["stops"] == {"no_state": 1}  # never held by the obstacle gate


def test_forest_pass_completes_without_collision_and_keeps_to_its_lines() -> None:
    s = simulate(load_scenario(SC / "coverage" / "forest_pass.yaml"), seed=1).summary
    assert (s["completed"], s["goals_reached"], s["goals_total"]) == (True, 6, 6)
    assert s["collisions"] == 0 and s["unsafe_events"] == 0
    assert s["min_clearance_m"] >= 0.5
    # the line cost (astar's default): cte_mean 0.62 m and coverage 74 % where the thesis weights give 1.04 m
    # and 45 % (benchmarks/detours.py)
    assert s["cte_mean_m"] <= 0.75
    assert s["coverage_pct"] is None or s["coverage_pct"] >= 70.0
