"""The simulated machine: world, tractor, sensors and (optionally) the serial link, on simulated time.

It is the control loop's source (the sensor samples taken since the last tick) and its actuator
(levels to the tracks, through the emulated microcontroller when the scenario has a serial link),
and it alone knows the truth. `advance()` is one physics step (100 Hz): the tractor moves and
every sensor due at the new time is sampled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from forestnav.core.types import (
    CameraFrame,
    GnssFix,
    GnssHeading,
    Imu,
    LinkHealth,
    MagField,
    Measurement,
    ObstacleBoxes,
    PersonDetections,
    PointCloud,
    Pose2D,
    TrackLevels,
)
from forestnav.safety.supervisor import footprint_corners, point_in_polygon
from forestnav.sim.scenario import PHYSICS_RATE_HZ, Scenario
from forestnav.sim.sensors import GnssHeadingModel, GnssModel, ImuModel, LidarModel, MagModel, PeopleSensorModel
from forestnav.sim.tractor import TractorModel
from forestnav.sim.world import World

CLEARANCE_HORIZON_M = 50.0  # clearance is reported up to this far; farther obstacles do not matter
MOVING_MPS = 0.05  # the safety invariants count a machine faster than this as moving


@dataclass(frozen=True, slots=True)
class TruthSample:
    """The machine as it really is at one instant, with the world's invariants checked."""

    pose: Pose2D
    v_mps: float
    clearance_m: float
    person_m: float  # to the nearest person (inf when there is none)
    unsafe: bool  # contact, a person inside the stop radius while moving, or outside the geofence


def every(rate_hz: float) -> int:
    """Physics steps between two samples of a sensor at rate_hz."""
    return max(1, round(PHYSICS_RATE_HZ / rate_hz))


