"""ROS messages <-> forestnav measurements: pure functions on the messages' fields, no rospy import.

The functions read attributes the way the ROS 1 message classes (and rosbags' deserialised
messages) have them, so they are tested without ROS on plain objects. A message that cannot be
trusted is not converted: the reader gets a `Rejected(reason)`, counts it and goes on.

Conventions (REP 103, REP 105):
- NavSatFix: `status.status` -1 no fix, 0 fix, 1 SBAS, 2 GBAS. The standard message cannot say
  RTK fixed from RTK float; a GBAS fix counts as RTK fixed when its horizontal sigma (from the
  covariance) is at most `RTK_FIXED_SIGMA_M`, as RTK float otherwise (how `duro_ros` and
  `ublox` fill it). Without a covariance the sigma is the mode's nominal one.
- Imu: body axes x forward, y left, z up; rad/s and m/s^2. MagneticField: tesla (forestnav: µT).
- Obstacles: `visualization_msgs/MarkerArray` of CUBE markers (what `adaptive_clustering` publishes)
  in the LiDAR's frame, or in `base_link` (moved into the LiDAR's frame by its mount).
- People: `geometry_msgs/PoseArray` in the camera's frame (x forward, y left: `camera_link`, not
  the optical frame), or in `base_link`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from forestnav.core.types import (
    FixMode,
    GnssFix,
    Imu,
    MagField,
    ObstacleBox,
    ObstacleBoxes,
    PersonDetection,
    PersonDetections,
)

STATUS_NO_FIX, STATUS_FIX, STATUS_SBAS_FIX, STATUS_GBAS_FIX = -1, 0, 1, 2
COVARIANCE_TYPE_UNKNOWN = 0
RTK_FIXED_SIGMA_M = 0.05  # a GBAS fix this good is RTK fixed (fixed ~1-2 cm, float ~0.1-0.5 m)
NOMINAL_SIGMA_M = {FixMode.SINGLE: 2.5, FixMode.DGPS: 0.8, FixMode.RTK_FLOAT: 0.3, FixMode.RTK_FIXED: 0.02}
MARKER_CUBE = 1
MARKER_ADD, MARKER_DELETE, MARKER_DELETEALL = 0, 2, 3
TESLA_TO_UT = 1e6
MAX_BOX_M = 50.0  # a cluster larger than this is not an obstacle box (a wall of the whole scan, a bad scale)


@dataclass(frozen=True, slots=True)
class Rejected:
    """A message not taken, and why (the key it is counted under)."""

    reason: str


def stamp_s(header: Any) -> float:
    s = header.stamp
    secs = getattr(s, "secs", None)
    if secs is None:  # ROS 2 / rosbags: sec, nanosec
        return float(s.sec) + 1e-9 * float(s.nanosec)
    return float(secs) + 1e-9 * float(s.nsecs)


def _finite(*values: float) -> bool:
    return all(isinstance(v, int | float) and math.isfinite(v) for v in values)


def _frame_ok(header: Any, expected: tuple[str, ...]) -> bool:
    frame = str(header.frame_id).lstrip("/")
    return not expected or frame in expected


def fix_mode(status: int, h_sigma_m: float | None) -> FixMode | None:
    """The fix mode a NavSatFix status means (None: no fix)."""
    if status == STATUS_GBAS_FIX:
        return FixMode.RTK_FIXED if h_sigma_m is not None and h_sigma_m <= RTK_FIXED_SIGMA_M else FixMode.RTK_FLOAT
    if status == STATUS_SBAS_FIX:
        return FixMode.DGPS
    if status == STATUS_FIX:
        return FixMode.SINGLE
    return None


def navsatfix(msg: Any, t_s: float, frames: tuple[str, ...] = ()) -> GnssFix | Rejected:
    """A NavSatFix as a GnssFix stamped `t_s` (arrival on the loop's clock)."""
    if not _frame_ok(msg.header, frames):
        return Rejected("wrong_frame")
    lat, lon, alt = msg.latitude, msg.longitude, msg.altitude
    if not _finite(lat, lon) or not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        return Rejected("bad_position")
    status = int(msg.status.status)
    if status not in (STATUS_NO_FIX, STATUS_FIX, STATUS_SBAS_FIX, STATUS_GBAS_FIX):
        return Rejected("bad_status")
    if status == STATUS_NO_FIX:
        return Rejected("no_fix")
    sigma: float | None = None
    if int(msg.position_covariance_type) != COVARIANCE_TYPE_UNKNOWN:
        c = msg.position_covariance
        if not _finite(c[0], c[4]) or c[0] < 0.0 or c[4] < 0.0:
            return Rejected("bad_covariance")
        sigma = math.sqrt(0.5 * (c[0] + c[4]))
    mode = fix_mode(status, sigma)
    assert mode is not None
    if sigma is None:
        sigma = NOMINAL_SIGMA_M[mode]
    return GnssFix(t_s, float(lat), float(lon), float(alt) if _finite(alt) else 0.0, mode, sigma)


def imu(msg: Any, t_s: float, frames: tuple[str, ...] = ()) -> Imu | Rejected:
    if not _frame_ok(msg.header, frames):
        return Rejected("wrong_frame")
    g, a = msg.angular_velocity, msg.linear_acceleration
    gyro, acc = (g.x, g.y, g.z), (a.x, a.y, a.z)
    if not _finite(*gyro, *acc):
        return Rejected("not_finite")
    return Imu(t_s, tuple(float(v) for v in gyro), tuple(float(v) for v in acc))  # type: ignore[arg-type]


def magnetic_field(msg: Any, t_s: float, frames: tuple[str, ...] = ()) -> MagField | Rejected:
    if not _frame_ok(msg.header, frames):
        return Rejected("wrong_frame")
    f = msg.magnetic_field
    v = (f.x * TESLA_TO_UT, f.y * TESLA_TO_UT, f.z * TESLA_TO_UT)
    if not _finite(*v):
        return Rejected("not_finite")
    return MagField(t_s, v)


def yaw_of(q: Any) -> float:
    """Yaw (about z) of a quaternion, for a box or a pose lying flat."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def _forward_offset_m(frame_id: str, sensor_frames: tuple[str, ...], base_frames: tuple[str, ...],
                     sensor_fwd_m: float) -> float | None:
    """What to add to x to be in the sensor's frame: 0 in it, minus its mount in the base frame, None otherwise."""
    frame = str(frame_id).lstrip("/")
    if frame in sensor_frames:
        return 0.0
    if frame in base_frames:
        return -sensor_fwd_m
    return None


def markers(
    msg: Any, t_s: float, lidar_frames: tuple[str, ...], base_frames: tuple[str, ...], lidar_fwd_m: float
) -> tuple[ObstacleBoxes | None, dict[str, int]]:
    """A MarkerArray's CUBE markers as one ObstacleBoxes in the LiDAR frame, and what was skipped, by reason.

    None when the array holds nothing to act on (only deletions of single markers, or no markers).
    """
    skipped: dict[str, int] = {}
    boxes: list[ObstacleBox] = []
    seen = False

    def skip(reason: str) -> None:
        skipped[reason] = skipped.get(reason, 0) + 1

    for m in msg.markers:
        action = int(m.action)
        if action == MARKER_DELETEALL:
            seen = True
            continue
        if action != MARKER_ADD:
            skip("not_add")
            continue
        if int(m.type) != MARKER_CUBE:
            skip("not_cube")
            continue
        dx = _forward_offset_m(m.header.frame_id, lidar_frames, base_frames, lidar_fwd_m)
        if dx is None:
            skip("wrong_frame")
            continue
        p, s = m.pose.position, m.scale
        if not _finite(p.x, p.y, s.x, s.y, m.pose.orientation.z, m.pose.orientation.w):
            skip("not_finite")
            continue
        if s.x <= 0.0 or s.y <= 0.0:
            skip("zero_size")
            continue
        if s.x > MAX_BOX_M or s.y > MAX_BOX_M:
            skip("too_large")
            continue
        seen = True
        boxes.append(ObstacleBox(float(p.x) + dx, float(p.y), float(s.x), float(s.y), yaw_of(m.pose.orientation)))
    return (ObstacleBoxes(t_s, tuple(boxes)) if seen or boxes else None), skipped


def people(
    msg: Any, t_s: float, camera_frames: tuple[str, ...], base_frames: tuple[str, ...], camera_fwd_m: float
) -> PersonDetections | Rejected:
    """A PoseArray of people as PersonDetections in the camera frame (the navigator moves them to the body)."""
    dx = _forward_offset_m(msg.header.frame_id, camera_frames, base_frames, camera_fwd_m)
    if dx is None:
        return Rejected("wrong_frame")
    out = []
    for pose in msg.poses:
        p = pose.position
        if not _finite(p.x, p.y):
            return Rejected("not_finite")
        out.append(PersonDetection(float(p.x) + dx, float(p.y)))
    return PersonDetections(t_s, tuple(out))


def quaternion_z(yaw_rad: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by `yaw_rad` about z."""
    return 0.0, 0.0, math.sin(0.5 * yaw_rad), math.cos(0.5 * yaw_rad)


def navsat_status(mode: FixMode) -> int:
    """The NavSatFix status a fix mode is published with (the inverse of `fix_mode`, sigma aside)."""
    if mode >= FixMode.RTK_FLOAT:
        return STATUS_GBAS_FIX
    if mode == FixMode.DGPS:
        return STATUS_SBAS_FIX
    if mode == FixMode.SINGLE:
        return STATUS_FIX
    return STATUS_NO_FIX
