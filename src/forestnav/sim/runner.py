"""Runs a scenario in the simulator: the control loop over the simulated plant, scored against the truth.

Timing: the control tick runs at the profile's control rate (20 Hz by default); the physics,
and the IMU, at 100 Hz; the magnetometer at its rate; GNSS, LiDAR and people detections at
theirs. Sensor samples taken between two ticks reach the navigator at the second tick,
stamped with their own times.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from forestnav.assembly import assemble
from forestnav.config.profile import MachineProfile
from forestnav.core.types import EStop, Measurement, Pose2D, Segment, TrackLevels
from forestnav.coverage.measure import COVERAGE_KEYS, Coverage, run_coverage
from forestnav.loop import ControlLoop
from forestnav.metrics import MetricsRecorder, finite_or_none, holds_forward
from forestnav.navigator import Navigator, Tick
from forestnav.plugins import load_plugins
from forestnav.safety.supervisor import Action
from forestnav.sensing.calibration import MagCalibration
from forestnav.sim.plant import SimulatedPlant, every
from forestnav.sim.scenario import PHYSICS_RATE_HZ, Scenario
from forestnav.sim.sensors import MagConfig

NO_LEVELS = TrackLevels(0, 0)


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
    profile: MachineProfile | None = None  # the profile the navigator was assembled from (plugins, calibration)
    coverage: Coverage | None = None  # what the tool worked (forestnav.coverage.measure): the summary's and figures'


def inverse_mag_calibration(scenario: Scenario) -> MagCalibration:
    """The exact inverse of the simulated distortion: what no field calibration achieves (studies only)."""
    m = scenario.world.sensors.mag
    inv = np.linalg.inv(np.array(m.soft_iron, dtype=float))
    r0, r1, r2 = ((float(row[0]), float(row[1]), float(row[2])) for row in inv)
    return MagCalibration(m.hard_iron_ut, (r0, r1, r2), m.field_ut, method="simulated")


DEFAULT_BOX_CALIBRATION = "lv600_magnetometer.yaml"  # calibrate-mag's fit of the default box (sim/data/README.md)


def installed_mag_calibration(scenario: Scenario, seed: int | None = None) -> MagCalibration:
    """The calibration installed on the simulated box when the profile names none: a field calibration.

    For the default box (the default distortion) it is the packaged file `calibrate-mag` fitted from
    the simulated calibration dance (sim/data/README.md says how it was made); for a box distorted
    otherwise, the same fit is made now, from the dance sampled with the run's own spare stream.
    """
    m = scenario.world.sensors.mag
    d = MagConfig()
    if (m.hard_iron_ut, m.soft_iron, m.field_ut) == (d.hard_iron_ut, d.soft_iron, d.field_ut):
        return _packaged_calibration()
    from forestnav.sim.magcal import fitted_calibration

    seed = scenario.world.seed if seed is None else seed
    rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(6)[5])
    return fitted_calibration(m, scenario.frame.convergence_rad, rng)


@functools.cache
def _packaged_calibration() -> MagCalibration:
    from importlib import resources

    import yaml

    from forestnav.sensing.calibration import mag_calibration_from_dict

    text = (resources.files("forestnav.sim") / "data" / DEFAULT_BOX_CALIBRATION).read_text()
    return mag_calibration_from_dict(yaml.safe_load(text)["magnetometer"], DEFAULT_BOX_CALIBRATION)


def run_profile(
    scenario: Scenario, controller: str | None = None, planner: str | None = None, seed: int | None = None
) -> MachineProfile:
    """The profile a run assembles its navigator from: the scenario's, with the run's plugin choices and the
    compass calibration installed on the simulated box."""
    profile = scenario.profile.with_plugins(controller, planner)
    if profile.magnetometer is None:
        profile = dataclasses.replace(profile, magnetometer=installed_mag_calibration(scenario, seed))
    return profile


def build_navigator(scenario: Scenario, controller: str | None = None, planner: str | None = None) -> Navigator:
    s = scenario.world.start
    return assemble(run_profile(scenario, controller, planner), scenario.mission, start_xy=(s.x_m, s.y_m))


class _ScheduledEStop:
    """The scenario's e-stop presses and resets, as an e-stop input of the loop."""

    def __init__(self, scenario: Scenario) -> None:
        self.world = scenario.world

    def __call__(self, t_s: float) -> tuple[bool, bool]:
        return self.world.estop_pressed_at(t_s), self.world.estop_reset_at(t_s)


