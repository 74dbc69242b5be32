"""The supervisor as a pure function: each reason, its order, latches and hold timers."""

from __future__ import annotations

import math

import pytest

from forestnav.core.types import FixMode, ObstacleBox, PersonDetection, Pose2D, State, Twist
from forestnav.safety.supervisor import (
    Action,
    SafetyConfig,
    SafetyInputs,
    SafetyMemory,
    StopReason,
    decide,
    point_in_polygon,
)

CFG = SafetyConfig()
CMD = Twist(0.8, 0.1)


def state(t: float = 10.0, mode: FixMode = FixMode.RTK_FIXED, x: float = 0.0, y: float = 0.0) -> State:
    return State(
        t, Pose2D(x, y, 0.0), 0.8, 0.0, fix_mode=mode, last_fix_t_s=t - 0.05, last_heading_t_s=t - 0.05, valid=True
    )


def inputs(now: float = 10.0, **kw: object) -> SafetyInputs:
    base: dict[str, object] = dict(
        estop_pressed=False,
        reset_requested=False,
        people=(),
        boxes=(),
        last_obstacles_t_s=now - 0.05,
        last_people_t_s=now - 0.05,
        lidar_fwd_m=0.9,
        half_length_m=1.0,
        half_width_m=0.7,
    )
    base.update(kw)
    return SafetyInputs(**base)  # type: ignore[arg-type]


def test_clear_inputs_pass_the_command_through() -> None:
    d, _ = decide(10.0, state(), inputs(), CMD, CFG, SafetyMemory())
    assert (d.action, d.cmd, d.reason) == (Action.GO, CMD, None)


def test_estop_zeroes_the_command_in_the_same_call_and_latches_until_reset() -> None:
    d, mem = decide(10.0, state(), inputs(estop_pressed=True), CMD, CFG, SafetyMemory())
    assert (d.action, d.cmd.v_mps, d.cmd.w_radps, d.reason) == (Action.STOP, 0.0, 0.0, StopReason.ESTOP)
    d, mem = decide(10.05, state(10.05), inputs(10.05), CMD, CFG, mem)  # released, not reset
    assert d.reason is StopReason.ESTOP and mem.estop_latched
    d, mem = decide(10.1, state(10.1), inputs(10.1, estop_pressed=True, reset_requested=True), CMD, CFG, mem)
    assert d.reason is StopReason.ESTOP  # reset while still pressed does nothing
    d, mem = decide(10.15, state(10.15), inputs(10.15, reset_requested=True), CMD, CFG, mem)
    assert d.action is Action.GO and not mem.estop_latched


def test_estop_outranks_every_other_reason() -> None:
    d, _ = decide(
        10.0, State(10.0, Pose2D(0, 0, 0), 0, 0), inputs(estop_pressed=True, link_ok=False), CMD, CFG, SafetyMemory()
    )
    assert d.reason is StopReason.ESTOP


def test_person_inside_the_stop_distance_stops_and_holds() -> None:
    near = (PersonDetection(CFG.person_stop_distance_m - 0.1, 0.0),)
    d, mem = decide(10.0, state(), inputs(people=near), CMD, CFG, SafetyMemory())
    assert (d.action, d.reason) == (Action.STOP, StopReason.PERSON)
    d, mem = decide(11.9, state(11.9), inputs(11.9), CMD, CFG, mem)  # gone, but not for the hold time yet
    assert d.action is Action.STOP
    d, mem = decide(12.05, state(12.05), inputs(12.05), CMD, CFG, mem)
    assert d.action is Action.GO


def test_person_in_the_slow_zone_caps_speed_keeping_curvature() -> None:
    mid = (PersonDetection(0.0, -8.0),)
    d, _ = decide(10.0, state(), inputs(people=mid), CMD, CFG, SafetyMemory())
    assert (d.action, d.reason) == (Action.SLOW, StopReason.PERSON)
    assert d.cmd.v_mps == pytest.approx(CFG.person_slow_speed_mps)
    assert d.cmd.w_radps / d.cmd.v_mps == pytest.approx(CMD.w_radps / CMD.v_mps)


@pytest.mark.parametrize(
    ("field", "reason"),
    [("last_fix_t_s", StopReason.STALE_GNSS), ("last_heading_t_s", StopReason.STALE_HEADING)],
)
def test_stale_inputs_stop(field: str, reason: StopReason) -> None:
    s = state()
    fresh = State(
        s.t_s,
        s.pose,
        s.v_mps,
        s.w_radps,
        fix_mode=s.fix_mode,
        valid=True,
        last_fix_t_s=s.last_fix_t_s,
        last_heading_t_s=s.last_heading_t_s,
    )
    limit = CFG.gnss_timeout_s if field == "last_fix_t_s" else CFG.heading_timeout_s
    ok = State(**{**_fields(fresh), field: 10.0 - limit + 0.01})
    stale = State(**{**_fields(fresh), field: 10.0 - limit - 0.01})
    assert decide(10.0, ok, inputs(), CMD, CFG, SafetyMemory())[0].action is Action.GO
    assert decide(10.0, stale, inputs(), CMD, CFG, SafetyMemory())[0].reason is reason


def _fields(s: State) -> dict[str, object]:
    return {f: getattr(s, f) for f in State.__slots__}  # type: ignore[attr-defined]


def test_stale_obstacle_detections_stop() -> None:
    d, _ = decide(10.0, state(), inputs(last_obstacles_t_s=8.9), CMD, CFG, SafetyMemory())
    assert d.reason is StopReason.STALE_OBSTACLES


