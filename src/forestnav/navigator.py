"""The whole control tick: estimation -> mission -> control -> safety -> actuation.

`Navigator.step(now_s, measurements)` holds no thread and reads no clock: the simulator
calls it as fast as it can and a ROS timer callback can call the same method.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from forestnav.actuation.levels import DriveCalibration, twist_to_levels
from forestnav.control.base import Controller
from forestnav.control.common import MotionConfig, align_command
from forestnav.core.errors import GoalInObstacleError, NoPathError
from forestnav.core.types import (
    ZERO_TWIST,
    EStop,
    Imu,
    Measurement,
    ObstacleBox,
    ObstacleBoxes,
    PersonDetection,
    PersonDetections,
    Pose2D,
    Reference,
    Segment,
    State,
    TrackLevels,
    Twist,
)
from forestnav.estimation.base import Estimator
from forestnav.planning.base import Planner
from forestnav.planning.mission import MissionConfig, MissionExecutor, Phase, arrived
from forestnav.planning.path import PathTracker
from forestnav.safety.supervisor import (
    Action,
    Decision,
    SafetyConfig,
    SafetyInputs,
    SafetyMemory,
    StopReason,
    decide,
)

NO_PATH_RETRY_S = 1.0  # with no path, try again this often (ghosts decay, people move)


@dataclass(frozen=True)
class Geometry:
    """What the navigator must know of the machine's shape and sensor mounts (body frame)."""

    length_m: float = 2.0
    width_m: float = 1.4
    lidar_fwd_m: float = 0.9


@dataclass(frozen=True, slots=True)
class Tick:
    """Everything decided in one tick; the runner and recorders read it, nothing feeds back."""

    t_s: float
    action: Action
    cmd: Twist
    reason: StopReason | None
    levels: TrackLevels
    phase: Phase
    goal_index: int
    state: State
    reference: Reference | None  # what the controller tracks (a leg of the planned path)
    wanted: Twist  # the command before the safety gate
    segment: Segment | None = None  # the waypoint-to-waypoint line cross-track error is scored against