class _TruthScorer:
    """The loop's sink that scores each tick against the truth: metrics, invariants and the trace."""

    def __init__(self, plant: SimulatedPlant, scenario: Scenario, on_tick: Any, on_measurements: Any) -> None:
        self.plant = plant
        self.metrics = MetricsRecorder()
        self.trace = Trace()
        self.stop_radius_m = scenario.profile.safety.person_stop_radius_m
        self._on_tick = on_tick
        self._on_measurements = on_measurements
        self._pressed = False
        self.slow_ticks: Counter[str] = Counter()  # ticks the supervisor capped the speed, by reason

    def on_measurements(self, t_s: float, measurements: Sequence[Measurement]) -> None:
        last = measurements[-1]
        self._pressed = last.pressed if isinstance(last, EStop) else False  # the loop's merged e-stop
        if self._on_measurements is not None:
            self._on_measurements(t_s, measurements)

    def on_tick(self, tick: Tick) -> None:
        truth = self.plant.truth(tick.t_s, self.stop_radius_m)
        pose = truth.pose
        unsafe = truth.unsafe or (self._pressed and not (tick.cmd.is_zero and tick.levels == NO_LEVELS))
        held = holds_forward(tick.action, tick.cmd, tick.wanted)
        if tick.action is Action.SLOW and tick.reason is not None:
            self.slow_ticks[tick.reason._value_] += 1
        self.metrics.on_tick(pose, tick.phase, tick.action, tick.reason, tick.segment, truth.clearance_m,
                             truth.person_m, unsafe, held)
        _trace(self.trace, tick, pose, truth.v_mps)
        if self._on_tick is not None:
            self._on_tick(tick, pose)


