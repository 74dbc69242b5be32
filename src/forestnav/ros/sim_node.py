"""`forestnav ros-sim SCENARIO`: the simulated machine as a ROS 1 node.

The physics (`SimulatedPlant`, as `forestnav run` and `sim-machine` use) steps at 100 Hz in real
time and publishes what the box's drivers would: `gps/fix` NavSatFix, `imu/data` Imu, `imu/mag`
MagneticField, `obstacles` MarkerArray (CUBE markers in the LiDAR frame, as adaptive_clustering
sends them), `people` PoseArray (camera frame), and `/clock` when `/use_sim_time` is set. The
tracks follow the levels from `/forestnav/levels` (the node's bridge topic) or, with
`--drive cmd_vel`, `cmd_vel` through the machine's drive calibration; like the microcontroller, a
command older than `WATCHDOG_S` zeroes them. A `TruthReferee` scores the run (the keys of
`forestnav run --json`), printed as the last line when the mission is over, at the duration limit
or on SIGINT.
"""

from __future__ import annotations

import dataclasses
import json
import math
import tempfile
import threading
import time
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from forestnav.actuation.levels import twist_to_levels
from forestnav.config.documents import dump_yaml
from forestnav.config.mission import mission_to_dict
from forestnav.config.profile import profile_to_dict
from forestnav.core.types import GnssFix, Imu, MagField, ObstacleBoxes, PersonDetections, TrackLevels, Twist
from forestnav.ros.convert import navsat_status, quaternion_z
from forestnav.sim.machine import TruthReferee
from forestnav.sim.plant import SimulatedPlant
from forestnav.sim.runner import run_profile
from forestnav.sim.scenario import PHYSICS_RATE_HZ, Scenario

WATCHDOG_S = 0.5  # the firmware's: outputs zeroed when no command came for this long
SCORE_EVERY = 5  # physics steps between truth samples (20 Hz)
CLOCK_EPOCH_S = 1_780_308_000.0  # /clock at t = 0 with /use_sim_time (2026-06-01 10:00 UTC)
ZERO = TrackLevels(0, 0)