def test_lost_rtk_fixed_slows_then_single_fix_stops_after_its_limit() -> None:
    d, mem = decide(10.0, state(mode=FixMode.RTK_FLOAT), inputs(), CMD, CFG, SafetyMemory())
    assert (d.action, d.reason) == (Action.SLOW, StopReason.POOR_FIX)
    assert d.cmd.v_mps == pytest.approx(CFG.degraded_speed_mps)
    d, mem = decide(11.0, state(11.0, FixMode.SINGLE), inputs(11.0), CMD, CFG, mem)
    assert d.action is Action.SLOW
    t = 10.0 + CFG.single_stop_after_s + 0.1
    d, mem = decide(t, state(t, FixMode.SINGLE), inputs(t), CMD, CFG, mem)
    assert d.reason is StopReason.POOR_FIX and d.action is Action.STOP
    d, mem = decide(16.1, state(16.1), inputs(16.1), CMD, CFG, mem)
    assert d.action is Action.GO and mem.degraded_since_s is None


def test_obstacle_in_the_corridor_ahead_stops_but_not_beside_or_behind() -> None:
    ahead = (ObstacleBox(0.5, 0.3, 0.5, 0.5),)
    beside = (ObstacleBox(0.5, 2.0, 0.5, 0.5),)
    behind = (ObstacleBox(-3.5, 0.0, 0.5, 0.5),)
    assert decide(10.0, state(), inputs(boxes=ahead), CMD, CFG, SafetyMemory())[0].reason is StopReason.OBSTACLE
    assert decide(10.0, state(), inputs(boxes=beside), CMD, CFG, SafetyMemory())[0].action is Action.GO
    assert decide(10.0, state(), inputs(boxes=behind), CMD, CFG, SafetyMemory())[0].action is Action.GO


def test_turning_in_place_needs_room_for_the_sweeping_corners() -> None:
    spin = Twist(0.0, 0.4)
    touching = (ObstacleBox(0.5, 0.3, 0.5, 0.5),)  # 1.4 m ahead of the centre: inside the 1.22 m + 0.3 m sweep
    assert decide(10.0, state(), inputs(boxes=touching), spin, CFG, SafetyMemory())[0].reason is StopReason.OBSTACLE
    clear = (ObstacleBox(1.3, 0.0, 0.5, 0.5),)  # 2.2 m ahead: outside the sweep
    assert decide(10.0, state(), inputs(boxes=clear), spin, CFG, SafetyMemory())[0].action is Action.GO
    # blocked ahead but with room: the forward command becomes a turn in place
    d, _ = decide(10.0, state(), inputs(boxes=clear), Twist(0.8, 0.3), CFG, SafetyMemory())
    assert (d.action, d.cmd, d.reason) == (Action.SLOW, Twist(0.0, 0.3), StopReason.OBSTACLE)


def test_stop_distance_grows_with_speed() -> None:
    # sensor 0.9 m ahead of the centre, front 1.0 m: this box's near edge is 0.7 m past the front
    box = (ObstacleBox(0.9, 0.0, 0.2, 0.2),)
    slow, _ = decide(10.0, state(), inputs(boxes=box), Twist(0.2, 0.0), CFG, SafetyMemory())
    fast, _ = decide(10.0, state(), inputs(boxes=box), Twist(0.8, 0.0), CFG, SafetyMemory())
    assert slow.action is Action.GO  # reach 0.35 + 0.75 * 0.2 = 0.5 m
    assert fast.reason is StopReason.OBSTACLE  # reach 0.35 + 0.75 * 0.8 = 0.95 m


def test_after_an_obstacle_stop_a_slow_restart_cannot_creep_closer() -> None:
    box = (ObstacleBox(0.9, 0.0, 0.2, 0.2),)
    d, mem = decide(10.0, state(), inputs(boxes=box), Twist(0.8, 0.0), CFG, SafetyMemory())
    assert d.reason is StopReason.OBSTACLE and mem.obstacle_held
    d, mem = decide(10.05, state(10.05), inputs(10.05, boxes=box), Twist(0.05, 0.0), CFG, mem)
    assert d.reason is StopReason.OBSTACLE  # the slow command alone would pass; the hold does not let it
    d, mem = decide(10.1, state(10.1), inputs(10.1), Twist(0.05, 0.0), CFG, mem)  # the obstacle is gone
    assert d.action is Action.GO and not mem.obstacle_held


def test_geofence_stops_a_command_that_would_leave_the_work_area() -> None:
    fence = ((-5.0, -5.0), (10.0, -5.0), (10.0, 5.0), (-5.0, 5.0))
    inside = state(x=7.0)
    assert decide(10.0, inside, inputs(geofence=fence), Twist(0.5, 0.0), CFG, SafetyMemory())[0].action is Action.GO
    near_edge = state(x=8.5)  # front at 9.5; 0.8 m/s for 1 s would put it at 10.3
    d, _ = decide(10.0, near_edge, inputs(geofence=fence), CMD, CFG, SafetyMemory())
    assert d.reason is StopReason.GEOFENCE


def test_link_loss_stops() -> None:
    assert decide(10.0, state(), inputs(link_ok=False), CMD, CFG, SafetyMemory())[0].reason is StopReason.LINK


def test_point_in_polygon_even_odd() -> None:
    l_shape = ((0, 0), (4, 0), (4, 1), (1, 1), (1, 4), (0, 4))
    assert point_in_polygon(0.5, 3.0, l_shape)
    assert not point_in_polygon(2.0, 2.0, l_shape)
    assert not point_in_polygon(-0.1, 0.5, l_shape)
    assert math.isfinite(CFG.person_stop_distance_m)
