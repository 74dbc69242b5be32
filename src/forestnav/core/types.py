"""Value types passed between layers.

Frames: local ENU metres about the scenario datum (x east, y north), yaw in radians
counter-clockwise from east. Body frame: x forward, y left, z up. Times in seconds
(`t_s`) on the clock that the caller passes in; nothing here reads a clock.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any, Protocol


@dataclass(frozen=True, slots=True)
class Pose2D:
    """Position and heading in the local ENU frame (yaw CCW from east)."""

    x_m: float
    y_m: float
    yaw_rad: float


@dataclass(frozen=True, slots=True)
class Twist:
    """Body-frame command: forward speed and yaw rate (positive = turn left)."""

    v_mps: float = 0.0
    w_radps: float = 0.0

    @property
    def is_zero(self) -> bool:
        return self.v_mps == 0.0 and self.w_radps == 0.0


ZERO_TWIST = Twist(0.0, 0.0)


@dataclass(frozen=True, slots=True)
class TrackLevels:
    """Signed actuator levels for the left and right track, in units of the 0..255 PWM range."""

    left: int
    right: int


class FixMode(enum.IntEnum):
    """GNSS fix quality, ordered from worst to best."""

    NONE = 0
    SINGLE = 1
    DGPS = 2
    RTK_FLOAT = 3
    RTK_FIXED = 4

    @classmethod
    def from_name(cls, name: str) -> FixMode:
        return _FIX_NAMES[name]

    @property
    def label(self) -> str:
        return _FIX_LABELS[self]


_FIX_NAMES = {
    "none": FixMode.NONE,
    "single": FixMode.SINGLE,
    "dgps": FixMode.DGPS,
    "rtk_float": FixMode.RTK_FLOAT,
    "rtk_fixed": FixMode.RTK_FIXED,
}
_FIX_LABELS = {v: k for k, v in _FIX_NAMES.items()}
FIX_MODE_NAMES = ("rtk_fixed", "rtk_float", "single", "none")


@dataclass(frozen=True, slots=True)
class GnssFix:
    """One position solution of the antenna, WGS84, as a receiver reports it."""

    t_s: float
    lat_deg: float
    lon_deg: float
    alt_m: float
    mode: FixMode
    h_sigma_m: float  # 1-sigma horizontal accuracy reported (or modelled) for this fix
    speed_mps: float | None = None  # course over ground, when the receiver gives it
    course_rad: float | None = None  # ENU yaw of the ground track


@dataclass(frozen=True, slots=True)
class GnssHeading:
    """Heading of a dual-antenna receiver's baseline (primary to secondary antenna).

    ``yaw_rad`` is ENU yaw from true east (the receiver's true heading, clockwise from north,
    through ``compass_to_enu_yaw``), not yet turned into the UTM grid of the local frame.
    """

    t_s: float
    yaw_rad: float
    sigma_rad: float  # 1-sigma reported by the receiver; nan when it gives none


@dataclass(frozen=True, slots=True)
class Imu:
    """Body-frame gyro (rad/s) and accelerometer (m/s^2, includes gravity: +9.81 on z at rest)."""

    t_s: float
    gyro_radps: tuple[float, float, float]
    accel_mps2: tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class MagField:
    """Body-frame magnetic field as measured (distorted), in microtesla."""

    t_s: float
    field_ut: tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class ObstacleBox:
    """An oriented box in the LiDAR sensor frame (x forward, y left), as a clustering node reports it."""

    x_m: float
    y_m: float
    length_m: float
    width_m: float
    yaw_rad: float = 0.0


@dataclass(frozen=True, slots=True)
class ObstacleBoxes:
    """One LiDAR clustering message: every box seen at t_s, in the sensor frame; `heights_m`, when the
    boxes come from a point cloud, is each box's height above the ground (the navigator plans in 2D)."""

    t_s: float
    boxes: tuple[ObstacleBox, ...]
    heights_m: tuple[float, ...] = ()


@dataclass(frozen=True, slots=True)
class PersonDetection:
    """A detected person in the sensor frame (x forward, y left)."""

    x_m: float
    y_m: float

    @property
    def range_m(self) -> float:
        return math.hypot(self.x_m, self.y_m)


@dataclass(frozen=True, slots=True)
class PersonDetections:
    """One people-detector message: every person seen at t_s."""

    t_s: float
    people: tuple[PersonDetection, ...]


