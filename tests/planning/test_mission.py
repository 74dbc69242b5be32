"""Mission executor: ALIGN -> TRACK -> REACHED per goal, anti-stuck timeout, DONE; skipping an unreachable goal."""

from __future__ import annotations

import math
from typing import Any

import pytest

from forestnav.config.profile import parse_profile
from forestnav.control.common import MotionConfig
from forestnav.core.errors import ScenarioError
from forestnav.core.types import Pose2D, State
from forestnav.planning.mission import MissionConfig, MissionExecutor, Phase
from forestnav.sim.runner import simulate
from forestnav.sim.scenario import parse_scenario


def st(x: float, y: float, yaw: float) -> State:
    return State(0.0, Pose2D(x, y, yaw), 0.0, 0.0, valid=True)


def test_starts_tracking_when_already_aligned() -> None:
    m = MissionExecutor((0, 0), [(8, 0)], MissionConfig(), MotionConfig())
    assert m.update(0.0, st(0, 0, math.radians(3)), 0.05, True) is Phase.TRACK


def test_aligns_first_when_facing_away() -> None:
    m = MissionExecutor((0, 0), [(8, 0)], MissionConfig(), MotionConfig())
    assert m.update(0.0, st(0, 0, math.radians(30)), 0.05, True) is Phase.ALIGN
    assert m.update(0.05, st(0, 0, math.radians(2)), 0.05, True) is Phase.TRACK


def test_align_times_out_so_it_cannot_stick() -> None:
    motion = MotionConfig(align_timeout_s=1.0)
    m = MissionExecutor((0, 0), [(8, 0)], MissionConfig(), motion)
    phases = [m.update(0.05 * k, st(0, 0, 1.0), 0.05, True) for k in range(25)]
    assert phases[19] is Phase.ALIGN and phases[21] is Phase.TRACK
    assert [e.kind for e in m.events] == ["align_timeout"]


def test_align_timer_pauses_while_stopped_by_safety() -> None:
    motion = MotionConfig(align_timeout_s=1.0)
    m = MissionExecutor((0, 0), [(8, 0)], MissionConfig(), motion)
    for k in range(100):
        assert m.update(0.05 * k, st(0, 0, 1.0), 0.05, False) is Phase.ALIGN


def test_goal_reached_within_tolerance_then_next_goal_then_done() -> None:
    m = MissionExecutor((0, 0), [(8, 0), (8, 8)], MissionConfig(goal_tolerance_m=0.08), MotionConfig())
    m.update(0.0, st(0, 0, 0), 0.05, True)
    assert m.update(0.1, st(7.90, 0.0, 0.0), 0.05, True) is Phase.TRACK and m.goals_reached == 0
    assert m.update(0.2, st(7.93, 0.0, 0.0), 0.05, True) is Phase.ALIGN and m.goals_reached == 1
    assert m.segment.x0_m == 8 and m.segment.y1_m == 8
    m.update(0.3, st(7.93, 0.0, math.pi / 2), 0.05, True)
    assert m.update(0.4, st(8.0, 7.95, math.pi / 2), 0.05, True) is Phase.DONE
    assert m.goals_reached == 2


def test_passing_the_goal_sideways_beyond_the_band_does_not_count() -> None:
    m = MissionExecutor((0, 0), [(8, 0)], MissionConfig(pass_band_m=1.0), MotionConfig())
    m.update(0.0, st(0, 0, 0), 0.05, True)
    assert m.update(0.1, st(9.0, 2.0, 0.0), 0.05, True) is Phase.TRACK


def test_a_skipped_goal_counts_apart_and_the_next_line_starts_where_the_machine_is() -> None:
    m = MissionExecutor((0, 0), [(8, 0), (8, 8), (0, 8)], MissionConfig(), MotionConfig())
    m.update(0.0, st(0, 0, 0), 0.05, True)
    m.skip_goal(21.0, (1.5, -0.2))
    assert (m.goals_reached, m.goals_skipped, m.goal_index, m.skipped) == (0, 1, 1, [0])
    assert m.phase is Phase.ALIGN
    assert (m.segment.x0_m, m.segment.y0_m, m.segment.x1_m, m.segment.y1_m) == (1.5, -0.2, 8, 8)
    assert [(e.kind, e.goal_index, e.t_s) for e in m.events] == [("skipped", 0, 21.0)]
    m.goal_reached(30.0)  # reached at the waypoint: the third line starts at the second waypoint, as planned
    assert (m.goals_reached, m.goals_skipped) == (1, 1)
    assert (m.segment.x0_m, m.segment.y0_m) == (8, 8)


