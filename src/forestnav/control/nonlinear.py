"""The thesis's non-linear line-following controller (§5.1.3, after Kitts et al.).

A PID turns the signed cross-track error into a correction angle, which is subtracted
from the path's direction; a heading PID tracks the corrected course. Linear speed
follows the trapezoidal profile by progress, cut by the turn limiter and rate-limited.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from forestnav.control.base import CONTROLLERS
from forestnav.control.common import (
    MotionConfig,
    Pid,
    RateLimiter,
    clamp,
    limit_speed_for_turn,
    segment_frame,
    trapezoid_speed,
)
from forestnav.core.angles import angle_diff
from forestnav.core.types import Reference, State, Twist


@dataclass(frozen=True)
class NonlinearConfig:
    """Gains of the thesis's non-linear controller (§5.1.3)."""

    cte_kp_rad_per_m: float = 1.2  # correction angle per metre of cross-track error
    cte_ki_rad_per_m_s: float = 0.15
    cte_kd_rad_s_per_m: float = 0.0
    max_correction_rad: float = math.radians(40.0)  # the correction never turns the tractor across the line
    heading_kp_per_s: float = 2.5  # yaw rate per radian of heading error
    heading_ki_per_s2: float = 0.6
    heading_kd: float = 0.0


@CONTROLLERS.register("nonlinear")
class NonlinearController:
    config_type = NonlinearConfig

    def __init__(self, motion: MotionConfig, config: NonlinearConfig | None = None) -> None:
        self.motion = motion
        self.cfg = config or NonlinearConfig()
        c = self.cfg
        self._cte_pid = Pid(c.cte_kp_rad_per_m, c.cte_ki_rad_per_m_s, c.cte_kd_rad_s_per_m, c.max_correction_rad)
        self._heading_pid = Pid(c.heading_kp_per_s, c.heading_ki_per_s2, c.heading_kd, motion.max_yaw_rate_radps)
        self._v = RateLimiter(motion.max_accel_mps2, motion.max_decel_mps2)
        self._w = RateLimiter(motion.max_yaw_accel_radps2, motion.max_yaw_accel_radps2)

    def reset(self) -> None:
        self._cte_pid.reset()
        self._heading_pid.reset()
        self._v.reset()
        self._w.reset()

    def command(self, state: State, reference: Reference, dt_s: float) -> Twist:
        f = segment_frame(reference.segment, state.pose.x_m, state.pose.y_m)
        correction = self._cte_pid(f.cross_m, dt_s)
        course = f.yaw_rad - correction
        w_target = self._heading_pid(angle_diff(course, state.pose.yaw_rad), dt_s)
        w = self._w(w_target, dt_s)
        v_target = min(trapezoid_speed(f.along_m, f.length_m, self.motion), reference.speed_limit_mps)
        v = self._v(limit_speed_for_turn(v_target, w, self.motion), dt_s)
        return Twist(clamp(v, 0.0, self.motion.cruise_speed_mps), w)
