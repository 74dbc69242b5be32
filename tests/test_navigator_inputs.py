"""What the navigator makes of its perception inputs: sensor mounts, and people messages that stop coming."""

from __future__ import annotations

import math
from collections.abc import Sequence

import pytest

from forestnav.assembly import assemble
from forestnav.config.mission import MissionPlan
from forestnav.config.profile import MachineProfile, Mounts, SensorMount
from forestnav.core.types import (
    EStop,
    FixMode,
    Measurement,
    ObstacleBox,
    ObstacleBoxes,
    PersonDetection,
    PersonDetections,
    Pose2D,
    State,
    Twist,
)
from forestnav.navigator import Geometry, Navigator, Tick, _to_body, _to_lidar_axes
from forestnav.safety.supervisor import Action, SafetyConfig, StopReason
from forestnav.sim.runner import simulate
from forestnav.sim.scenario import parse_scenario

DT = 0.05


class FixedPose:
    """A valid, fresh, RTK-fixed estimate at the origin facing east (+x)."""

    def reset(self) -> None:
        pass

    def update(self, now_s: float, measurements: Sequence[Measurement], last_cmd: Twist) -> State:
        return State(now_s, Pose2D(0.0, 0.0, 0.0), 0.0, 0.0, fix_mode=FixMode.RTK_FIXED, last_fix_t_s=now_s,
                     last_heading_t_s=now_s, valid=True)


def navigator(lidar: SensorMount | None = None, camera: SensorMount | None = None,
              safety: SafetyConfig | None = None) -> Navigator:
    mounts = Mounts(lidar=lidar or SensorMount(fwd_m=0.9), camera=camera or SensorMount())
    profile = MachineProfile(mounts=mounts, safety=safety or SafetyConfig())
    nav = assemble(profile, MissionPlan(name="inputs", waypoints=((20.0, 0.0),)), start_xy=(0.0, 0.0))
    nav.estimator = FixedPose()
    return nav


def step(nav: Navigator, t_s: float, boxes: tuple[ObstacleBox, ...] = (),
         people: tuple[PersonDetection, ...] = ()) -> Tick:
    return nav.step(t_s, [ObstacleBoxes(t_s, boxes), PersonDetections(t_s, people), EStop(t_s, False)])


# ---------------------------------------------------------------------- LiDAR mount


def test_boxes_from_an_offset_and_turned_lidar_are_mapped_into_the_body_aligned_lidar_frame() -> None:
    g = Geometry(lidar_fwd_m=0.9, lidar_left_m=0.5, lidar_yaw_rad=math.radians(30.0))
    boxes = (ObstacleBox(4.0, 0.0, 1.0, 0.5, 0.0), ObstacleBox(0.0, -2.0, 2.0, 1.0, math.radians(170.0)))
    a, b = _to_lidar_axes(boxes, g)
    # (4, 0) turned 30 deg left: (4 cos 30, 4 sin 30), then 0.5 m left
    assert (a.x_m, a.y_m) == pytest.approx((2.0 * math.sqrt(3.0), 2.0 + 0.5))
    assert (a.length_m, a.width_m, a.yaw_rad) == pytest.approx((1.0, 0.5, math.radians(30.0)))
    # (0, -2) turned 30 deg left: (2 sin 30, -2 cos 30), then 0.5 m left; 170 + 30 deg wraps to -160 deg
    assert (b.x_m, b.y_m) == pytest.approx((1.0, 0.5 - math.sqrt(3.0)))
    assert (b.length_m, b.width_m, b.yaw_rad) == pytest.approx((2.0, 1.0, math.radians(-160.0)))


def test_the_navigator_keeps_boxes_in_the_body_aligned_lidar_frame() -> None:
    nav = navigator(lidar=SensorMount(fwd_m=0.9, left_m=-0.3, yaw_rad=math.radians(-90.0)))
    step(nav, 0.0, boxes=(ObstacleBox(2.0, 1.0, 1.0, 1.0, 0.0),))
    (box,) = nav._boxes
    # a LiDAR facing right: its x is the body's -y, its y the body's x
    assert (box.x_m, box.y_m, box.yaw_rad) == pytest.approx((1.0, -2.0 - 0.3, math.radians(-90.0)))


def test_a_box_ahead_of_a_lidar_turned_sideways_does_not_stop_the_machine() -> None:
    box = (ObstacleBox(2.0, 0.0, 0.6, 0.6, 0.0),)  # 2 m along the LiDAR's x
    far = SafetyConfig(obstacle_stop_distance_m=3.0)  # the corridor reaches 4.35 m even at a creeping start
    straight = navigator(safety=far)
    turned = navigator(lidar=SensorMount(fwd_m=0.9, yaw_rad=math.radians(90.0)), safety=far)
    a = step(straight, 0.0, boxes=box)
    b = step(turned, 0.0, boxes=box)
    assert (a.action, a.reason) == (Action.STOP, StopReason.OBSTACLE)  # 2.9 m ahead of the centre, in the way
    assert (b.action, b.reason) == (Action.GO, None)  # its near edge 1.7 m left: outside the 0.9 m half corridor


