"""The thesis's bang-bang line follower (§5.1.1): rotate to face the goal, drive straight,
rotate again when the tractor leaves a band around the line.

Two states. ROTATE turns in place with a yaw rate proportional to the angle still to turn,
whose growth is limited per tick (the thesis: increment at most 0.2, value at most 1.0);
FORWARD drives with no yaw rate at the trapezoidal speed. Being outside the band without
closing on the line, or pointing too far off the goal, sends it back to ROTATE. Outside the
band the target is the goal's bearing but never closer to parallel than `min_closing_rad`,
so that a rotation always ends closing on the line (on a 30 m line the goal's bearing from
10 cm off is 0.2° from parallel, and the tractor would drift on without returning).

A rotation that stops turning is being held: the safety supervisor refuses a spin in place
when an obstacle is inside the circle the corners sweep (`safety.supervisor.room_to_spin`),
and the navigator resets the controller on every tick it is held, so neither the rotation
nor `rotate_timeout_s` ever ends. After `STALL_S` without `STALL_TURN_RAD` of heading change
the tractor creeps straight on, in the thesis's other state (a straight line, whose corridor
the supervisor checks; an arc would swing the tail, unchecked, towards whatever refused the
spin), for `CREEP_M` away from the obstacle beside it, then tries the spin again; a held
creep tries the spin again too. This watch outlives `reset()`; it ends with the rotation or
when the ticks stop being consecutive.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, replace

from forestnav.control.base import CONTROLLERS
from forestnav.control.common import MotionConfig, RateLimiter, clamp, segment_frame, trapezoid_speed
from forestnav.core.angles import angle_diff
from forestnav.core.types import Reference, State, Twist


@dataclass(frozen=True)
class BangBangConfig:
    band_m: float = 0.10  # half-width of the band around the line; leaving it triggers a rotation
    rotate_gain_per_s: float = 1.5  # yaw rate per radian still to turn
    max_yaw_rate_radps: float = 1.0  # largest rotation yaw rate (thesis: 1.0)
    max_yaw_rate_step_radps: float = 0.2  # largest growth of the yaw rate in one tick (thesis: 0.2)
    min_yaw_rate_radps: float = 0.18  # smallest rotation yaw rate (below it the tracks stall)
    aligned_rad: float = math.radians(2.0)  # ROTATE ends within this angle of the target heading
    min_closing_rad: float = math.radians(4.0)  # outside the band the target closes on the line at least this steeply
    max_heading_error_rad: float = math.radians(8.0)  # FORWARD rotates again beyond this angle off the goal
    rotate_timeout_s: float = 15.0  # ROTATE gives up and drives after this long (anti-stuck)

    def __post_init__(self) -> None:
        if not 0.0 <= self.aligned_rad < self.min_closing_rad:
            raise ValueError("need 0 <= aligned_rad < min_closing_rad so that a rotation ends closing on the line")
        if self.band_m <= 0.0 or self.max_yaw_rate_radps <= 0.0 or self.max_yaw_rate_step_radps <= 0.0:
            raise ValueError("band_m, max_yaw_rate_radps and max_yaw_rate_step_radps must be positive")


# The held-rotation watch: fixed values rather than scenario keys, which would each need a docs/keys.md row.
STALL_S = 1.0  # a spin (or creep) that has not progressed for this long is held by the supervisor
STALL_TURN_RAD = math.radians(3.0)  # heading change that counts as the spin progressing (above the heading noise)
STALL_MOVE_M = 0.05  # distance that counts as the creep progressing
CREEP_M = 0.5  # a held spin creeps straight on this far before trying the spin again
CREEP_SPEED_MPS = 0.25  # speed of the creep


class _Mode(enum.Enum):
    ROTATE = "rotate"
    FORWARD = "forward"


@dataclass(frozen=True)
class _HeldWatch:
    """When and where the current rotation last progressed, where its creep started (None: spinning),
    and the tick it was last updated."""

    t_s: float
    x_m: float
    y_m: float
    yaw_rad: float
    creep_from: tuple[float, float] | None
    seen_t_s: float


@CONTROLLERS.register("bang_bang")
class BangBangController:
    config_type = BangBangConfig

    def __init__(self, motion: MotionConfig, config: BangBangConfig | None = None) -> None:
        self.motion = motion
        self.cfg = config or BangBangConfig()
        self._v = RateLimiter(motion.max_accel_mps2, motion.max_decel_mps2)
        self._watch: _HeldWatch | None = None  # not cleared by reset(): a held spin is reset on every tick
        self.reset()

    def reset(self) -> None:
        self.mode = _Mode.FORWARD  # the mission has aligned already when TRACK starts
        self._w = 0.0
        self._rotate_s = 0.0
        self._v.reset()

    def command(self, state: State, reference: Reference, dt_s: float) -> Twist:
        c = self.cfg
        seg = reference.segment
        pose = state.pose
        f = segment_frame(seg, pose.x_m, pose.y_m)
        outside = abs(f.cross_m) > c.band_m
        target = math.atan2(seg.y1_m - pose.y_m, seg.x1_m - pose.x_m)
        if outside:
            # Far from the goal its bearing is almost parallel to the line; close on the line at least this steeply.
            closing = angle_diff(target, f.yaw_rad)
            if abs(closing) < c.min_closing_rad or closing * f.cross_m > 0.0:
                target = f.yaw_rad - math.copysign(c.min_closing_rad, f.cross_m)
        to_turn = angle_diff(target, pose.yaw_rad)
        if self.mode is _Mode.FORWARD:
            # Outside the band a rotation is due unless the heading already closes on the line.
            converging = f.cross_m * math.sin(angle_diff(pose.yaw_rad, f.yaw_rad)) < 0.0
            stray = outside and not converging
            if (stray or abs(to_turn) > c.max_heading_error_rad) and f.remaining_m > reference.goal_tolerance_m:
                self.mode = _Mode.ROTATE
                self._rotate_s = 0.0
        elif abs(to_turn) <= c.aligned_rad or self._rotate_s >= c.rotate_timeout_s:
            self.mode = _Mode.FORWARD
        if self.mode is _Mode.ROTATE:
            self._rotate_s += dt_s
            if self._held(state, dt_s):
                self._w = 0.0
                return Twist(clamp(self._v(CREEP_SPEED_MPS, dt_s), 0.0, CREEP_SPEED_MPS), 0.0)
            w_abs = clamp(abs(to_turn) * c.rotate_gain_per_s, c.min_yaw_rate_radps, c.max_yaw_rate_radps)
            w_target = math.copysign(w_abs, to_turn)
            # The thesis's growth limiter: at most one step up per tick, down at once.
            if abs(w_target) > abs(self._w) and w_target * self._w >= 0.0:
                self._w = math.copysign(min(abs(w_target), abs(self._w) + c.max_yaw_rate_step_radps), w_target)
            else:
                self._w = w_target
            return Twist(self._v(0.0, dt_s), self._w)
        self._w = 0.0
        self._watch = None
        v_target = min(trapezoid_speed(f.along_m, f.length_m, self.motion), reference.speed_limit_mps)
        return Twist(clamp(self._v(v_target, dt_s), 0.0, self.motion.cruise_speed_mps), 0.0)

    def _held(self, state: State, dt_s: float) -> bool:
        """Update the watch on the rotation; True while a held spin creeps on instead."""
        w, p, t = self._watch, state.pose, state.t_s
        here = (p.x_m, p.y_m)
        if w is None or t - w.seen_t_s > 2.0 * dt_s:  # a new rotation, or the same after a gap (ALIGN)
            w = _HeldWatch(t, *here, p.yaw_rad, None, t)
        elif w.creep_from is None:
            if abs(angle_diff(p.yaw_rad, w.yaw_rad)) >= STALL_TURN_RAD:
                w = _HeldWatch(t, *here, p.yaw_rad, None, t)
            elif t - w.t_s >= STALL_S:  # held: no room to spin here
                w = _HeldWatch(t, *here, p.yaw_rad, here, t)
        elif math.dist(here, w.creep_from) >= CREEP_M:
            w = _HeldWatch(t, *here, p.yaw_rad, None, t)  # crept on: try the spin again
        elif math.dist(here, (w.x_m, w.y_m)) >= STALL_MOVE_M:
            w = _HeldWatch(t, *here, p.yaw_rad, w.creep_from, t)
        elif t - w.t_s >= STALL_S:
            w = _HeldWatch(t, *here, p.yaw_rad, None, t)  # the creep is held too: try the spin again
        self._watch = replace(w, seen_t_s=t)
        return w.creep_from is not None
