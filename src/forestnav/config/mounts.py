"""Where the sensors sit on the machine: the profile's `mounts` section.

Its own module, imported by the profile and by the perception pipelines (which the profile configures),
so that neither has to import the other.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class SensorMount:
    """A sensor's pose in the body frame (x forward, y left, z up; angles in radians)."""

    fwd_m: float = 0.0
    left_m: float = 0.0
    up_m: float = 0.0
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0


IMU_AXES = ("flu", "frd")
LIDAR_UP_M = 1.5  # a VLP-16 on a mast above the cab: it sees over the mulcher head
CAMERA_UP_M = 1.2  # the depth camera on the cab's front edge, looking ahead


@dataclass(frozen=True)
class Mounts:
    """Where the sensors sit on the machine (body frame)."""

    antenna_fwd_m: float = -0.6  # GNSS antenna lever arm (the thesis: about 1 m off centre)
    antenna_left_m: float = 0.8
    gnss_heading_offset_rad: float = 0.0  # yaw of a dual-antenna receiver's baseline in the body frame
    lidar: SensorMount = field(default_factory=lambda: SensorMount(fwd_m=0.9, up_m=LIDAR_UP_M))  # boxes: this frame
    camera: SensorMount = field(default_factory=lambda: SensorMount(up_m=CAMERA_UP_M))  # people: this frame
    imu_axes: str = "flu"  # the IMU as mounted: flu (x fwd, y left, z up) or frd (a Duro lying flat)

    def __post_init__(self) -> None:
        if self.imu_axes not in IMU_AXES:
            raise ValueError(f"imu_axes must be one of {', '.join(IMU_AXES)}, got {self.imu_axes!r}")


__all__ = ["CAMERA_UP_M", "IMU_AXES", "LIDAR_UP_M", "Mounts", "SensorMount"]