class Navigator:
    def __init__(
        self,
        *,
        start_xy: tuple[float, float],
        waypoints: list[tuple[float, float]],
        estimator: Estimator,
        controller: Controller,
        planner: Planner,
        mission: MissionConfig,
        motion: MotionConfig,
        safety: SafetyConfig,
        drive: DriveCalibration,
        geometry: Geometry,
        control_rate_hz: float = 20.0,
        geofence: tuple[tuple[float, float], ...] | None = None,
        world_map: Any = None,
    ) -> None:
        self.estimator = estimator
        self.controller = controller
        self.planner = planner
        self.mission = MissionExecutor(start_xy, waypoints, mission, motion)
        self.mission_cfg = mission
        self.motion = motion
        self.safety = safety
        self.drive = drive
        self.geometry = geometry
        self.dt_s = 1.0 / control_rate_hz
        self.geofence = geofence
        self.link_ok = True  # set by the actuation adapter each tick (serial link health)
        self._estop = False
        self._reset = False
        self._safety_memory = SafetyMemory()
        self._people: tuple[PersonDetection, ...] = ()
        self._boxes: tuple[ObstacleBox, ...] = ()
        self._boxes_t: float | None = None
        self._last_cmd = ZERO_TWIST
        self.world_map = world_map  # an OccupancyGrid when the planner uses a map
        self._tracker: PathTracker | None = None
        self._planned_goal = -1
        self._map_version_checked = -1
        self._retry_plan_s = -math.inf
        self._no_path: str | None = None
        self.notes: list[str] = []  # one line per thing the run summary should report (moved goals, no path)
        self._note_keys: set[str] = set()
        self.replans = 0
        self._was_stopped = True

    @property
    def done(self) -> bool:
        return self.mission.phase is Phase.DONE

    def _take(self, measurements: Sequence[Measurement]) -> None:
        for m in measurements:
            if type(m) is Imu:  # most of every tick's list; nothing here for the navigator
                continue
            if isinstance(m, EStop):
                self._estop = m.pressed
                self._reset = self._reset or m.reset
            elif isinstance(m, PersonDetections):
                self._people = m.people
            elif isinstance(m, ObstacleBoxes):
                self._boxes = m.boxes
                self._boxes_t = m.t_s

    def _note(self, key: str, text: str) -> None:
        """Keep the first note of each kind per goal: replanning repeats them with other numbers."""
        if text and key not in self._note_keys:
            self._note_keys.add(key)
            self.notes.append(text)

    def _update_map(self, now_s: float, state: State, measurements: Sequence[Measurement]) -> None:
        grid = self.world_map
        if grid is None or not state.valid:
            return
        p = state.pose
        c, s = math.cos(p.yaw_rad), math.sin(p.yaw_rad)
        sensor = Pose2D(p.x_m + self.geometry.lidar_fwd_m * c, p.y_m + self.geometry.lidar_fwd_m * s, p.yaw_rad)
        for m in measurements:
            if isinstance(m, ObstacleBoxes):
                grid.update(m.t_s, sensor, m.boxes)
        grid.decay(now_s)

    def _plan(self, now_s: float, state: State) -> None:
        seg = self.mission.segment
        self._planned_goal = self.mission.goal_index
        try:
            path = self.planner.plan((state.pose.x_m, state.pose.y_m), seg, self.world_map)
        except (NoPathError, GoalInObstacleError) as err:
            self._tracker = None
            self._no_path = str(err)
            goal = self.mission.goal_index + 1
            self._note(f"{goal}:no_path", f"goal {goal}: no path ({err})")
            self._retry_plan_s = now_s + NO_PATH_RETRY_S
            return
        if self.planner.last_note:
            goal = self.mission.goal_index + 1
            kind = self.planner.last_note.split(";")[0].split(" m ")[-1]  # the note's wording without its numbers
            self._note(f"{goal}:{kind}", f"goal {goal}: {self.planner.last_note}")
        self._no_path = None
        self._tracker = PathTracker(path)
        self._map_version_checked = getattr(self.world_map, "occupancy_version", -1)

    def _reference_for(self, now_s: float, state: State) -> Reference | None:
        x, y = state.pose.x_m, state.pose.y_m
        if self._planned_goal != self.mission.goal_index:
            self.controller.reset()
            self._plan(now_s, state)
        elif self._tracker is None:
            if now_s >= self._retry_plan_s:
                self._plan(now_s, state)
        elif self.world_map is not None and self.world_map.occupancy_version != self._map_version_checked:
            self._map_version_checked = self.world_map.occupancy_version
            clearance = self.world_map.path_clearance_m(self._tracker.remaining_path(x, y))
            if clearance < self.world_map.config.inflation_radius_m:  # the path now crosses a safety zone
                self.replans += 1
                self._plan(now_s, state)
        if self._tracker is None:
            return None
        leg = self._tracker.update(x, y)
        seg = self.mission.segment
        end = self._tracker.end
        moved = math.hypot(end[0] - seg.x1_m, end[1] - seg.y1_m) > self.mission_cfg.goal_tolerance_m
        if moved and self._tracker.on_last_leg and arrived(self._tracker.legs[-1], x, y, self.mission_cfg):
            self.mission.goal_reached(now_s)  # the planner moved the goal out of an obstacle: its point counts
        extras = {}
        ahead = self._obstacle_ahead_m()
        if ahead is not None:
            extras["obstacle_distance_m"] = ahead  # for controllers that slow near obstacles (Nav2 RPP)
        return Reference(
            segment=leg,
            path=tuple(self._tracker.path),
            goal_tolerance_m=self.mission_cfg.goal_tolerance_m,
            final=self._tracker.on_last_leg,
            extras=extras,
        )

    def _obstacle_ahead_m(self) -> float | None:
        """Distance from the machine's front to the nearest LiDAR box ahead of it (None when there is none)."""
        g = self.geometry
        front = 0.5 * g.length_m
        best: float | None = None
        for b in self._boxes:
            bx = b.x_m + g.lidar_fwd_m
            if bx <= 0.0:
                continue  # beside or behind: not in the way of forward travel
            d = max(0.0, math.hypot(bx, b.y_m) - 0.5 * math.hypot(b.length_m, b.width_m) - front)
            best = d if best is None else min(best, d)
        return best

    @property
    def estop_latched(self) -> bool:
        return self._safety_memory.estop_latched

    def step(self, now_s: float, measurements: Sequence[Measurement]) -> Tick:
        self._reset = False
        self._take(measurements)
        state = self.estimator.update(now_s, measurements, self._last_cmd)
        self._update_map(now_s, state, measurements)
        phase = self.mission.update(now_s, state, self.dt_s, moving_allowed=not self._was_stopped)
        reference: Reference | None = None
        no_path = False
        if phase is Phase.DONE or not state.valid:
            wanted = ZERO_TWIST
        elif phase is Phase.ALIGN:
            wanted = align_command(state.pose.yaw_rad, self.mission.target_yaw(state), self.motion)
        else:
            reference = self._reference_for(now_s, state)
            phase = self.mission.phase  # a moved goal may have just been reached
            if reference is None or phase is not Phase.TRACK:
                wanted = ZERO_TWIST
                no_path = reference is None and phase is Phase.TRACK
            else:
                if self._was_stopped:
                    self.controller.reset()  # restart the rate limiters from rest after a stop
                wanted = self.controller.command(state, reference, self.dt_s)
        inputs = SafetyInputs(
            estop_pressed=self._estop,
            reset_requested=self._reset,
            people=self._people,
            boxes=self._boxes,
            last_obstacles_t_s=self._boxes_t,
            lidar_fwd_m=self.geometry.lidar_fwd_m,
            half_length_m=0.5 * self.geometry.length_m,
            half_width_m=0.5 * self.geometry.width_m,
            geofence=self.geofence,
            link_ok=self.link_ok,
        )
        decision, self._safety_memory = decide(now_s, state, inputs, wanted, self.safety, self._safety_memory)
        if no_path and decision.action is not Action.STOP:
            decision = Decision(Action.STOP, ZERO_TWIST, StopReason.NO_PATH)
        cmd = decision.cmd  # ZERO_TWIST when DONE: `wanted` was zero already
        self._was_stopped = decision.action is Action.STOP
        self._last_cmd = cmd
        levels = twist_to_levels(cmd, self.drive)
        return Tick(
            t_s=now_s,
            action=decision.action,
            cmd=cmd,
            reason=decision.reason,
            levels=levels,
            phase=phase,
            goal_index=self.mission.goal_index,
            state=state,
            reference=reference,  # None while aligning, stopped without a path, or done
            wanted=wanted,
            segment=self.mission.segment if phase is not Phase.DONE else None,
        )