class SimulatedPlant:
    """Source + actuator of the simulated loop. `streams`: the run's random generators (0-4 always, 6 for a
    dual-antenna heading; 5 belongs to the compass calibration)."""

    def __init__(self, scenario: Scenario, streams: list[np.random.Generator], imu_on_receiver: bool = True) -> None:
        w = scenario.world
        s = w.sensors
        frame = scenario.frame
        self.scenario = scenario
        self.world = World(list(w.obstacles), list(w.people))
        self.tractor = TractorModel(w.tractor, w.start)
        self.gnss = GnssModel(s, frame, streams[0])
        self.imu = ImuModel(s.imu, streams[1])
        self.mag = MagModel(s.mag, frame.convergence_rad, streams[2])
        self.lidar = LidarModel(s.lidar, self.world, streams[3])
        self.people_sensor = PeopleSensorModel(s.people, streams[4])
        self.gnss_heading = (
            GnssHeadingModel(s.gnss_heading, frame.convergence_rad, streams[6]) if s.gnss_heading.enabled else None
        )
        self.dt_s = 1.0 / PHYSICS_RATE_HZ
        self.step_index = 0
        self._every_gnss, self._every_mag = every(s.gnss_rate_hz), every(s.mag.rate_hz)
        self._every_lidar, self._every_people, self._every_imu = (
            every(s.lidar.rate_hz), every(s.people.rate_hz), every(s.imu.rate_hz)
        )
        self._pending: list[Measurement] = []
        self.link = None
        if w.serial_link:  # imported here: the wire, protocol and emulator cost ~25 ms of start-up
            from forestnav.sim.link import SimulatedLink

            link_faults = w.faults.link_loss
            self.link = SimulatedLink(0.0, lambda t_s: any(f.active(t_s) for f in link_faults),
                                      scenario.profile.link)
        self._faults = w.faults
        self._imu_on_receiver = imu_on_receiver  # a Duro streams its IMU with its fixes; an NMEA receiver does not
        self._silences = bool(w.faults.silent or w.faults.stream_loss or w.faults.garbage)
        self._terrain = w.terrain
        self._flat = w.terrain.flat
        self._roll, self._pitch = w.terrain.attitude(w.start.x_m, w.start.y_m, w.start.yaw_rad)
        self.point_cloud = s.lidar.model == "vlp16"  # the LiDAR gives clouds, not the oracle's boxes
        self.camera_frames = s.people.model == "d435"  # the camera gives depth frames, not the oracle's people
        self._cloud_model = self._camera = None
        if self.point_cloud or self.camera_frames:  # imported here: numba kernels, loaded only when asked for
            from forestnav.sim import raycast

            self._scene = raycast.Scene.from_world(self.world, ground=(0.0, 0.0, 0.0))
            mounts = scenario.profile.mounts
            self._lidar_mount, self._camera_mount = mounts.lidar, mounts.camera
        if self.point_cloud:
            from forestnav.sim.lidar import Vlp16Model

            self._cloud_model = Vlp16Model(s.lidar.vlp16, self._scene, streams[3])
            self._every_lidar = every(s.lidar.vlp16.rate_hz)
        if self.camera_frames:
            from forestnav.sim.camera import DepthCamera

            self._camera = DepthCamera(s.people.d435, scenario.profile.perception.camera, self._scene, streams[4])
            self._every_people = every(s.people.d435.rate_hz)

    @property
    def t_s(self) -> float:
        return self.step_index * self.dt_s

    # ------------------------------------------------------------------ the loop's side

    def poll(self, now_s: float) -> list[Measurement]:
        out = self._pending
        self._pending = []
        return out

    def send(self, levels: TrackLevels, now_s: float) -> LinkHealth | None:
        if self.link is None:
            self.tractor.set_levels(levels)
            return None
        status = self.link.send(levels, now_s)  # through the wire and the microcontroller
        self.tractor.set_levels(self.link.applied)
        return LinkHealth(now_s, status.ok, status.reason)

    # ------------------------------------------------------------------ physics

    def advance(self) -> None:
        """One physics step; the sensors due at the new time are sampled into the next poll."""
        tractor = self.tractor
        tractor.step(self.dt_s)
        self.step_index += 1
        step = self.step_index
        t = step * self.dt_s
        if self.link is not None:
            self.link.step(t)
            tractor.set_levels(self.link.applied)  # the watchdog may zero the outputs between ticks
        x, y, yaw = tractor.x_m, tractor.y_m, tractor.yaw_rad
        roll, pitch = self._roll, self._pitch
        if not self._flat:
            prev_roll, prev_pitch = roll, pitch
            roll, pitch = self._roll, self._pitch = self._terrain.attitude(x, y, yaw)
        pending = self._pending
        n0 = len(pending)
        dt = self.dt_s
        if step % self._every_imu == 0:
            dt_imu = dt * self._every_imu
            if self._flat:
                pending.append(self.imu.sample(t, dt_imu, tractor.w_radps, tractor.accel_mps2, tractor.v_mps))
            else:
                pending.append(self.imu.sample(t, dt_imu, tractor.w_radps, tractor.accel_mps2, tractor.v_mps, roll,
                                               pitch, (roll - prev_roll) / dt, (pitch - prev_pitch) / dt))
        if step % self._every_mag == 0:
            mag_faults = self._faults.mag_disturbance
            if mag_faults:
                disturbance = next((f.field_ut for f in mag_faults if f.active(t)), (0.0, 0.0, 0.0))
                self.mag.set_disturbance(disturbance)
            pending.append(self.mag.sample(t, dt * self._every_mag, yaw, roll, pitch))
        if step % self._every_gnss == 0:
            mode = self.scenario.world.gnss_mode_at(t)
            fix = self.gnss.sample(t, dt * self._every_gnss, x, y, yaw, mode)
            if fix is not None:
                pending.append(fix)
            if self.gnss_heading is not None and (heading := self.gnss_heading.sample(t, yaw, mode)) is not None:
                pending.append(heading)
        if step % self._every_lidar == 0:
            if self._cloud_model is None:
                pending.append(self.lidar.sample(t, dt * self._every_lidar, x, y, yaw))
            else:
                pending.append(self._scan(t, x, y, yaw, roll, pitch))
        if step % self._every_people == 0:
            if self._camera is None:
                pending.append(self.people_sensor.sample(t, x, y, yaw, self.world.people_positions(t)))
            else:
                pending.append(self._frame(t, x, y, yaw, roll, pitch))
        if self._silences and len(pending) > n0:  # the samples were taken (the noise goes on); they are lost
            pending[n0:] = [m for m in pending[n0:] if not self._lost(m, t)]

    def _people_xy(self, t_s: float) -> np.ndarray:
        return np.array(self.world.people_positions(t_s), dtype=float).reshape(-1, 2)

    def _scan(self, t_s: float, x: float, y: float, yaw: float, roll: float, pitch: float) -> PointCloud:
        from forestnav.sim.lidar import ground_plane_under, sensor_pose

        assert self._cloud_model is not None
        if not self._flat:  # the undulating ground as the plane the machine stands on: what its sensors see
            self._cloud_model.set_ground(*ground_plane_under(x, y, yaw, roll, pitch, 0.0))
        origin, rot = sensor_pose(x, y, yaw, roll, pitch, 0.0, self._lidar_mount)
        cloud: PointCloud = self._cloud_model.sample(t_s, origin, rot, self._people_xy(t_s))
        return cloud

    def _frame(self, t_s: float, x: float, y: float, yaw: float, roll: float, pitch: float) -> CameraFrame:
        from forestnav.sim.lidar import ground_plane_under, sensor_pose

        assert self._camera is not None
        z0, gx, gy = (0.0, 0.0, 0.0) if self._flat else ground_plane_under(x, y, yaw, roll, pitch, 0.0)
        if not self._flat:
            self._camera.set_scene(self._scene.with_ground(z0, gx, gy))
        origin, rot = sensor_pose(x, y, yaw, roll, pitch, 0.0, self._camera_mount)
        people = self._people_xy(t_s)
        feet = [z0 + gx * px + gy * py for px, py in people]  # where each person stands on that ground
        return self._camera.sample(t_s, origin, rot, people, feet)

    def _lost(self, m: Measurement, t_s: float) -> bool:
        f = self._faults
        sensor, stream = "", ""
        if isinstance(m, GnssFix | GnssHeading):
            sensor, stream = "gnss", "receiver"
        elif isinstance(m, Imu):
            sensor, stream = "imu", "imu"
        elif isinstance(m, MagField):
            sensor, stream = "mag", "imu"
        elif isinstance(m, ObstacleBoxes | PointCloud):
            sensor, stream = "lidar", "obstacles"
        elif isinstance(m, PersonDetections | CameraFrame):
            sensor, stream = "people", "people"
        if stream == "imu" and self._imu_on_receiver and (f.stream_lost("receiver", t_s) or f.garbled("receiver", t_s)):
            return True
        return f.silenced(sensor, t_s) or f.stream_lost(stream, t_s) or f.garbled(stream, t_s)

    # ------------------------------------------------------------------ truth

    @property
    def pose(self) -> Pose2D:
        return self.tractor.pose

    def truth(self, t_s: float, person_stop_radius_m: float) -> TruthSample:
        """The true pose, speed, clearance and nearest person now, and whether an invariant is broken."""
        pose = self.pose
        clearance = self.clearance_m(pose)
        person = self.person_distance_m(pose, t_s)
        v = self.tractor.v_mps
        unsafe = (
            clearance <= 0.0
            or (person <= person_stop_radius_m and abs(v) > MOVING_MPS)
            or self.outside_fence(pose)
        )
        return TruthSample(pose, v, clearance, person, unsafe)

    def clearance_m(self, pose: Pose2D) -> float:
        t = self.scenario.world.tractor
        return self.world.clearance(pose.x_m, pose.y_m, pose.yaw_rad, t.length_m, t.width_m, CLEARANCE_HORIZON_M)

    def person_distance_m(self, pose: Pose2D, t_s: float) -> float:
        return min(
            (math.hypot(px - pose.x_m, py - pose.y_m) for px, py in self.world.people_positions(t_s)),
            default=math.inf,
        )

    def outside_fence(self, pose: Pose2D) -> bool:
        fence = self.scenario.mission.geofence
        if fence is None:
            return False
        t = self.scenario.world.tractor
        corners = footprint_corners(pose.x_m, pose.y_m, pose.yaw_rad, 0.5 * t.length_m, 0.5 * t.width_m)
        return not all(point_in_polygon(x, y, fence) for x, y in corners)
