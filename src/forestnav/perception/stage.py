"""The perception stage of the control loop: raw sensor data in, the navigator's inputs out.

A `PointCloud` becomes `ObstacleBoxes` (ground removal, adaptive clustering, oriented boxes, tracking:
`perception.lidar`), a `CameraFrame` becomes `PersonDetections` (detector or given silhouettes, range
from the depth image, tracking: `perception.people`). The stage runs between the loop's sources and the
navigator, so a record's inputs carry the derived boxes and people and replay without the clouds; the
raw data stays in the tick's list for the recorder. The pipelines are built on the first cloud or frame:
a run on the box oracle pays nothing.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from forestnav.config.mounts import SensorMount
from forestnav.core.types import CameraFrame, Imu, Measurement, PointCloud, Pose2D, State
from forestnav.perception.camera import CameraIntrinsics
from forestnav.perception.config import CloudConfig

if TYPE_CHECKING:
    from forestnav.perception.people import PeopleConfig

ATTITUDE_SMOOTHING = 0.05  # low-pass weight of each IMU sample in the gravity direction (~0.2 s at 100 Hz)


@dataclass(frozen=True)
class PerceptionSettings:
    """What the stage is built from: the profile's perception section and the sensor mounts."""

    cloud: CloudConfig | None = None  # None: its defaults
    people: PeopleConfig | None = None  # None: its defaults
    camera: CameraIntrinsics | None = None  # None: the D435's
    lidar_mount: SensorMount = field(default_factory=SensorMount)
    camera_mount: SensorMount = field(default_factory=SensorMount)
    machine_length_m: float = 2.0  # the footprint the LiDAR sees itself in (the profile's geometry)
    machine_width_m: float = 1.4


def sensor_pose_2d(pose: Pose2D, mount: SensorMount) -> Pose2D:
    """A sensor's 2D pose in the local frame for the machine's reference pose."""
    c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
    return Pose2D(
        pose.x_m + c * mount.fwd_m - s * mount.left_m,
        pose.y_m + s * mount.fwd_m + c * mount.left_m,
        math.remainder(pose.yaw_rad + mount.yaw_rad, 2.0 * math.pi),
    )


class Perception:
    """Turns the clouds and camera frames of a tick into boxes and people; the rest passes through."""

    def __init__(self, settings: PerceptionSettings) -> None:
        self.settings = settings
        self._cloud: Any = None
        self._people: Any = None
        self._gravity: tuple[float, float, float] | None = None  # low-passed accelerometer, body frame

    @property
    def cloud_pipeline(self) -> Any:
        if self._cloud is None:
            from forestnav.perception.lidar import CloudPipeline

            cfg = self.settings.cloud if self.settings.cloud is not None else CloudConfig()
            s = self.settings  # the mount and the footprint are the profile's, not the pipeline section's
            cfg = dataclasses.replace(cfg, mount=s.lidar_mount, machine_length_m=s.machine_length_m,
                                      machine_width_m=s.machine_width_m)
            self._cloud = CloudPipeline(cfg)
        return self._cloud

    @property
    def people_pipeline(self) -> Any:
        if self._people is None:
            from forestnav.perception.people import PeopleConfig, PeoplePipeline

            s = self.settings
            self._people = PeoplePipeline(
                s.people if s.people is not None else PeopleConfig(),
                s.camera if s.camera is not None else CameraIntrinsics(),
            )
        return self._people

    def warm_up(self, clouds: bool, detector: bool) -> None:
        """Build (and compile) what the run will use before its first tick: the cloud kernels, and the person
        detector when frames come without boxes (a real camera); a missing library or a bad model fails here."""
        if clouds:
            self.cloud_pipeline.warm_up()
        if detector:
            self.people_pipeline.warm_up()

    def reset(self) -> None:
        for p in (self._cloud, self._people):
            if p is not None:
                p.reset()
        self._gravity = None

    def _attitude(self) -> tuple[float, float]:
        """Roll and pitch (rad) from gravity as the accelerometer sees it (a slow machine: acceleration is small)."""
        g = self._gravity
        if g is None:
            return 0.0, 0.0
        ax, ay, az = g
        return math.atan2(ay, az), math.atan2(-ax, math.hypot(ay, az))

    def _clouds(self, clouds: list[PointCloud], sensor: Pose2D | None, roll: float, pitch: float
                ) -> list[Measurement]:
        out: list[Measurement] = []
        pipeline = self.cloud_pipeline
        for m in clouds:
            boxes = pipeline.process(m, sensor, roll, pitch)
            if boxes is not None:  # a rejected cloud says nothing: the obstacle input goes stale
                out.append(boxes)
        return out

    def process(self, now_s: float, measurements: list[Measurement], state: State | None) -> list[Measurement]:
        """The tick's list with the boxes and people derived from its clouds and frames appended."""
        has_raw = any(type(m) is PointCloud or type(m) is CameraFrame for m in measurements)
        self._track_gravity(measurements)
        if not has_raw:
            return measurements
        pose = state.pose if state is not None and state.valid else None
        roll, pitch = self._attitude()
        sensor = sensor_pose_2d(pose, self.settings.lidar_mount) if pose is not None else None
        out: list[Measurement] = list(measurements)
        clouds = [m for m in measurements if isinstance(m, PointCloud)]
        if clouds:
            out.extend(self._clouds(clouds, sensor, roll, pitch))
        for m in measurements:
            if type(m) is CameraFrame:
                camera = sensor_pose_2d(pose, self.settings.camera_mount) if pose is not None else None
                people = self.people_pipeline.process(m, camera)
                if people is not None:  # a rejected frame says nothing: silence, so a dead camera goes stale
                    out.append(people)
        return out

    def _track_gravity(self, measurements: list[Measurement]) -> None:
        k = ATTITUDE_SMOOTHING
        for m in measurements:
            if type(m) is Imu:
                a = m.accel_mps2
                g = self._gravity
                self._gravity = a if g is None else (g[0] + k * (a[0] - g[0]), g[1] + k * (a[1] - g[1]),
                                                     g[2] + k * (a[2] - g[2]))

    def summary(self) -> dict[str, Any]:
        """The run summary's `perception` key: each pipeline's counters (only those that ran)."""
        out: dict[str, Any] = {}
        if self._cloud is not None:
            out["lidar"] = self._cloud.summary()
        if self._people is not None:
            p = self._people
            out["camera"] = {
                "frames": p.frames, "boxes": p.boxes, "detections": p.detections,
                "rejected": dict(sorted(p.rejected.items())),
                "frame_p50_ms": _ms(p.latency_ms(0.5)), "frame_p99_ms": _ms(p.latency_ms(0.99)),
            }  # fmt: skip
        return out


def _ms(v: float) -> float | None:
    return round(v, 3) if math.isfinite(v) else None