@dataclass(frozen=True, slots=True)
class EStop:
    """The emergency-stop button's state; `reset` is the operator's reset, which releases the latch
    once the button is up."""

    t_s: float
    pressed: bool
    reset: bool = False


@dataclass(frozen=True, slots=True)
class LinkHealth:
    """The actuator's link after the last levels were sent: an input of the next tick, like a sensor's."""

    t_s: float
    ok: bool
    reason: str = ""


@dataclass(frozen=True, slots=True)
class Engage:
    """The runtime's permission to move (RUNNING); without it the navigator holds the machine and its mission."""

    t_s: float
    engaged: bool


@dataclass(frozen=True, slots=True)
class MissionUpdate:
    """A new mission from the operator (local waypoints; its first line starts at the estimate), or none: cancel."""

    t_s: float
    waypoints: tuple[tuple[float, float], ...]


@dataclass(frozen=True, slots=True, eq=False)
class PointCloud:
    """One LiDAR scan in the sensor frame (x forward, y left, z up, metres), before any processing.

    `xyz_m` is (N, 3) float32; `ring` (N,) uint8 is the laser of each point counted from the lowest
    beam (VLP-16: 0 at -15 deg .. 15 at +15 deg); `intensity` (N,) uint8 is the return's
    reflectivity, or None when the source has none (the simulator).
    """

    t_s: float
    xyz_m: Any  # numpy.ndarray (N, 3) float32
    ring: Any  # numpy.ndarray (N,) uint8
    intensity: Any = None


class DepthImage(Protocol):
    """A depth image aligned with a camera's colour image: metres along the optical axis, 0 where no return."""

    @property
    def shape(self) -> tuple[int, int]:
        """(height_px, width_px)."""
        ...

    def crop(self, u0: int, v0: int, u1: int, v1: int) -> Any:
        """Columns u0..u1-1 and rows v0..v1-1 as a float32 array (v1 - v0, u1 - u0); the caller clips."""
        ...


@dataclass(frozen=True, slots=True)
class PixelBox:
    """A detector's box in image pixels (u right, v down; u1, v1 exclusive) with its score in 0..1."""

    u0: float
    v0: float
    u1: float
    v1: float
    score: float = 1.0


@dataclass(frozen=True, slots=True, eq=False)
class CameraFrame:
    """One depth-camera frame: the depth image, the colour image a detector runs on (HxWx3 uint8 BGR, or
    None), and person boxes already found (the simulator's silhouettes; None: run the detector)."""

    t_s: float
    depth: DepthImage
    image: Any = None
    boxes: tuple[PixelBox, ...] | None = None


Measurement = (
    GnssFix | GnssHeading | Imu | MagField | ObstacleBoxes | PersonDetections | EStop | LinkHealth | Engage
    | MissionUpdate | PointCloud | CameraFrame
)


@dataclass(frozen=True, slots=True)
class State:
    """Estimated state of the tractor's reference point (centre of the footprint), local ENU."""

    t_s: float
    pose: Pose2D
    v_mps: float
    w_radps: float
    cov_xy_m2: tuple[float, float, float] = (0.0, 0.0, 0.0)  # (var_x, cov_xy, var_y)
    var_yaw_rad2: float = 0.0
    fix_mode: FixMode = FixMode.NONE
    last_fix_t_s: float | None = None
    last_heading_t_s: float | None = None
    valid: bool = False  # False until both position and heading have been seen
    last_gnss_heading_t_s: float | None = None  # newest dual-antenna heading fused (also in last_heading_t_s)


@dataclass(frozen=True, slots=True)
class Segment:
    """A straight reference segment between two points in the local frame."""

    x0_m: float
    y0_m: float
    x1_m: float
    y1_m: float

    @property
    def length_m(self) -> float:
        return math.hypot(self.x1_m - self.x0_m, self.y1_m - self.y0_m)

    @property
    def yaw_rad(self) -> float:
        return math.atan2(self.y1_m - self.y0_m, self.x1_m - self.x0_m)


@dataclass(frozen=True, slots=True)
class Reference:
    """What the controller tracks this tick.

    `path` is the polyline to follow (at least the segment's two ends; several points
    when a planner routes round obstacles); `segment` is the straight waypoint-to-waypoint
    line against which cross-track error is scored.
    """

    segment: Segment
    path: tuple[tuple[float, float], ...]
    goal_tolerance_m: float
    final: bool = True  # the goal ends a stop-and-turn (no blending into the next segment)
    speed_limit_mps: float = math.inf
    extras: dict[str, float] = field(default_factory=dict)
