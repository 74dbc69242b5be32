"""Mission executor: the waypoint sequence and, per goal, ALIGN -> TRACK -> REACHED (or SKIPPED).

ALIGN turns in place until the heading is within the align tolerance of the direction
to the goal (or the anti-stuck timeout passes); TRACK follows the segment from the
previous waypoint (or the start) to the goal; the goal is REACHED when the remaining
distance along the segment, or the distance to the goal, is within tolerance.

Two ways on that the navigator decides (it knows the map and the planner):
- a goal the planner moved out of an obstacle counts as reached at the moved point
  (`goal_reached(now_s, at_xy)`), and the next line then starts there, where the machine is,
  not at the waypoint inside the obstacle;
- a goal with no path for `skip_unreachable_after_s` is skipped (`skip_goal`), and the next
  line starts where the machine is. The mission is complete when every goal is reached or
  skipped; `goals_reached` counts the reached ones only, `goals_skipped` the others.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from itertools import pairwise

from forestnav.control.common import MotionConfig, segment_frame
from forestnav.core.angles import angle_diff
from forestnav.core.types import Segment, State


class Phase(enum.Enum):
    ALIGN = "align"
    TRACK = "track"
    DONE = "done"


@dataclass(frozen=True)
class MissionConfig:
    """When a goal counts as reached, and when one that cannot be reached is given up."""

    goal_tolerance_m: float = 0.08  # a goal is reached when this close (or passed along the segment)
    pass_band_m: float = 1.0  # a passed goal counts only if the offset from the line is below this
    # 20 s: twice the 10 s a saturated grid cell takes to fade once unseen, so what passed by (a ghost, a person) has
    # cleared by then and what still closes the way is there to stay
    skip_unreachable_after_s: float | None = 20.0  # a goal with no path this long is skipped; 0 or null: never

    def __post_init__(self) -> None:
        if self.goal_tolerance_m <= 0.0:
            raise ValueError("goal_tolerance_m must be positive")
        s = self.skip_unreachable_after_s
        if s is not None and not (math.isfinite(s) and s >= 0.0):
            raise ValueError(f"skip_unreachable_after_s must be >= 0 s (0 or null: never skip), got {s}")

    @property
    def skip_after_s(self) -> float | None:
        """The skip delay in force: None when skipping is off (0 or null)."""
        s = self.skip_unreachable_after_s
        return s if s else None


@dataclass(frozen=True, slots=True)
class MissionEvent:
    """A mission transition, for the summary and the recorders."""

    kind: str  # "reached", "skipped", "align_timeout", "aligned"
    goal_index: int
    t_s: float


def arrived(seg: Segment, x_m: float, y_m: float, cfg: MissionConfig) -> bool:
    """The segment's end is reached: within tolerance of it, or passed along the segment inside the pass band."""
    if math.hypot(seg.x1_m - x_m, seg.y1_m - y_m) <= cfg.goal_tolerance_m:
        return True
    f = segment_frame(seg, x_m, y_m)
    return f.remaining_m <= cfg.goal_tolerance_m and abs(f.cross_m) <= cfg.pass_band_m


