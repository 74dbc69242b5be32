"""Bang-bang: rotate towards the goal when outside the band, drive straight inside it, the
thesis's growth limit on the rotation rate, wrap safety, convergence, and what it does when
the safety supervisor refuses its spin in place."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from control_harness import DT_S, drive, offset_from, ref, state

from forestnav.control.bang_bang import CREEP_M, CREEP_SPEED_MPS, STALL_S, BangBangConfig, BangBangController
from forestnav.control.common import MotionConfig
from forestnav.core.types import Pose2D, Segment, State, Twist
from forestnav.sim.runner import simulate
from forestnav.sim.scenario import load_scenario

MOTION = MotionConfig()
EAST = Segment(0, 0, 20, 0)
SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


def make(**kw: object) -> BangBangController:
    return BangBangController(MOTION, BangBangConfig(**kw))  # type: ignore[arg-type]


def first(
    c: BangBangController, x: float, y: float, yaw: float, seg: Segment = EAST, ticks: int = 6
) -> tuple[float, float]:
    tw = c.command(state(x, y, yaw), ref(seg), DT_S)
    for _ in range(ticks - 1):
        tw = c.command(state(x, y, yaw), ref(seg), DT_S)
    return tw.v_mps, tw.w_radps


def test_inside_the_band_it_drives_straight() -> None:
    v, w = first(make(band_m=0.1), 5.0, 0.05, 0.0)
    assert w == 0.0 and v > 0.0


def test_outside_the_band_it_rotates_in_place_towards_the_goal() -> None:
    c = make(band_m=0.1)
    v, w = first(c, 5.0, 1.0, 0.0, ticks=40)
    assert w < 0.0 and v == 0.0  # left of the line: clockwise, standing
    v, w = first(make(band_m=0.1), 5.0, -1.0, 0.0, ticks=40)
    assert w > 0.0 and v == 0.0


def test_outside_the_band_a_rotation_ends_closing_on_the_line_at_the_minimum_angle() -> None:
    c = make(band_m=0.1, aligned_rad=math.radians(1.0), min_closing_rad=math.radians(4.0), rotate_gain_per_s=1.0)
    seg = Segment(0, 0, 100, 0)  # the goal's bearing from 0.5 m off is 0.3 deg from parallel
    yaw = 0.0
    for _ in range(400):
        tw = c.command(state(5.0, 0.5, yaw), ref(seg), DT_S)
        yaw += tw.w_radps * DT_S
        if tw.w_radps == 0.0:
            break
    assert math.degrees(yaw) == pytest.approx(-4.0, abs=1.0)
    # And then it drives on without turning again: closing on the line, no chatter.
    assert all(c.command(state(5.0, 0.5, yaw), ref(seg), DT_S).w_radps == 0.0 for _ in range(5))


def test_outside_the_band_but_closing_on_the_line_it_keeps_driving() -> None:
    v, w = first(make(band_m=0.1, max_heading_error_rad=0.5), 5.0, 0.5, math.radians(-10.0))
    assert w == 0.0 and v > 0.0


def test_rotation_rate_grows_by_at_most_the_step_and_stops_at_the_maximum() -> None:
    c = make(max_yaw_rate_step_radps=0.2, max_yaw_rate_radps=1.0, rotate_gain_per_s=5.0)
    ws = [abs(c.command(state(5.0, 0.0, math.pi / 2), ref(EAST), DT_S).w_radps) for _ in range(10)]
    assert ws[:6] == pytest.approx([0.2, 0.4, 0.6, 0.8, 1.0, 1.0])
    assert max(ws) == pytest.approx(1.0)


def test_rotation_rate_is_proportional_to_the_angle_to_turn() -> None:
    c = make(rotate_gain_per_s=1.0, max_yaw_rate_radps=1.0, min_yaw_rate_radps=0.1)
    for _ in range(20):
        w = c.command(state(5.0, 0.0, -0.5), ref(EAST), DT_S).w_radps
    # Bearing to the goal from (5, 0) is 0, so 0.5 rad to turn at 1/s.
    assert w == pytest.approx(0.5)


def test_turns_the_short_way_across_the_pi_wrap() -> None:
    west = Segment(20, 0, 0, 0)
    assert first(make(), 10.0, 0.0, math.radians(-170.0), west)[1] < 0.0
    assert first(make(), 10.0, 0.0, math.radians(170.0), west)[1] > 0.0


def test_converges_towards_the_line_and_reaches_the_goal_within_the_band() -> None:
    seg = Segment(0, 0, 30, 0)
    c = make(band_m=0.1)
    d = drive(c, seg, 0.0, 1.0, 0.0, stop_along_m=29.9)
    assert d.x_m[-1] > 29.5
    assert abs(offset_from(seg, d.x_m[-1], d.y_m[-1])) < 0.1
    rotations = sum(1 for a, b in zip(d.cmds, d.cmds[1:], strict=False) if a.w_radps == 0.0 and b.w_radps != 0.0)
    assert 1 <= rotations <= 3


def test_respects_its_yaw_rate_and_speed_limits() -> None:
    c = make()
    for k in range(300):
        tw = c.command(state(5.0, 0.5 * math.sin(k / 20), k * 0.05), ref(EAST), DT_S)
        assert 0.0 <= tw.v_mps <= MOTION.cruise_speed_mps
        assert abs(tw.w_radps) <= c.cfg.max_yaw_rate_radps + 1e-12


# A spin the safety supervisor refuses (no room to turn in place beside an obstacle). The loop below
# stands in for the navigator and supervisor: a refused command leaves the machine where it is and,
# like the navigator after every stopped tick, resets the controller.


@dataclass
class Held:
    """What the machine did, tick by tick, under a supervisor that refuses some commands."""

    t_s: list[float] = field(default_factory=list)
    x_m: list[float] = field(default_factory=list)
    yaw_rad: list[float] = field(default_factory=list)
    cmds: list[Twist] = field(default_factory=list)
    moved: list[bool] = field(default_factory=list)

    def creeping(self) -> list[bool]:
        """Ticks that commanded a straight creep (forward speed, no yaw rate)."""
        return [tw.v_mps > 0.0 and tw.w_radps == 0.0 for tw in self.cmds]


def run_held(
    c: BangBangController,
    refuse: Callable[[Twist, float], bool],
    yaw: float,
    seconds: float,
    seg: Segment = EAST,
    t0_s: float = 0.0,
) -> Held:
    """Unicycle from (5, 0); `refuse(cmd, x_m)` says whether the supervisor stops the command there."""
    out = Held()
    x, y = 5.0, 0.0
    for k in range(round(seconds / DT_S)):
        t = t0_s + k * DT_S
        s = State(t, Pose2D(x, y, yaw), 0.0, 0.0, valid=True, last_fix_t_s=t, last_heading_t_s=t)
        tw = c.command(s, ref(seg), DT_S)
        stopped = refuse(tw, x)
        if stopped:
            c.reset()  # the navigator restarts the rate limiters after a stopped tick
        else:
            x += tw.v_mps * math.cos(yaw) * DT_S
            y += tw.v_mps * math.sin(yaw) * DT_S
            yaw = math.remainder(yaw + tw.w_radps * DT_S, 2 * math.pi)
        out.t_s.append(t)
        out.x_m.append(x)
        out.yaw_rad.append(yaw)
        out.cmds.append(tw)
        out.moved.append(not stopped)
    return out


def spin_refused(tw: Twist, _x_m: float) -> bool:
    return tw.v_mps == 0.0 and tw.w_radps != 0.0  # room_to_spin is False: every spin in place is stopped


def test_a_refused_spin_gives_way_to_a_straight_creep_after_the_stall_time() -> None:
    # Facing 60 deg left of an eastward line, beside something that leaves no room to spin.
    h = run_held(make(), spin_refused, math.radians(60.0), seconds=3.0)
    creeping = h.creeping()
    assert any(creeping), "it only ever asked for the refused spin"
    first = creeping.index(True)
    assert h.t_s[first] == pytest.approx(STALL_S, abs=2 * DT_S)
    assert all(tw.v_mps == 0.0 and tw.w_radps < 0.0 for tw in h.cmds[:first])  # it did try the spin first
    assert all(tw.v_mps <= CREEP_SPEED_MPS for tw in h.cmds)
    assert h.x_m[-1] - 5.0 > 0.2  # and the machine got away from where it stood


def test_after_creeping_its_distance_it_tries_the_spin_again_and_aligns_where_there_is_room() -> None:
    # The obstacle is behind: 0.3 m further on there is room to spin.
    def refuse(tw: Twist, x_m: float) -> bool:
        return spin_refused(tw, x_m) and x_m < 5.0 + 0.3 * math.cos(math.radians(60.0))

    c = make()
    h = run_held(c, refuse, math.radians(60.0), seconds=12.0)
    first = h.creeping().index(True)
    again = next(k for k in range(first, len(h.cmds)) if h.cmds[k].w_radps != 0.0)
    assert (h.x_m[again - 1] - 5.0) / math.cos(math.radians(60.0)) == pytest.approx(CREEP_M, abs=0.02)
    aligned = next(k for k in range(again, len(h.cmds)) if h.cmds[k].w_radps == 0.0)
    assert all(h.moved[again:aligned])  # there was room now: one spin turned it, with no other creep
    assert abs(h.yaw_rad[aligned]) < math.radians(5.0) and abs(h.yaw_rad[-1]) < math.radians(5.0)
    assert c.mode.value == "forward" and h.cmds[-1].w_radps == 0.0 and h.cmds[-1].v_mps > CREEP_SPEED_MPS


def test_a_held_creep_goes_back_to_the_spin_and_the_two_alternate() -> None:
    # Nothing may move at all (an obstacle ahead too): spin 1 s, creep 1 s, spin 1 s, ...
    h = run_held(make(), lambda tw, x: not tw.is_zero, math.radians(60.0), seconds=4.5)
    creeping = h.creeping()
    switches = [h.t_s[k] for k in range(1, len(creeping)) if creeping[k] != creeping[k - 1]]
    assert switches == pytest.approx([STALL_S, 2 * STALL_S, 3 * STALL_S, 4 * STALL_S], abs=2 * DT_S)
    assert not any(h.moved)


def test_a_spin_that_turns_is_never_taken_for_a_held_one() -> None:
    # Room to spin: a 150 deg rotation takes several STALL_S, and no creep interrupts it.
    h = run_held(make(), lambda tw, x: False, math.radians(150.0), seconds=8.0)
    done = next(k for k, tw in enumerate(h.cmds) if tw.v_mps > 0.0)
    assert h.t_s[done] > 2 * STALL_S
    assert all(tw.w_radps < 0.0 for tw in h.cmds[:done])
    assert abs(h.yaw_rad[done]) <= math.radians(2.5)


def test_the_watch_starts_afresh_after_a_gap_in_the_ticks() -> None:
    # Held 0.9 s, then not called for 5 s (the mission aligned at a waypoint): the stall clock restarts.
    c = make()
    assert not any(run_held(c, spin_refused, math.radians(60.0), seconds=0.9).creeping())
    later = run_held(c, spin_refused, math.radians(60.0), seconds=2.0, t0_s=6.0)
    assert later.t_s[later.creeping().index(True)] == pytest.approx(6.0 + STALL_S, abs=2 * DT_S)


def test_completes_three_obstacles_right_where_the_spin_beside_the_third_obstacle_is_refused() -> None:
    # D* Lite, seed 2 stopped for good 8.7 m in, A* seed 2 (the obstacle matrix's cell) 23.7 m in.
    s = simulate(
        load_scenario(SCENARIOS / "three_obstacles_right.yaml"), controller="bang_bang", planner="dstar_lite", seed=2
    ).summary
    assert (s["completed"], s["goals_reached"], s["collisions"]) == (True, 1, 0)
    assert s["min_clearance_m"] > 0.5