def test_with_a_zero_lidar_mount_the_boxes_pass_through_unchanged() -> None:
    boxes = (ObstacleBox(3.0, 1.0, 1.0, 1.0, 0.2),)
    assert _to_lidar_axes(boxes, Geometry(lidar_fwd_m=1.7)) is boxes  # only left/yaw move them
    nav = navigator()
    msg = ObstacleBoxes(0.0, boxes)
    nav.step(0.0, [msg, PersonDetections(0.0, ()), EStop(0.0, False)])
    assert nav._boxes is msg.boxes
    assert nav.last_obstacles_t_s == 0.0


# ---------------------------------------------------------------------- camera mount


def test_a_detection_in_the_camera_frame_gets_its_range_from_the_reference_point() -> None:
    g = Geometry(camera_fwd_m=1.5, camera_left_m=-0.2, camera_yaw_rad=math.radians(90.0))
    (p,) = _to_body((PersonDetection(3.0, 0.4),), g)
    # a camera looking left: its x is the body's y, its y the body's -x
    assert (p.x_m, p.y_m) == pytest.approx((1.5 - 0.4, -0.2 + 3.0))
    assert p.range_m == pytest.approx(math.hypot(1.1, 2.8))
    people = (PersonDetection(3.0, 0.4),)
    assert _to_body(people, Geometry()) is people  # zero mount: passed through


def test_the_stop_distance_is_measured_from_the_reference_point_not_the_camera() -> None:
    person = (PersonDetection(7.5, 0.0),)  # 7.5 m from the camera; the stop distance is 5 + 2 = 7 m
    at_centre = navigator()
    behind = navigator(camera=SensorMount(fwd_m=-1.0))  # camera 1 m behind the reference point
    a = step(at_centre, 0.0, people=person)
    b = step(behind, 0.0, people=person)
    assert a.action is not Action.STOP
    assert (b.action, b.reason) == (Action.STOP, StopReason.PERSON)  # 6.5 m from the reference point
    (p,) = behind._people
    assert (p.x_m, p.y_m) == pytest.approx((6.5, 0.0))


# ---------------------------------------------------------------------- people messages go stale

SILENT_PEOPLE = """
name: square_people_silent
description: the square, with the person detector silent (connection up, nothing sent) for 3 s from t = 10 s
seed: 1
duration_limit_s: 300
datum: {lat: 40.2033, lon: -8.4103}
start: {x: 0.0, y: 0.0, yaw_deg: 0.0}
waypoints: [[8, 0], [8, 8], [0, 8], [0, 0]]
gnss: {mode: rtk_fixed}
controller: nonlinear
faults:
  silent: [{sensor: people, t_s: 10, duration_s: 3}]
"""


def test_people_messages_that_stop_coming_stop_the_machine_one_tick_after_the_timeout() -> None:
    scenario = parse_scenario(SILENT_PEOPLE)
    timeout_s = scenario.profile.safety.people_timeout_s
    assert timeout_s == 1.0 and scenario.profile.control_rate_hz == 20.0
    people_t: list[float] = []

    def on_measurements(t_s: float, measurements: Sequence[Measurement]) -> None:
        people_t.extend(m.t_s for m in measurements if isinstance(m, PersonDetections))

    result = simulate(scenario, seed=1, on_measurements=on_measurements)
    tr = result.trace
    last = max(t for t in people_t if t < 10.0)  # the detector's last message before the silence
    resumed = min(t for t in people_t if t >= 10.0)
    assert last == pytest.approx(9.9) and resumed == pytest.approx(13.0)  # 10 Hz; silent on [10, 13)

    stale = [i for i, r in enumerate(tr.reason) if r == "stale_people"]
    first = stale[0]
    t_stop = tr.t_s[first]
    assert tr.action[first] == "stop"
    assert timeout_s < t_stop - last <= timeout_s + DT + 1e-9  # within the timeout plus one tick
    assert round((t_stop - last) / DT) == round(timeout_s / DT) + 1 == 21  # latency in ticks
    assert tr.action[first - 1] == "go"  # moving right up to the stop
    assert tr.t_s[first - 1] - last == pytest.approx(timeout_s)  # exactly at the limit is not yet stale
    # held until the first tick that has a people message again, then on
    assert stale == list(range(first, first + len(stale)))
    assert tr.t_s[stale[-1] + 1] == pytest.approx(resumed)
    assert len(stale) == round((resumed - t_stop) / DT) == 41
    assert tr.action[stale[-1] + 1] == "go"
    assert all(v == 0.0 for v in tr.v_cmd_mps[first : stale[-1] + 1])

    s = result.summary
    assert s["completed"] is True and s["goals_reached"] == s["goals_total"] == 4
    assert s["unsafe_events"] == 0
    assert s["stops"].get("stale_people") == 1