class MissionExecutor:
    """The waypoints and, per goal, the phase. With `start_xy` None the first line starts where the
    machine is at the first valid state (a mission started on the machine, or replaced mid-run)."""

    def __init__(
        self,
        start_xy: tuple[float, float] | None,
        waypoints: list[tuple[float, float]],
        cfg: MissionConfig,
        motion: MotionConfig,
    ) -> None:
        if not waypoints:
            raise ValueError("a mission needs at least one waypoint")
        self.cfg = cfg
        self.motion = motion
        self.waypoints = list(waypoints)
        self.points: list[tuple[float, float]] = []
        self._segments: list[Segment] = []
        if start_xy is not None:
            self._set_start(start_xy)
        self.goal_index = 0
        self.phase = Phase.ALIGN
        self.align_elapsed_s = 0.0
        self.events: list[MissionEvent] = []
        self.skipped: list[int] = []  # indices of the goals skipped as unreachable
        self._started = False

    def _set_start(self, start_xy: tuple[float, float]) -> None:
        self.points = [start_xy, *self.waypoints]
        # built once: the navigator and the metrics read the current segment several times a tick
        self._segments = [Segment(x0, y0, x1, y1) for (x0, y0), (x1, y1) in pairwise(self.points)]

    @property
    def start_xy(self) -> tuple[float, float] | None:
        return self.points[0] if self.points else None

    @property
    def goals_total(self) -> int:
        return len(self.waypoints)

    @property
    def goals_reached(self) -> int:
        """Goals reached (a skipped goal is not)."""
        return self.goal_index - len(self.skipped)

    @property
    def goals_skipped(self) -> int:
        return len(self.skipped)

    @property
    def segment(self) -> Segment:
        segs = self._segments
        if not segs:  # not started: the first goal, as a point
            x, y = self.waypoints[0]
            return Segment(x, y, x, y)
        return segs[min(self.goal_index, len(segs) - 1)]

    def target_yaw(self, state: State) -> float:
        seg = self.segment
        return math.atan2(seg.y1_m - state.pose.y_m, seg.x1_m - state.pose.x_m)

    def update(self, now_s: float, state: State, dt_s: float, moving_allowed: bool) -> Phase:
        """Advance the phase for this tick. `moving_allowed` False (a safety stop) pauses the align timer."""
        if self.phase is Phase.DONE or not state.valid:
            return self.phase
        if not self._started:
            self._started = True
            if not self.points:
                self._set_start((state.pose.x_m, state.pose.y_m))
            self._enter_goal(now_s, state)
        if self.phase is Phase.TRACK and self._reached(state):
            self.events.append(MissionEvent("reached", self.goal_index, now_s))
            self.goal_index += 1
            if self.goal_index >= self.goals_total:
                self.phase = Phase.DONE
                return self.phase
            self._enter_goal(now_s, state)
        if self.phase is Phase.ALIGN:
            if abs(angle_diff(self.target_yaw(state), state.pose.yaw_rad)) <= self.motion.align_tolerance_rad:
                self.events.append(MissionEvent("aligned", self.goal_index, now_s))
                self.phase = Phase.TRACK
            elif self.align_elapsed_s >= self.motion.align_timeout_s:
                self.events.append(MissionEvent("align_timeout", self.goal_index, now_s))
                self.phase = Phase.TRACK
            elif moving_allowed:
                self.align_elapsed_s += dt_s
        return self.phase

    def goal_reached(self, now_s: float, at_xy: tuple[float, float] | None = None) -> None:
        """Count the current goal as reached now (the navigator's call when a planner moved it); with
        `at_xy` (where the machine is) the next line starts there instead of at the waypoint."""
        self._advance(now_s, "reached", at_xy)

    def skip_goal(self, now_s: float, at_xy: tuple[float, float]) -> None:
        """Give the current goal up (unreachable); the next line starts at `at_xy`, where the machine is."""
        if self.phase is not Phase.DONE:
            self.skipped.append(self.goal_index)
        self._advance(now_s, "skipped", at_xy)

    def _advance(self, now_s: float, kind: str, at_xy: tuple[float, float] | None) -> None:
        if self.phase is Phase.DONE:
            return
        self.events.append(MissionEvent(kind, self.goal_index, now_s))
        self.goal_index += 1
        if self.goal_index >= self.goals_total:
            self.phase = Phase.DONE
            return
        if at_xy is not None and self._segments:
            (x0, y0), (x1, y1) = at_xy, self.waypoints[self.goal_index]
            self._segments[self.goal_index] = Segment(float(x0), float(y0), x1, y1)
        self.phase = Phase.ALIGN
        self.align_elapsed_s = 0.0

    def _enter_goal(self, now_s: float, state: State) -> None:
        self.align_elapsed_s = 0.0
        aligned = abs(angle_diff(self.target_yaw(state), state.pose.yaw_rad)) <= self.motion.align_tolerance_rad
        self.phase = Phase.TRACK if aligned else Phase.ALIGN

    def _reached(self, state: State) -> bool:
        return arrived(self.segment, state.pose.x_m, state.pose.y_m, self.cfg)
