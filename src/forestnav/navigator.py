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
    Engage,
    EStop,
    Imu,
    LinkHealth,
    Measurement,
    MissionUpdate,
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
TURN_ROOM_MARGIN_M = 0.3  # beyond the safety gate's spin circle: box jitter and pose error when the goal is reached


@dataclass(frozen=True)
class Geometry:
    """What the navigator must know of the machine's shape and sensor mounts (body frame).

    LiDAR boxes arrive in the LiDAR's frame, at (lidar_fwd_m, lidar_left_m) turned by lidar_yaw_rad;
    person detections in the camera's frame, likewise. Boxes are kept in a frame at (lidar_fwd_m, 0)
    with the body's axes, which is what the grid and the supervisor take.
    """

    length_m: float = 2.0
    width_m: float = 1.4
    lidar_fwd_m: float = 0.9
    lidar_left_m: float = 0.0
    lidar_yaw_rad: float = 0.0
    camera_fwd_m: float = 0.0
    camera_left_m: float = 0.0
    camera_yaw_rad: float = 0.0


def _to_lidar_axes(boxes: tuple[ObstacleBox, ...], g: Geometry) -> tuple[ObstacleBox, ...]:
    """Boxes from a LiDAR mounted off the centre line or turned, into the body-aligned LiDAR frame."""
    if g.lidar_left_m == 0.0 and g.lidar_yaw_rad == 0.0:
        return boxes
    c, s = math.cos(g.lidar_yaw_rad), math.sin(g.lidar_yaw_rad)
    return tuple(
        ObstacleBox(c * b.x_m - s * b.y_m, s * b.x_m + c * b.y_m + g.lidar_left_m, b.length_m, b.width_m,
                    math.remainder(b.yaw_rad + g.lidar_yaw_rad, 2.0 * math.pi))
        for b in boxes
    )


