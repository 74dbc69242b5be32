"""The Stanley controller (Hoffmann, Tomlin, Montemerlo and Thrun, "Autonomous automobile
trajectory tracking for off-road driving", ACC 2007), for a tracked machine.

A virtual front axle `wheelbase_m` ahead of the reference point carries the steering:
δ = ψ_e + atan(k·e_f / (k_soft + v)), with ψ_e the heading error to the path and e_f the
front point's offset (left positive, so a left offset steers right). The machine turns on
the arc of the bicycle model, κ = tan(δ)/wheelbase_m, at the commanded speed. An integral
of the offset, like AgOpenGPS's Stanley integral, removes the steady offset a stronger
track would otherwise leave.

A tracked machine has no steering linkage, so the virtual axle's limit is not a car's: the
tightest arc, wheelbase_m/tan(max_steer_rad) = 0.27 m, is inside half the 1.1 m track gauge,
so at the limit the inner track runs backwards and the machine pivots, as the corners of a
planner's detour round an obstacle need. (A car-like 35° on a 0.5 m axle gave 0.71 m: the
machine ran wide of the corners, and on that arc the inner track's command fell below the
drive's smallest one, which the level mapping raises to the minimum level, so both tracks
got the same level and the machine went straight on while the steering stayed saturated.)
The axle is at the front of the 2 m machine, where Hoffmann et al. take the offset. On a
polyline the axle follows the piece it is on, and moves to the next once past a piece's end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from forestnav.control.base import CONTROLLERS
from forestnav.control.common import (
    CommandShaper,
    MotionConfig,
    SegmentFrame,
    clamp,
    project_on_path,
    segment_frame,
    trapezoid_speed,
)
from forestnav.core.angles import angle_diff
from forestnav.core.types import Reference, Segment, State, Twist


@dataclass(frozen=True)
class StanleyConfig:
    gain_k_per_s: float = 5.0  # cross-track gain k (m/s of speed per metre of offset at the atan's knee)
    softening_mps: float = 0.3  # k_soft: keeps the cross-track term finite at low speed
    heading_gain: float = 1.0  # weight of the heading error term
    wheelbase_m: float = 1.0  # distance from the reference point to the virtual steering axle (the front)
    max_steer_rad: float = math.radians(75.0)  # steering angle limit of the virtual axle (pivots at the limit)
    integral_gain_rad_per_m_s: float = 0.3  # steering added per metre·second of offset
    integral_limit_rad: float = math.radians(5.0)  # largest steering the integral may add
    integral_band_m: float = 0.5  # the integral only runs this close to the line

    def __post_init__(self) -> None:
        if self.wheelbase_m <= 0.0 or self.gain_k_per_s <= 0.0:
            raise ValueError("wheelbase_m and gain_k_per_s must be positive")
        if not 0.0 < self.max_steer_rad < math.pi / 2.0:
            raise ValueError("max_steer_rad must be in (0, pi/2)")


def front_piece(
    path: tuple[tuple[float, float], ...], x_m: float, y_m: float, first_piece: int
) -> tuple[int, SegmentFrame]:
    """The piece of the path the front axle is on, and the axle's frame on it (offset, piece yaw).

    The nearest piece, except that a piece whose end the axle has passed hands over to the next
    one: outside a corner of 90° or more both pieces are nearest at the shared vertex, and the
    tie would keep the piece behind, whose line the axle is still on, so the law would not turn.
    """
    index = project_on_path(path, x_m, y_m, first_piece).index
    frame = _piece_frame(path, index, x_m, y_m)
    nxt = index + 1
    while nxt < len(path) - 1 and frame.along_m >= frame.length_m:
        ahead = _piece_frame(path, nxt, x_m, y_m)
        if ahead.length_m > 0.0:  # a repeated point is no piece to steer along
            index, frame = nxt, ahead
        nxt += 1
    return index, frame


def _piece_frame(path: tuple[tuple[float, float], ...], i: int, x_m: float, y_m: float) -> SegmentFrame:
    (x0, y0), (x1, y1) = path[i], path[i + 1]
    return segment_frame(Segment(x0, y0, x1, y1), x_m, y_m)


@CONTROLLERS.register("stanley")
class StanleyController:
    config_type = StanleyConfig

    def __init__(self, motion: MotionConfig, config: StanleyConfig | None = None) -> None:
        self.motion = motion
        self.cfg = config or StanleyConfig()
        self._out = CommandShaper(motion)
        self.reset()

    def reset(self) -> None:
        self._out.reset()
        self._integral = 0.0
        self._piece = 0  # index of the path piece last projected on: the search only moves forward
        self._path: tuple[tuple[float, float], ...] = ()
        self.steer_rad = 0.0

    def command(self, state: State, reference: Reference, dt_s: float) -> Twist:
        c = self.cfg
        pose = state.pose
        fx = pose.x_m + c.wheelbase_m * math.cos(pose.yaw_rad)
        fy = pose.y_m + c.wheelbase_m * math.sin(pose.yaw_rad)
        if reference.path != self._path:
            self._path, self._piece = reference.path, 0
        self._piece, piece = front_piece(reference.path, fx, fy, self._piece)
        # The estimated speed lags the command when starting; the larger keeps the softening honest.
        speed = max(state.v_mps, self._out.v_mps, 0.0)
        heading_error = angle_diff(piece.yaw_rad, pose.yaw_rad)
        steer = c.heading_gain * heading_error - math.atan(c.gain_k_per_s * piece.cross_m / (c.softening_mps + speed))
        if abs(piece.cross_m) < c.integral_band_m and self._out.v_mps > 0.05:
            self._integral = clamp(
                self._integral + c.integral_gain_rad_per_m_s * piece.cross_m * dt_s,
                -c.integral_limit_rad,
                c.integral_limit_rad,
            )
        steer = clamp(steer - self._integral, -c.max_steer_rad, c.max_steer_rad)
        self.steer_rad = steer
        seg = reference.segment
        f = segment_frame(seg, pose.x_m, pose.y_m)
        v = min(trapezoid_speed(f.along_m, f.length_m, self.motion), reference.speed_limit_mps)
        return self._out.curvature(v, math.tan(steer) / c.wheelbase_m, dt_s)
