"""Runs a scenario in the simulator: world, tractor, sensors, the navigator tick, metrics.

Timing: the control tick runs at the scenario's control rate (20 Hz by default); the
physics, and the IMU, at 100 Hz; the magnetometer at its rate; GNSS, LiDAR and people
detections at theirs. Sensor samples taken between two ticks reach the navigator at the
second tick, stamped with their own times.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from forestnav.actuation.levels import DriveCalibration
from forestnav.control.base import CONTROLLERS, Controller
from forestnav.core.types import EStop, Measurement, Pose2D, Segment, TrackLevels
from forestnav.estimation.base import ESTIMATORS, Estimator, EstimatorSetup
from forestnav.metrics import MetricsRecorder, finite_or_none
from forestnav.navigator import Geometry, Navigator, Tick
from forestnav.planning.base import PLANNERS, Planner
from forestnav.plugins import load_plugins
from forestnav.safety.supervisor import Action, footprint_corners, point_in_polygon
from forestnav.sensing.calibration import MagCalibration
from forestnav.sim.scenario import Scenario
from forestnav.sim.sensors import GnssModel, ImuModel, LidarModel, MagModel, PeopleSensorModel
from forestnav.sim.tractor import TractorModel
from forestnav.sim.world import World

PHYSICS_RATE_HZ = 100.0
MOVING_MPS = 0.05  # the safety invariants count a machine faster than this as moving
NO_LEVELS = TrackLevels(0, 0)
CLEARANCE_HORIZON_M = 50.0  # clearance is reported up to this far; farther obstacles do not matter


@dataclass
class Trace:
    """Per-tick record of a run, for plots and reports."""

    t_s: list[float] = field(default_factory=list)
    x_m: list[float] = field(default_factory=list)
    y_m: list[float] = field(default_factory=list)
    yaw_rad: list[float] = field(default_factory=list)
    est_x_m: list[float] = field(default_factory=list)
    est_y_m: list[float] = field(default_factory=list)
    est_yaw_rad: list[float] = field(default_factory=list)
    v_cmd_mps: list[float] = field(default_factory=list)
    w_cmd_radps: list[float] = field(default_factory=list)
    v_mps: list[float] = field(default_factory=list)
    left_level: list[int] = field(default_factory=list)
    right_level: list[int] = field(default_factory=list)
    phase: list[str] = field(default_factory=list)
    action: list[str] = field(default_factory=list)
    reason: list[str] = field(default_factory=list)
    goal_index: list[int] = field(default_factory=list)
    fix_mode: list[int] = field(default_factory=list)


@dataclass
class RunResult:
    """What a run leaves: the summary, the trace, the scenario and its segments."""

    summary: dict[str, Any]
    trace: Trace
    scenario: Scenario
    segments: list[Segment]


def build_controller(scenario: Scenario, name: str) -> Controller:
    cfg = scenario.controllers.get(name)
    return CONTROLLERS.create(name, scenario.motion, cfg)


def build_planner(scenario: Scenario, name: str) -> Planner:
    cfg = scenario.planners.get(name)
    factory = PLANNERS.factory(name)
    return factory(cfg) if getattr(factory, "config_type", None) is not None else factory()


def installed_mag_calibration(scenario: Scenario) -> MagCalibration:
    """The box is taken as calibrated: the installed correction undoes the simulated distortion."""
    m = scenario.sensors.mag
    inv = np.linalg.inv(np.array(m.soft_iron, dtype=float))
    r0, r1, r2 = ((float(row[0]), float(row[1]), float(row[2])) for row in inv)
    return MagCalibration(m.hard_iron_ut, (r0, r1, r2), m.field_ut, method="simulated")


def build_estimator(scenario: Scenario, name: str) -> Estimator:
    s = scenario.sensors
    setup = EstimatorSetup(
        frame=scenario.frame,
        lever_fwd_m=s.antenna_fwd_m,
        lever_left_m=s.antenna_left_m,
        mag_calibration=installed_mag_calibration(scenario),
        declination_rad=s.mag.declination_rad,
    )
    return ESTIMATORS.create(name, setup)


MAP_FREE_PLANNERS = ("straight",)


def build_world_map(scenario: Scenario, planner: str) -> Any:
    """The occupancy grid a map-based planner plans on (None for the straight planner)."""
    if planner in MAP_FREE_PLANNERS:
        return None
    from forestnav.mapping.grid import GridConfig, OccupancyGrid
    from forestnav.planning.base import warm_up

    warm_up()  # compile or load the planners' kernels now, never inside a control tick
    cfg = GridConfig(half_width_m=0.5 * scenario.tractor.width_m)
    return OccupancyGrid(cfg, center_xy_m=(scenario.start.x_m, scenario.start.y_m))


def build_navigator(scenario: Scenario, controller: str, planner: str) -> Navigator:
    t = scenario.tractor
    drive = scenario.drive
    if drive == DriveCalibration():  # the inverse kinematics use the machine's real gauge unless told
        drive = DriveCalibration(track_gauge_m=t.track_gauge_m)
    return Navigator(
        start_xy=(scenario.start.x_m, scenario.start.y_m),
        waypoints=list(scenario.waypoints),
        estimator=build_estimator(scenario, scenario.estimator),
        controller=build_controller(scenario, controller),
        planner=build_planner(scenario, planner),
        mission=scenario.mission,
        motion=scenario.motion,
        safety=scenario.safety,
        drive=drive,
        geometry=Geometry(t.length_m, t.width_m, scenario.sensors.lidar.mount_fwd_m),
        control_rate_hz=scenario.control_rate_hz,
        geofence=scenario.geofence,
        world_map=build_world_map(scenario, planner),
    )


def _every(rate_hz: float) -> int:
    return max(1, round(PHYSICS_RATE_HZ / rate_hz))


def simulate(
    scenario: Scenario,
    *,
    controller: str | None = None,
    planner: str | None = None,
    seed: int | None = None,
    on_tick: Any = None,
    on_measurements: Callable[[float, Sequence[Measurement]], None] | None = None,
    estop_source: Callable[[float], tuple[bool, bool]] | None = None,
) -> RunResult:
    """Run the scenario to completion or to its duration limit. Deterministic for a given seed.

    `on_measurements(t_s, measurements)` sees what is delivered to the tick at `t_s`, just
    before the navigator does (recorders). `estop_source(t_s) -> (pressed, reset)` is an external
    emergency stop (an operator's button and its reset), OR-ed with the scenario's schedule.

    If the run fails or is interrupted part-way, the summary so far is attached to the
    exception as `partial_result` so that callers can still write it.
    """
    load_plugins()
    wall0 = time.perf_counter()
    controller = controller or scenario.controller
    planner = planner or scenario.planner
    seed = scenario.seed if seed is None else seed
    streams = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(6)]
    frame = scenario.frame
    s = scenario.sensors
    world = World(list(scenario.obstacles), list(scenario.people))
    tractor = TractorModel(scenario.tractor, scenario.start)
    gnss = GnssModel(s, frame, streams[0])
    imu = ImuModel(s.imu, streams[1])
    mag = MagModel(s.mag, frame.convergence_rad, streams[2])
    lidar = LidarModel(s.lidar, world, streams[3])
    people_sensor = PeopleSensorModel(s.people, streams[4])
    nav = build_navigator(scenario, controller, planner)

    dt_phys = 1.0 / PHYSICS_RATE_HZ
    per_tick = _every(scenario.control_rate_hz)
    every_gnss, every_mag = _every(s.gnss_rate_hz), _every(s.mag.rate_hz)
    every_lidar, every_people, every_imu = _every(s.lidar.rate_hz), _every(s.people.rate_hz), _every(s.imu.rate_hz)
    max_steps = math.ceil(scenario.duration_limit_s * PHYSICS_RATE_HZ)
    t_cfg = scenario.tractor
    stop_radius = scenario.safety.person_stop_radius_m
    link_faults = scenario.faults.link_loss
    link = None
    if scenario.serial_link:  # imported here: the wire, protocol and emulator cost ~25 ms of start-up
        from forestnav.sim.link import SimulatedLink

        link = SimulatedLink(0.0, lambda t_s: any(f.active(t_s) for f in link_faults))
    mag_faults = scenario.faults.mag_disturbance
    terrain = scenario.terrain
    flat = terrain.flat
    roll, pitch = terrain.attitude(scenario.start.x_m, scenario.start.y_m, scenario.start.yaw_rad)

    def outside_fence(pose: Pose2D) -> bool:
        assert scenario.geofence is not None
        corners = footprint_corners(pose.x_m, pose.y_m, pose.yaw_rad, 0.5 * t_cfg.length_m, 0.5 * t_cfg.width_m)
        return not all(point_in_polygon(x, y, scenario.geofence) for x, y in corners)

    trace = Trace()
    metrics = MetricsRecorder()
    segments = [
        Segment(*a, *b)
        for a, b in zip(
            [(scenario.start.x_m, scenario.start.y_m), *scenario.waypoints], scenario.waypoints, strict=False
        )
    ]
    pending: list[Measurement] = []
    step = 0
    last_tick: Tick | None = None
    error: BaseException | None = None

    def summary() -> dict[str, Any]:
        sim_time = step * dt_phys
        out: dict[str, Any] = {
            "scenario": scenario.name,
            "controller": controller,
            "planner": planner,
            "estimator": scenario.estimator,
            "seed": seed,
            "completed": nav.done,
            "goals_reached": nav.mission.goals_reached,
            "goals_total": nav.mission.goals_total,
            "collisions": metrics.collisions,
            "min_clearance_m": finite_or_none(metrics.min_clearance_m) if world.obstacles else None,
            **metrics.cte_summary(),
            "distance_m": metrics.distance_m,
            "sim_time_s": sim_time,
            "wall_time_s": time.perf_counter() - wall0,
            "min_person_distance_m": finite_or_none(metrics.min_person_distance_m),
            "unsafe_events": metrics.unsafe_events,
            "stops": dict(sorted(metrics.stops.items())),
            "align_timeouts": sum(1 for e in nav.mission.events if e.kind == "align_timeout"),
            "replans": nav.replans,
            "link_bytes_lost": link.bytes_lost if link is not None else None,
            "notes": list(nav.notes),
        }
        if error is not None:
            out["error"] = f"{type(error).__name__}: {error}"
        return out

    try:
        while step <= max_steps:
            t = step * dt_phys
            if step % per_tick == 0:
                pressed, reset = scenario.estop_pressed_at(t), scenario.estop_reset_at(t)
                if estop_source is not None:
                    ext_pressed, ext_reset = estop_source(t)
                    pressed, reset = pressed or ext_pressed, reset or ext_reset
                pending.append(EStop(t, pressed, reset))
                if on_measurements is not None:
                    on_measurements(t, pending)
                tick = nav.step(t, pending)
                pending = []
                if link is None:
                    tractor.set_levels(tick.levels)
                else:  # through the wire and the microcontroller; its health reaches the next tick
                    nav.link_ok = link.send(tick.levels, t).ok
                    tractor.set_levels(link.applied)
                last_tick = tick
                pose = tractor.pose
                clearance = world.clearance(
                    pose.x_m, pose.y_m, pose.yaw_rad, t_cfg.length_m, t_cfg.width_m, CLEARANCE_HORIZON_M
                )
                person_d = min(
                    (math.hypot(px - pose.x_m, py - pose.y_m) for px, py in world.people_positions(t)),
                    default=math.inf,
                )
                seg = tick.segment
                unsafe = (
                    clearance <= 0.0
                    or (person_d <= stop_radius and abs(tractor.v_mps) > MOVING_MPS)
                    or (pressed and not (tick.cmd.is_zero and tick.levels == NO_LEVELS))
                    or (scenario.geofence is not None and outside_fence(pose))
                )
                held = tick.action is Action.SLOW and tick.cmd.v_mps == 0.0 and tick.wanted.v_mps != 0.0
                metrics.on_tick(pose, tick.phase, tick.action, tick.reason, seg, clearance, person_d, unsafe, held)
                _trace(trace, tick, pose, tractor.v_mps)
                if on_tick is not None:
                    on_tick(tick, pose)
                if nav.done:
                    break
            tractor.step(dt_phys)
            step += 1
            t = step * dt_phys
            if link is not None:
                link.step(t)
                tractor.set_levels(link.applied)  # the watchdog may zero the outputs between ticks
            x, y, yaw = tractor.x_m, tractor.y_m, tractor.yaw_rad
            if not flat:
                prev_roll, prev_pitch = roll, pitch
                roll, pitch = terrain.attitude(x, y, yaw)
            if step % every_imu == 0:
                dt_imu = dt_phys * every_imu
                if flat:
                    pending.append(imu.sample(t, dt_imu, tractor.w_radps, tractor.accel_mps2, tractor.v_mps))
                else:
                    pending.append(imu.sample(t, dt_imu, tractor.w_radps, tractor.accel_mps2, tractor.v_mps, roll,
                                              pitch, (roll - prev_roll) / dt_phys, (pitch - prev_pitch) / dt_phys))
            if step % every_mag == 0:
                if mag_faults:
                    disturbance = next((f.field_ut for f in mag_faults if f.active(t)), (0.0, 0.0, 0.0))
                    mag.set_disturbance(disturbance)
                pending.append(mag.sample(t, dt_phys * every_mag, yaw, roll, pitch))
            if step % every_gnss == 0:
                fix = gnss.sample(t, dt_phys * every_gnss, x, y, yaw, scenario.gnss_mode_at(t))
                if fix is not None:
                    pending.append(fix)
            if step % every_lidar == 0:
                pending.append(lidar.sample(t, dt_phys * every_lidar, x, y, yaw))
            if step % every_people == 0:
                pending.append(people_sensor.sample(t, x, y, yaw, world.people_positions(t)))
    except BaseException as err:
        error = err
        err.partial_result = RunResult(summary(), trace, scenario, segments)  # type: ignore[attr-defined]
        raise
    del last_tick
    return RunResult(summary(), trace, scenario, segments)


def _trace(trace: Trace, tick: Tick, pose: Pose2D, v_mps: float) -> None:
    trace.t_s.append(tick.t_s)
    trace.x_m.append(pose.x_m)
    trace.y_m.append(pose.y_m)
    trace.yaw_rad.append(pose.yaw_rad)
    trace.est_x_m.append(tick.state.pose.x_m)
    trace.est_y_m.append(tick.state.pose.y_m)
    trace.est_yaw_rad.append(tick.state.pose.yaw_rad)
    trace.v_cmd_mps.append(tick.cmd.v_mps)
    trace.w_cmd_radps.append(tick.cmd.w_radps)
    trace.v_mps.append(v_mps)
    trace.left_level.append(tick.levels.left)
    trace.right_level.append(tick.levels.right)
    # _value_ is what Enum.value returns, without the descriptor call (1280 ticks x 3 a run)
    trace.phase.append(tick.phase._value_)
    trace.action.append(tick.action._value_)
    trace.reason.append(tick.reason._value_ if tick.reason is not None else "")
    trace.goal_index.append(tick.goal_index)
    trace.fix_mode.append(int(tick.state.fix_mode))