def _to_body(people: tuple[PersonDetection, ...], g: Geometry) -> tuple[PersonDetection, ...]:
    """Person detections in the camera's frame, into the body frame (ranges from the reference point)."""
    if g.camera_fwd_m == 0.0 and g.camera_left_m == 0.0 and g.camera_yaw_rad == 0.0:
        return people
    c, s = math.cos(g.camera_yaw_rad), math.sin(g.camera_yaw_rad)
    return tuple(
        PersonDetection(g.camera_fwd_m + c * p.x_m - s * p.y_m, g.camera_left_m + s * p.x_m + c * p.y_m)
        for p in people
    )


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
        start_xy: tuple[float, float] | None,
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
        self._link_ok = True  # until an actuator reports otherwise (LinkHealth)
        self._link_reason = ""
        self._engaged = True  # the simulator runs from the first tick; drive and ROS send Engage
        self._estop = False
        self._reset = False
        self._safety_memory = SafetyMemory()
        self._people: tuple[PersonDetection, ...] = ()
        self._people_t: float | None = None
        self._boxes: tuple[ObstacleBox, ...] = ()
        self._boxes_t: float | None = None
        self._last_cmd = ZERO_TWIST
        self.world_map = world_map  # an OccupancyGrid when the planner uses a map
        self._tracker: PathTracker | None = None
        self._planned_goal = -1
        self._map_version_checked = -1
        self._retry_plan_s = -math.inf
        self._no_path: str | None = None
        self._unreachable_since_s: float | None = None  # since when the current goal has had no path
        self.notes: list[str] = []  # one line per thing the run summary should report (moved goals, no path)
        self._note_keys: set[str] = set()
        self.replans = 0
        self.cancelled = False
        self._was_stopped = True

    @property
    def done(self) -> bool:
        return self.mission.phase is Phase.DONE

    @property
    def link_ok(self) -> bool:
        return self._link_ok

    @property
    def engaged(self) -> bool:
        return self._engaged

    @property
    def last_obstacles_t_s(self) -> float | None:
        return self._boxes_t

    @property
    def last_people_t_s(self) -> float | None:
        return self._people_t

    def replace_mission(
        self, waypoints: list[tuple[float, float]], start_xy: tuple[float, float] | None = None
    ) -> None:
        """A new mission from the next tick; its first line starts at the current estimate (or `start_xy`)."""
        self.mission = MissionExecutor(start_xy, waypoints, self.mission_cfg, self.motion)
        self.cancelled = False  # a mission after a cancel can complete
        self._forget_plan()

    def cancel_mission(self) -> None:
        """End the mission here: the machine stops and the navigator reports DONE (not completed)."""
        self.mission.phase = Phase.DONE
        self.cancelled = True
        self._forget_plan()

    def _forget_plan(self) -> None:
        self.controller.reset()
        self.planner.reset()
        self._tracker = None
        self._planned_goal = -1
        self._retry_plan_s = -math.inf
        self._no_path = None
        self._unreachable_since_s = None
        self._note_keys.clear()

    def _take(self, measurements: Sequence[Measurement]) -> None:
        for m in measurements:
            if type(m) is Imu:  # most of every tick's list; nothing here for the navigator
                continue
            if isinstance(m, EStop):
                self._estop = m.pressed
                self._reset = self._reset or m.reset
            elif isinstance(m, PersonDetections):
                self._people = _to_body(m.people, self.geometry)
                self._people_t = m.t_s if self._people_t is None else max(self._people_t, m.t_s)
            elif isinstance(m, ObstacleBoxes):
                self._boxes = _to_lidar_axes(m.boxes, self.geometry)
                self._boxes_t = m.t_s
            elif isinstance(m, LinkHealth):
                self._link_ok = m.ok
                self._link_reason = m.reason
            elif isinstance(m, Engage):
                self._engaged = m.engaged
            elif isinstance(m, MissionUpdate):
                if m.waypoints:
                    self.replace_mission(list(m.waypoints))
                else:
                    self.cancel_mission()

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
                grid.update(m.t_s, sensor, _to_lidar_axes(m.boxes, self.geometry))
        grid.decay(now_s)

    def _plan(self, now_s: float, state: State) -> None:
        if self._planned_goal != self.mission.goal_index:
            self._unreachable_since_s = None  # a new goal: its own unreachable clock
        seg = self._turn_room_segment(self.mission.segment, state)
        self._planned_goal = self.mission.goal_index
        try:
            path = self.planner.plan((state.pose.x_m, state.pose.y_m), seg, self.world_map)
        except (NoPathError, GoalInObstacleError) as err:
            self._tracker = None
            self._no_path = str(err)
            goal = self.mission.goal_index + 1
            self._note(f"{goal}:no_path", f"goal {goal}: no path ({err})")
            self._retry_plan_s = now_s + NO_PATH_RETRY_S
            if self._unreachable_since_s is None:
                self._unreachable_since_s = now_s
            return
        self._unreachable_since_s = None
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
            self._skip_if_unreachable(now_s, x, y)
            return None
        leg = self._tracker.update(x, y)
        seg = self.mission.segment
        end = self._tracker.end
        moved = math.hypot(end[0] - seg.x1_m, end[1] - seg.y1_m) > self.mission_cfg.goal_tolerance_m
        if moved and self._tracker.on_last_leg and arrived(self._tracker.legs[-1], x, y, self.mission_cfg):
            # the goal was moved out of an obstacle: its point counts, and the next line starts here
            self.mission.goal_reached(now_s, (x, y))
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

    def _skip_if_unreachable(self, now_s: float, x_m: float, y_m: float) -> None:
        """Give the current goal up once it has had no path for the mission's skip_unreachable_after_s."""
        after = self.mission_cfg.skip_after_s
        since = self._unreachable_since_s
        if after is None or since is None or now_s - since < after:
            return
        goal = self.mission.goal_index + 1
        self.notes.append(f"goal {goal}: skipped after {now_s - since:.0f} s with no path ({self._no_path})")
        self.mission.skip_goal(now_s, (x_m, y_m))
        self._forget_plan()

    def _turn_room_segment(self, seg: Segment, state: State) -> Segment:
        """The segment to plan along. When its goal lies in an obstacle's safety zone and another waypoint
        follows, the machine must turn there, so the segment ends at the last point before the goal (on the
        line) from which the safety gate lets it turn in place: clear of the grid's obstacle cells, and of
        the LiDAR boxes in view by the gate's spin rule, by its spin radius plus TURN_ROOM_MARGIN_M. Without
        it the machine stopped at the zone's edge facing the obstacle, where the gate forbids both driving on
        and pivoting: it waited there until the time limit. None such point: the segment as it is (the
        planner then moves the goal out of the obstacle itself)."""
        grid = self.world_map
        m = self.mission
        if grid is None or m.goal_index >= m.goals_total - 1 or seg.length_m == 0.0:
            return seg
        if not grid.contains(seg.x1_m, seg.y1_m) or not grid.is_blocked_xy(seg.x1_m, seg.y1_m):
            return seg
        g = self.geometry
        need = math.hypot(0.5 * g.length_m, 0.5 * g.width_m) + self.safety.spin_margin_m + TURN_ROOM_MARGIN_M
        p = state.pose
        c, s = math.cos(p.yaw_rad), math.sin(p.yaw_rad)
        boxes = [
            (p.x_m + c * (b.x_m + g.lidar_fwd_m) - s * b.y_m, p.y_m + s * (b.x_m + g.lidar_fwd_m) + c * b.y_m,
             0.5 * math.hypot(b.length_m, b.width_m))
            for b in self._boxes
        ]  # fmt: skip
        dist = grid.obstacle_distance_m()
        step = 0.5 * grid.resolution_m
        for k in range(1, int(seg.length_m / step) + 1):
            t = 1.0 - k * step / seg.length_m
            x, y = seg.x0_m + t * (seg.x1_m - seg.x0_m), seg.y0_m + t * (seg.y1_m - seg.y0_m)
            if not grid.contains(x, y):
                break
            if dist[grid.world_to_cell(x, y)] < need:
                continue
            if any(math.hypot(bx - x, by - y) - r < need for bx, by, r in boxes):
                continue
            goal = m.goal_index + 1
            self._note(f"{goal}:turn_room", f"goal {goal}: ({seg.x1_m:.2f}, {seg.y1_m:.2f}) m inside an obstacle; "
                       f"stopping {math.hypot(seg.x1_m - x, seg.y1_m - y):.2f} m back along the line at ({x:.2f}, "
                       f"{y:.2f}) m, where the machine can turn to the next waypoint")  # fmt: skip
            return Segment(seg.x0_m, seg.y0_m, x, y)
        return seg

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
        held = not self._engaged
        if held:  # not RUNNING: the mission neither starts nor advances
            phase = self.mission.phase
        else:
            phase = self.mission.update(now_s, state, self.dt_s, moving_allowed=not self._was_stopped)
        reference: Reference | None = None
        no_path = False
        if held or phase is Phase.DONE or not state.valid:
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
            link_ok=self._link_ok,
            last_people_t_s=self._people_t,
        )
        decision, self._safety_memory = decide(now_s, state, inputs, wanted, self.safety, self._safety_memory)
        if no_path and decision.action is not Action.STOP:
            decision = Decision(Action.STOP, ZERO_TWIST, StopReason.NO_PATH)
        elif held and decision.action is not Action.STOP:
            decision = Decision(Action.STOP, ZERO_TWIST, StopReason.PAUSED)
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
