"""Stanley: side and wrap of the correction, the steering law's numbers, convergence, limits, and the
corners of a detour round obstacles (pivoting at the steering limit, the next piece past a vertex)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from control_harness import DT_S, drive, offset_from, ref, settled_w, state

from forestnav.actuation.levels import DriveCalibration, twist_to_levels
from forestnav.control.common import MotionConfig
from forestnav.control.stanley import StanleyConfig, StanleyController, front_piece
from forestnav.core.types import Reference, Segment, State, Twist
from forestnav.sim.runner import simulate
from forestnav.sim.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"

MOTION = MotionConfig()
EAST = Segment(0, 0, 20, 0)


def make(**kw: object) -> StanleyController:
    return StanleyController(MOTION, StanleyConfig(**kw))  # type: ignore[arg-type]


def test_turns_right_when_left_of_the_line_and_left_when_right() -> None:
    assert settled_w(make(), 5.0, 0.3, 0.0, EAST) < -0.05
    assert settled_w(make(), 5.0, -0.3, 0.0, EAST) > 0.05


def test_turns_the_short_way_across_the_pi_wrap() -> None:
    west = Segment(20, 0, 0, 0)
    assert settled_w(make(), 10.0, 0.0, math.radians(-179.0), west) < 0.0
    assert settled_w(make(), 10.0, 0.0, math.radians(179.0), west) > 0.0
    assert settled_w(make(), 10.0, -0.3, math.pi, west) < -0.05  # south of a westward line is its left


def test_steering_is_heading_error_plus_the_atan_of_the_front_offset() -> None:
    c = make(gain_k_per_s=2.0, softening_mps=0.5, wheelbase_m=1.0, integral_gain_rad_per_m_s=0.0)
    yaw = math.radians(5.0)
    c.command(state(3.0, 0.2, yaw, v=0.5), ref(EAST), DT_S)
    front_offset = 0.2 + 1.0 * math.sin(yaw)
    expected = -yaw - math.atan(2.0 * front_offset / (0.5 + 0.5))
    assert c.steer_rad == pytest.approx(expected, rel=1e-9)


def test_steering_is_clamped_to_the_axle_limit() -> None:
    c = make(max_steer_rad=math.radians(20.0))
    c.command(state(3.0, 5.0, 0.0), ref(EAST), DT_S)
    assert c.steer_rad == pytest.approx(-math.radians(20.0))


def test_converges_on_a_straight_line_from_an_offset() -> None:
    seg = Segment(0, 0, 60, 0)
    d = drive(make(), seg, 0.0, -1.0, 0.0)
    assert d.x_m[-1] > 50.0
    tail = [abs(offset_from(seg, x, y)) for x, y in zip(d.x_m, d.y_m, strict=True) if x > 30.0]
    assert max(tail) < 0.01


def test_converges_on_a_northward_line_from_a_heading_error() -> None:
    seg = Segment(0, 0, 0, 40)
    d = drive(make(), seg, 0.5, 0.0, math.radians(100.0))
    assert abs(offset_from(seg, d.x_m[-1], d.y_m[-1])) < 0.01


def test_respects_speed_and_yaw_rate_limits() -> None:
    c = make()
    prev_v = prev_w = 0.0
    for _ in range(200):
        tw = c.command(state(5.0, 3.0, math.pi / 2, v=0.8), ref(EAST), DT_S)
        assert 0.0 <= tw.v_mps <= MOTION.cruise_speed_mps
        assert abs(tw.w_radps) <= MOTION.max_yaw_rate_radps + 1e-12
        assert tw.v_mps - prev_v <= MOTION.max_accel_mps2 * DT_S + 1e-12
        assert abs(tw.w_radps - prev_w) <= MOTION.max_yaw_accel_radps2 * DT_S + 1e-12
        prev_v, prev_w = tw.v_mps, tw.w_radps


def test_a_tight_arc_slows_but_does_not_stall() -> None:
    c = make()
    v = 0.0
    for _ in range(200):
        v = c.command(state(5.0, 3.0, math.pi / 2, v=v), ref(EAST), DT_S).v_mps
    assert 0.05 < v < 0.5 * MOTION.cruise_speed_mps


# --- Round obstacles: the detour's corners (the issue of the failed obstacle scenarios). ---

GAUGE_M = DriveCalibration().track_gauge_m
L_PATH = ((0.0, 0.0), (6.0, 0.0), (6.0, -6.0))  # east, then a right-angle turn south


def settled_w_twist(c: StanleyController, st: State, reference: Reference, ticks: int = 20) -> Twist:
    """The command after a few ticks at a fixed state (past the yaw-acceleration ramp)."""
    tw = Twist(0.0, 0.0)
    for _ in range(ticks):
        tw = c.command(st, reference, DT_S)
    return tw


def test_at_the_steering_limit_the_inner_track_runs_backwards_so_the_machine_pivots() -> None:
    c = make()
    tw = settled_w_twist(c, state(3.0, 0.0, math.pi / 2, v=0.3), ref(EAST))
    assert c.steer_rad == pytest.approx(-c.cfg.max_steer_rad)
    assert abs(tw.w_radps) * 0.5 * GAUGE_M > tw.v_mps > 0.0  # the arc is inside the inner track
    levels = twist_to_levels(tw, DriveCalibration())
    assert levels.left > 0 > levels.right  # a right pivot: left track forward, right track back


def test_a_saturated_turn_at_end_speed_still_gives_the_tracks_different_levels() -> None:
    # Past the goal, 1.4 m left of the line: the old 35° limit's arc gave both tracks level 82, and
    # the machine drove straight on (the stronger right track even turned it left, away from the line).
    c = make()
    tw = settled_w_twist(c, state(30.2, 1.4, math.radians(11.0), v=0.1), ref(Segment(26, 0, 30, 0)))
    levels = twist_to_levels(tw, DriveCalibration())
    assert tw.w_radps < 0.0
    assert levels.left - levels.right >= 100  # counter-rotating, not the same level on both tracks


def test_outside_a_right_angle_corner_the_front_axle_takes_the_next_piece() -> None:
    # (7, 0) is 1 m from the vertex (6, 0) on both pieces; the tie must not keep the piece behind.
    index, frame = front_piece(L_PATH, 7.0, 0.0, 0)
    assert index == 1
    assert frame.yaw_rad == pytest.approx(-math.pi / 2)
    assert frame.cross_m == pytest.approx(1.0)  # east of a southward piece is its left
    index, frame = front_piece(L_PATH, 5.0, 0.1, 0)
    assert (index, frame.cross_m) == (0, pytest.approx(0.1))  # before the vertex: still the first piece


def test_turns_a_right_angle_corner_of_a_planned_path_without_running_past_it() -> None:
    c = make()
    x = y = yaw = v = 0.0
    xs: list[float] = []
    for _ in range(1200):
        leg = Segment(0, 0, 6, 0) if x < 5.6 and y > -0.4 else Segment(6, 0, 6, -6)
        tw = c.command(state(x, y, yaw, v), Reference(leg, L_PATH, goal_tolerance_m=0.08), DT_S)
        v = tw.v_mps
        x += v * math.cos(yaw) * DT_S
        y += v * math.sin(yaw) * DT_S
        yaw = math.remainder(yaw + tw.w_radps * DT_S, 2 * math.pi)
        xs.append(x)
        if y < -5.0:
            break
    assert y < -5.0  # it went down the second piece
    assert max(xs) < 6.05  # and never ran more than 5 cm past the corner (the old one drove on east)
    assert abs(x - 6.0) < 0.02


@pytest.mark.parametrize("planner", ["dstar_lite", "bug", "vector_field"])
@pytest.mark.parametrize("name", ["three_obstacles_right", "three_obstacles_left", "complex"])
def test_goes_round_the_obstacles_with_every_map_planner(name: str, planner: str) -> None:
    # A* is the scenarios' own planner: tests/sim/test_controller_obstacle_matrix.py runs it.
    s = simulate(load_scenario(SCENARIOS / f"{name}.yaml"), controller="stanley", planner=planner, seed=1).summary
    assert s["completed"] is True, (s["goals_reached"], s["distance_m"], s["stops"])
    assert (s["goals_reached"], s["collisions"]) == (s["goals_total"], 0)
    assert s["min_clearance_m"] >= 0.5