def simulate(
    scenario: Scenario,
    *,
    controller: str | None = None,
    planner: str | None = None,
    seed: int | None = None,
    on_tick: Any = None,
    on_measurements: Callable[[float, Sequence[Measurement]], None] | None = None,
    estop_source: Callable[[float], tuple[bool, bool]] | None = None,
    on_loop: Callable[[ControlLoop], None] | None = None,
) -> RunResult:
    """Run the scenario to completion or to its duration limit. Deterministic for a given seed.

    `on_measurements(t_s, measurements)` sees what is delivered to the tick at `t_s`, just
    before the navigator does (recorders). `estop_source(t_s) -> (pressed, reset)` is an external
    emergency stop (an operator's button and its reset), OR-ed with the scenario's schedule.
    `on_loop(loop)` is called once before the first tick (to send it commands from elsewhere).

    If the run fails or is interrupted part-way, the summary so far is attached to the
    exception as `partial_result` so that callers can still write it.
    """
    load_plugins()
    wall0 = time.perf_counter()
    seed = scenario.world.seed if seed is None else seed
    profile = run_profile(scenario, controller, planner, seed)
    streams = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(7)]
    plant = SimulatedPlant(scenario, streams)
    start = scenario.world.start
    nav = assemble(profile, scenario.mission, start_xy=(start.x_m, start.y_m))
    scorer = _TruthScorer(plant, scenario, on_tick, on_measurements)
    estops: list[Callable[[float], tuple[bool, bool]]] = [_ScheduledEStop(scenario)]
    if estop_source is not None:
        estops.append(estop_source)
    perception = None
    if plant.point_cloud or plant.camera_frames:
        from forestnav.assembly import build_perception

        perception = build_perception(profile)
        perception.warm_up(plant.point_cloud, detector=False)  # compile before the first tick (frames carry boxes)
    loop = ControlLoop(nav, sources=[plant], actuator=plant, sinks=[scorer], estops=estops, perception=perception)
    if on_loop is not None:
        on_loop(loop)

    dt_phys = 1.0 / PHYSICS_RATE_HZ
    per_tick = every(profile.control_rate_hz)
    max_steps = math.ceil(scenario.world.duration_limit_s * PHYSICS_RATE_HZ)
    metrics = scorer.metrics
    segments = [
        Segment(*a, *b)
        for a, b in zip([(start.x_m, start.y_m), *scenario.mission.waypoints], scenario.mission.waypoints,
                        strict=False)
    ]
    error: BaseException | None = None

    def summary(cov: Coverage | None) -> dict[str, Any]:
        out: dict[str, Any] = {
            "scenario": scenario.name,
            "controller": profile.controller,
            "planner": profile.planner,
            "estimator": profile.estimator,
            "seed": seed,
            "completed": nav.done and not nav.cancelled,
            "goals_reached": nav.mission.goals_reached,
            "goals_total": nav.mission.goals_total,
            "goals_skipped": nav.mission.goals_skipped,  # unreachable for mission.skip_unreachable_after_s
            "collisions": metrics.collisions,
            "min_clearance_m": finite_or_none(metrics.min_clearance_m) if plant.world.obstacles else None,
            **metrics.cte_summary(),
            "distance_m": metrics.distance_m,
            "sim_time_s": plant.step_index * dt_phys,
            "wall_time_s": time.perf_counter() - wall0,
            "min_person_distance_m": finite_or_none(metrics.min_person_distance_m),
            "unsafe_events": metrics.unsafe_events,
            "stops": dict(sorted(metrics.stops.items())),
            # coverage_pct, uncovered_m2, overlap_pct, worked_m2: the contract's next keys (None: not measured)
            **(cov.keys() if cov is not None else dict.fromkeys(COVERAGE_KEYS)),
            "align_timeouts": sum(1 for e in nav.mission.events if e.kind == "align_timeout"),
            "replans": nav.replans,
            "link_bytes_lost": plant.link.bytes_lost if plant.link is not None else None,
            "notes": list(nav.notes),
            "slow_ticks": dict(sorted(scorer.slow_ticks.items())),
            "estimator_rejected": dict(sorted(getattr(nav.estimator, "rejected", {}).items())),
        }
        if perception is not None:
            out["perception"] = perception.summary()
        if error is not None:
            out["error"] = f"{type(error).__name__}: {error}"
        return out

    def result(*, partial: bool = False) -> RunResult:
        try:
            cov = trace_coverage(scenario, profile, scorer.trace)
        except Exception:
            if not partial:
                raise
            cov = None  # a failed run's summary is still written, and its own error is the one raised
        return RunResult(summary(cov), scorer.trace, scenario, segments, profile, cov)

    try:
        while plant.step_index <= max_steps:
            if plant.step_index % per_tick == 0:
                loop.step(plant.step_index * dt_phys)
                if nav.done:
                    break
            plant.advance()
    except BaseException as err:
        error = err
        err.partial_result = result(partial=True)  # type: ignore[attr-defined]
        raise
    return result()


def trace_coverage(scenario: Scenario, profile: MachineProfile, trace: Trace) -> Coverage:
    """The run's coverage: the profile's tool swept along the true path, against the mission's target
    (its area, else the swaths along start -> waypoints) minus the obstacles' keep-outs."""
    s = scenario.world.start
    return run_coverage(
        trace.x_m, trace.y_m, trace.yaw_rad, area=scenario.mission.area,
        line_xy=[(s.x_m, s.y_m), *scenario.mission.waypoints], obstacles=[o.geometry for o in scenario.world.obstacles],
        geometry=profile.geometry, grid=profile.grid_config(),
    )  # fmt: skip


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
