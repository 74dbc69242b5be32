"""Run metrics: cross-track indices, clearance, collisions, goals, distance, stops.

Cross-track error is the distance from the tractor's reference point (true pose in the
simulator) to the closed segment from the previous waypoint (or the start) to the current
goal, sampled every tick while tracking and not stopped.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from forestnav.control.common import distance_to_segment
from forestnav.core.types import Pose2D, Segment, Twist
from forestnav.planning.mission import Phase
from forestnav.safety.supervisor import Action, StopReason


def holds_forward(action: Action, cmd: Twist, wanted: Twist) -> bool:
    """The supervisor refused forward motion this tick while still letting the machine turn."""
    return action is Action.SLOW and cmd.v_mps == 0.0 and wanted.v_mps != 0.0


@dataclass
class StopCounter:
    """Counts stops by reason: a new stop, or a stop whose cause changed, counts once."""

    stops: Counter[str] = field(default_factory=Counter)
    _reason: StopReason | None = None

    def update(self, stopped: StopReason | None) -> bool:
        """This tick's stop reason (None: not stopped); True when it starts a new stop."""
        new = stopped is not None and stopped != self._reason
        if new:
            assert stopped is not None
            self.stops[stopped.value] += 1
        self._reason = stopped
        return new


def cte_summary(cte_m: list[float]) -> dict[str, float | None]:
    """The cross-track indices of the run contract over the sampled errors (None when nothing was sampled)."""
    if not cte_m:
        return {"cte_mean_m": None, "cte_max_m": None, "cte_var_m2": None, "cte_p95_m": None}
    a = np.asarray(cte_m)
    return {
        "cte_mean_m": float(a.mean()),
        "cte_max_m": float(a.max()),
        "cte_var_m2": float(a.var()),
        "cte_p95_m": percentile_linear(a, 95.0),
    }


@dataclass
class MetricsRecorder:
    """Accumulates the run's metrics tick by tick (the `forestnav run --json` contract)."""

    cte_m: list[float] = field(default_factory=list)
    distance_m: float = 0.0
    collisions: int = 0
    min_clearance_m: float = math.inf
    min_person_distance_m: float = math.inf
    unsafe_events: int = 0
    stop_counter: StopCounter = field(default_factory=StopCounter)
    _in_contact: bool = False
    _last_pose: Pose2D | None = None

    @property
    def stops(self) -> Counter[str]:
        return self.stop_counter.stops

    def on_tick(
        self,
        pose: Pose2D,
        phase: Phase,
        action: Action,
        reason: StopReason | None,
        segment: Segment | None,
        clearance_m: float,
        person_distance_m: float,
        unsafe: bool = False,
        held: bool = False,
    ) -> None:
        """`held`: the supervisor refused forward motion this tick while still letting the machine turn."""
        self.unsafe_events += unsafe
        if self._last_pose is not None:
            self.distance_m += math.hypot(pose.x_m - self._last_pose.x_m, pose.y_m - self._last_pose.y_m)
        self._last_pose = pose
        if phase is Phase.TRACK and action is not Action.STOP and segment is not None:
            self.cte_m.append(distance_to_segment(segment, pose.x_m, pose.y_m))
        self.min_clearance_m = min(self.min_clearance_m, clearance_m)
        contact = clearance_m <= 0.0
        if contact and not self._in_contact:
            self.collisions += 1
        self._in_contact = contact
        self.min_person_distance_m = min(self.min_person_distance_m, person_distance_m)
        self.stop_counter.update(reason if action is Action.STOP or held else None)

    def cte_summary(self) -> dict[str, float | None]:
        return cte_summary(self.cte_m)


def percentile_linear(a: np.ndarray, q: float) -> float:
    """np.percentile's default ('linear') method, bit for bit, without its ~14 ms import of numpy.ma."""
    n = a.size
    if n == 0:
        raise ValueError("percentile of an empty array")
    pos = q / 100.0 * (n - 1)
    lo = math.floor(pos)
    hi = min(lo + 1, n - 1)
    part = np.partition(a, (lo, hi))
    x0, x1 = float(part[lo]), float(part[hi])
    t = pos - lo
    diff = x1 - x0
    return x1 - diff * (1.0 - t) if t >= 0.5 else x0 + diff * t  # numpy's _lerp, both branches


def finite_or_none(x: float) -> float | None:
    return x if math.isfinite(x) else None