def test_a_goal_reached_at_a_moved_point_starts_the_next_line_at_that_point() -> None:
    m = MissionExecutor((0, 0), [(15, 0), (15, 12), (15, 24)], MissionConfig(), MotionConfig())
    m.update(0.0, st(0, 0, 0), 0.05, True)
    m.goal_reached(20.0)
    m.goal_reached(40.0, (15.01, 8.38))  # the second waypoint lies in a boulder: reached 3.6 m short of it
    assert (m.segment.x0_m, m.segment.y0_m, m.segment.x1_m, m.segment.y1_m) == (15.01, 8.38, 15, 24)
    assert (m.goals_reached, m.goals_skipped, m.phase) == (2, 0, Phase.ALIGN)


def test_skipping_the_last_goal_ends_the_mission() -> None:
    m = MissionExecutor((0, 0), [(8, 0)], MissionConfig(), MotionConfig())
    m.update(0.0, st(0, 0, 0), 0.05, True)
    m.skip_goal(20.0, (0.0, 0.0))
    assert m.phase is Phase.DONE and (m.goals_reached, m.goals_skipped, m.goals_total) == (0, 1, 1)
    m.skip_goal(21.0, (0.0, 0.0))  # done: nothing more to skip
    assert m.goals_skipped == 1 and len(m.events) == 1


def test_skip_delay_zero_or_null_turns_skipping_off_and_a_negative_one_is_refused() -> None:
    assert MissionConfig().skip_after_s == 20.0
    assert MissionConfig(skip_unreachable_after_s=0.0).skip_after_s is None
    assert MissionConfig(skip_unreachable_after_s=None).skip_after_s is None
    with pytest.raises(ValueError, match="skip_unreachable_after_s must be >= 0 s"):
        MissionConfig(skip_unreachable_after_s=-1.0)
    assert parse_profile("name: m\nmission: {skip_unreachable_after_s: null}\n").mission.skip_after_s is None
    with pytest.raises(ScenarioError, match=r"mission: skip_unreachable_after_s must be >= 0 s"):
        parse_profile("name: m\nmission: {skip_unreachable_after_s: -5}\n")


# A walled pen round the first waypoint (no way in), then a second waypoint in the open.
PEN = """
name: pen_then_open
seed: 1
duration_limit_s: {limit}
datum: {{lat: 40.2033, lon: -8.4103}}
start: {{x: 0.0, y: 0.0, yaw_deg: 0.0}}
waypoints: [[14, 0], [0, 8]]
obstacles:
  - {{shape: box, x: 10.0, y: 0.0, length: 1.0, width: 9.0}}
  - {{shape: box, x: 18.0, y: 0.0, length: 1.0, width: 9.0}}
  - {{shape: box, x: 14.0, y: 4.0, length: 9.0, width: 1.0}}
  - {{shape: box, x: 14.0, y: -4.0, length: 9.0, width: 1.0}}
planner: astar
mission: {{skip_unreachable_after_s: {skip}}}
"""


def _pen_run(limit_s: float, skip: str) -> tuple[dict[str, Any], list[tuple[str, int, float]]]:
    loops: list[Any] = []
    r = simulate(parse_scenario(PEN.format(limit=limit_s, skip=skip)), on_loop=loops.append)
    events = [(e.kind, e.goal_index, e.t_s) for e in loops[0].navigator.mission.events if e.kind != "aligned"]
    return r.summary, events


def test_a_goal_without_a_path_is_skipped_after_the_configured_time_and_the_next_one_is_reached() -> None:
    s, events = _pen_run(60.0, "5")
    assert (s["goals_reached"], s["goals_skipped"], s["goals_total"], s["completed"]) == (1, 1, 2, True)
    kinds = [k for k, _, _ in events]
    assert kinds == ["skipped", "reached"]
    t_skip = events[0][2]
    assert 5.0 <= t_skip <= 5.3  # 5 s after the first failed plan (the first tick with a state, 0.1 s)
    assert s["notes"][0].startswith("goal 1: no path")
    assert s["notes"][1].startswith("goal 1: skipped after 5 s with no path")
    assert s["collisions"] == 0 and s["stops"].get("no_path", 0) >= 1


def test_with_skipping_off_the_goal_without_a_path_holds_the_machine_to_the_time_limit() -> None:
    s, events = _pen_run(12.0, "0")
    assert (s["goals_reached"], s["goals_skipped"], s["completed"]) == (0, 0, False)
    assert events == [] and s["sim_time_s"] == pytest.approx(12.0, abs=0.05)
    assert len(s["notes"]) == 1 and s["distance_m"] < 0.5