class RosSimMachine:
    """The plant behind ROS topics; `serve()` runs it until the run is over."""

    def __init__(self, rospy: Any, scenario: Scenario, seed: int | None, drive: str, out_dir: Path | None) -> None:
        from forestnav.ros import messages as M

        if drive not in ("levels", "cmd_vel"):
            raise ValueError(f"drive must be levels or cmd_vel, got {drive!r}")
        self.rospy, self.M = rospy, M
        self.scenario = scenario
        self.seed = scenario.world.seed if seed is None else seed
        streams = [np.random.default_rng(s) for s in np.random.SeedSequence(self.seed).spawn(8)]
        self.plant = SimulatedPlant(scenario.with_world(serial_link=False), streams)
        self.profile = run_profile(scenario)
        self.referee = TruthReferee(scenario, self.plant, self.profile)
        self.drive = drive
        self.out_dir = out_dir if out_dir is not None else Path(tempfile.mkdtemp(prefix="forestnav-ros-sim-"))
        self.sim_clock = bool(rospy.get_param("/use_sim_time", False))
        self._lock = threading.Lock()
        self._levels = ZERO
        self._command_t_s = -math.inf  # sim time of the last command
        self.commands = 0
        self.watchdog_trips = 0
        self._tripped = True
        self.ended_by = ""
        self.wall_s = 0.0
        P = rospy.Publisher
        self.pub = {
            "fix": P("gps/fix", M.NavSatFix, queue_size=20),
            "imu": P("imu/data", M.Imu, queue_size=200),
            "mag": P("imu/mag", M.MagneticField, queue_size=100),
            "obstacles": P("obstacles", M.MarkerArray, queue_size=10),
            "people": P("people", M.PoseArray, queue_size=10),
            "truth": P("~truth", M.PoseStamped, queue_size=10),
        }
        self.pub_clock = P("/clock", M.Clock, queue_size=10) if self.sim_clock else None
        if drive == "levels":
            self._sub = rospy.Subscriber("/forestnav/levels", M.Int16MultiArray, self._on_levels, queue_size=10)
        else:
            self._sub = rospy.Subscriber("cmd_vel", M.Twist, self._on_twist, queue_size=10)

    # ------------------------------------------------------------------ what the node is given

    def write_documents(self) -> tuple[Path, Path]:
        profile = dataclasses.replace(self.profile, devices=dataclasses.replace(self.profile.devices))
        self.out_dir.mkdir(parents=True, exist_ok=True)
        machine, mission = self.out_dir / "machine.yaml", self.out_dir / "mission.yaml"
        header = f"# written by forestnav ros-sim for {self.scenario.source}, seed {self.seed}\n"
        machine.write_text(header + dump_yaml(profile_to_dict(profile)))
        mission.write_text(header + dump_yaml(mission_to_dict(self.scenario.mission)))
        return machine, mission

    # ------------------------------------------------------------------ commands in

    def _on_levels(self, msg: Any) -> None:
        data = list(msg.data)
        if len(data) != 2:
            return
        self._command(TrackLevels(int(data[0]), int(data[1])))

    def _on_twist(self, msg: Any) -> None:
        v, w = msg.linear.x, msg.angular.z
        if not (math.isfinite(v) and math.isfinite(w)):
            return
        self._command(twist_to_levels(Twist(v, w), self.profile.drive))

    def _command(self, levels: TrackLevels) -> None:
        with self._lock:
            self._levels = levels
            self._command_t_s = self.plant.t_s
            self.commands += 1

    # ------------------------------------------------------------------ the physics

    def step(self) -> None:
        plant = self.plant
        with self._lock:
            fresh = plant.t_s - self._command_t_s <= WATCHDOG_S
            levels = self._levels if fresh else ZERO
        if not fresh and not self._tripped and self.commands:
            self.watchdog_trips += 1
        self._tripped = not fresh
        plant.tractor.set_levels(levels)
        plant.advance()
        t = plant.t_s
        if self.pub_clock is not None:
            self.pub_clock.publish(self.M.Clock(clock=self.rospy.Time.from_sec(CLOCK_EPOCH_S + t)))
        self._emit(t)
        if plant.step_index % SCORE_EVERY == 0:
            self.referee.update(t)

    def _stamp(self) -> Any:
        return self.rospy.Time.now()

    def _emit(self, t_s: float) -> None:
        M = self.M
        for m in self.plant.poll(t_s):
            stamp = self._stamp()
            if isinstance(m, GnssFix):
                msg = M.NavSatFix(header=M.header(stamp, "gps"), latitude=m.lat_deg, longitude=m.lon_deg,
                                  altitude=m.alt_m)  # fmt: skip
                msg.status.status = navsat_status(m.mode)
                msg.status.service = M.NavSatStatus.SERVICE_GPS
                var = m.h_sigma_m**2
                msg.position_covariance = [var, 0.0, 0.0, 0.0, var, 0.0, 0.0, 0.0, 4.0 * var]
                msg.position_covariance_type = M.NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN
                self.pub["fix"].publish(msg)
            elif isinstance(m, Imu):
                msg = M.Imu(header=M.header(stamp, "imu_link"))
                msg.orientation_covariance[0] = -1.0  # no orientation estimate
                msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = m.gyro_radps
                a = msg.linear_acceleration
                a.x, a.y, a.z = m.accel_mps2
                self.pub["imu"].publish(msg)
            elif isinstance(m, MagField):
                msg = M.MagneticField(header=M.header(stamp, "imu_link"))
                f = msg.magnetic_field
                f.x, f.y, f.z = (1e-6 * v for v in m.field_ut)
                self.pub["mag"].publish(msg)
            elif isinstance(m, ObstacleBoxes):
                self.pub["obstacles"].publish(self._markers(stamp, m))
            elif isinstance(m, PersonDetections):
                arr = M.PoseArray(header=M.header(stamp, "camera_link"))
                arr.poses = [M.Pose(position=M.Point(x=p.x_m, y=p.y_m, z=0.0), orientation=M.quat(0.0))
                             for p in m.people]  # fmt: skip
                self.pub["people"].publish(arr)
        if self.plant.step_index % SCORE_EVERY == 0:
            pose = self.plant.pose
            msg = M.PoseStamped(header=M.header(self._stamp(), "map"))
            msg.pose.position.x, msg.pose.position.y = pose.x_m, pose.y_m
            msg.pose.orientation = M.quat(pose.yaw_rad)
            self.pub["truth"].publish(msg)

    def _markers(self, stamp: Any, m: ObstacleBoxes) -> Any:
        M = self.M
        out = [M.Marker(header=M.header(stamp, "velodyne"), ns="clusters", id=0, action=M.Marker.DELETEALL)]
        for i, b in enumerate(m.boxes, start=1):
            mk = M.Marker(header=M.header(stamp, "velodyne"), ns="clusters", id=i, type=M.Marker.CUBE,
                          action=M.Marker.ADD)  # fmt: skip
            mk.pose.position.x, mk.pose.position.y, mk.pose.position.z = b.x_m, b.y_m, 0.5
            x, y, z, w = quaternion_z(b.yaw_rad)
            mk.pose.orientation.x, mk.pose.orientation.y, mk.pose.orientation.z, mk.pose.orientation.w = x, y, z, w
            mk.scale.x, mk.scale.y, mk.scale.z = b.length_m, b.width_m, 1.0
            mk.color.r, mk.color.a = 1.0, 0.8
            out.append(mk)
        return M.MarkerArray(markers=out)

    # ------------------------------------------------------------------ real time

    def serve(self, stop: threading.Event, speed: float = 1.0) -> dict[str, Any]:
        """Step at `speed` x real time until the run is over, the duration limit, `stop` or ROS shutdown."""
        start = time.monotonic()
        limit = self.scenario.world.duration_limit_s
        dt = 1.0 / PHYSICS_RATE_HZ
        try:
            while not stop.is_set() and not self.rospy.is_shutdown():
                target = start + (self.plant.step_index + 1) * dt / speed
                delay = target - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                self.step()
                why = self.referee.finished_why(self.plant.t_s, limit)
                if why is not None:
                    self.ended_by = why
                    break
            else:
                self.ended_by = "signal"
        finally:
            self.wall_s = time.monotonic() - start
        return self.summary()

    def summary(self) -> dict[str, Any]:
        return {
            **self.referee.summary(self.scenario, self.seed, self.wall_s, self.ended_by),
            "watchdog_trips": self.watchdog_trips, "commands": self.commands, "drive": self.drive,
        }  # fmt: skip


def run_ros_sim(
    rospy: Any, scenario: Scenario, seed: int | None, drive: str, out: TextIO, out_dir: Path | None, speed: float
) -> dict[str, Any]:
    """The command: announce the documents on the first line, serve, return the summary."""
    import signal

    machine = RosSimMachine(rospy, scenario, seed, drive, out_dir)
    stop = threading.Event()

    def handler(signum: int, frame: object) -> None:
        stop.set()

    old = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        machine_path, mission_path = machine.write_documents()
        out.write(json.dumps({"machine": str(machine_path), "mission": str(mission_path),
                              "sim_clock": machine.sim_clock}) + "\n")  # fmt: skip
        out.flush()
        return machine.serve(stop, speed)
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)
