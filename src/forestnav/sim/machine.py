"""The simulated machine in real time, behind the real interfaces (`forestnav sim-machine`).

- the firmware emulator on a new pseudo-terminal: the microcontroller `drive` talks to;
- the receiver's byte stream on a loopback TCP port: NMEA (GGA + GST, HDT when the world has a
  dual-antenna receiver), or SBP (POS_LLH, IMU_AUX, IMU_RAW, MAG_RAW) with the IMU and magnetometer;
  with NMEA the IMU and magnetometer come as SBP on a second port, as a separate IMU would;
- the LiDAR boxes and the person detections as JSON lines on two more ports (docs/detections.md).

The physics (`SimulatedPlant`, the same as `forestnav run`'s) steps at 100 Hz on a monotonic clock;
the tracks move with the levels the emulated microcontroller applies, so its 0.5 s watchdog acts as
on the machine. A `TruthReferee` scores the run against the truth with the keys of
`forestnav run --json`; the goals count when the true pose reaches them (within the mission's
tolerance plus `TRUTH_SLACK_M`, since the navigator stops on its estimate).

World faults that concern the interfaces: `stream_loss` closes a port's connections and refuses new
ones until it ends; `silent` keeps the connection and sends nothing; `garbage` sends noise;
`link_loss` cuts the serial line both ways (the emulator still runs, so its watchdog zeroes the
outputs). The world's e-stop schedule is not served: on the machine the e-stop is drive's (its
dashboard's button, and the hardware stop that cuts the drive).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import socket
import sys
import tempfile
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from forestnav.actuation.emulator import FirmwareEmulator, PtyEmulatorRunner
from forestnav.config.documents import dump_yaml
from forestnav.config.mission import mission_to_dict
from forestnav.config.profile import MachineProfile, profile_to_dict
from forestnav.control.common import distance_to_segment
from forestnav.core.angles import angle_diff
from forestnav.core.types import GnssFix, GnssHeading, Imu, MagField, ObstacleBoxes, PersonDetections, Segment
from forestnav.drivers.detections import encode_boxes, encode_people
from forestnav.loop import MonotonicClock
from forestnav.metrics import cte_summary, finite_or_none
from forestnav.planning.mission import MissionConfig, arrived
from forestnav.sim import receiver as rx
from forestnav.sim.plant import MOVING_MPS, SimulatedPlant
from forestnav.sim.runner import run_profile
from forestnav.sim.scenario import PHYSICS_RATE_HZ, Scenario

TRUTH_SLACK_M = 0.1  # a goal counts when the true pose is this much beyond the mission's tolerance
STILL_AFTER_LAST_GOAL_S = 10.0  # the run is over once the machine has stood still this long after the last goal
STILL_MPS, STILL_RADPS = 0.01, 0.01
TRACKING_YAW_RAD = math.radians(30.0)  # cross-track error is scored while driving along the line, not turning onto it
SCORE_EVERY = 5  # physics steps between two truth samples (20 Hz, the control rate's default)
UTC0_S = 1_780_308_000.0  # 2026-06-01 10:00:00 UTC: the receiver's time at t = 0
TOW0_S = 1.0 * 86400 + 10 * 3600 + 18  # GPS time of week at t = 0 (a Monday, 18 leap seconds)
ACC_RANGE_G, GYRO_RANGE_DPS = 4.0, 250.0
AUX_PERIOD_S = 1.0  # IMU_AUX (the counts' ranges) this often, so a late client can scale IMU_RAW
MAX_BACKLOG_BYTES = 1 << 20  # a client that reads nothing and falls this far behind is dropped


class LoopbackServer:
    """A TCP port on 127.0.0.1 that streams the same bytes to every client connected to it."""

    def __init__(self, name: str, on_connect: Callable[[], bytes] | None = None) -> None:
        self.name = name
        self._on_connect = on_connect
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._sock.bind(("127.0.0.1", 0))
        self._sock.listen(4)
        self._sock.setblocking(False)
        self.port = self._sock.getsockname()[1]
        self._clients: list[tuple[socket.socket, bytearray]] = []
        self.refusing = False
        self.connections = 0
        self.bytes_sent = 0

    @property
    def url(self) -> str:
        return f"tcp://127.0.0.1:{self.port}"

    @property
    def clients(self) -> int:
        return len(self._clients)

    def service(self) -> None:
        while True:
            try:
                conn, _ = self._sock.accept()
            except (BlockingIOError, InterruptedError):
                break
            if self.refusing:  # the device is away: the connection opens and closes at once
                conn.close()
                continue
            conn.setblocking(False)
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self.connections += 1
            self._clients.append((conn, bytearray(self._on_connect() if self._on_connect else b"")))

    def send(self, data: bytes) -> None:
        for _, buf in self._clients:
            buf += data
        self._flush()

    def _flush(self) -> None:
        alive = []
        for conn, buf in self._clients:
            try:
                while buf:
                    n = conn.send(buf)
                    self.bytes_sent += n
                    del buf[:n]
            except (BlockingIOError, InterruptedError):
                pass
            except OSError:
                conn.close()
                continue
            if len(buf) > MAX_BACKLOG_BYTES:
                conn.close()
                continue
            alive.append((conn, buf))
        self._clients = alive

    def disconnect_all(self) -> None:
        for conn, _ in self._clients:
            conn.close()
        self._clients = []

    def close(self) -> None:
        self.disconnect_all()
        self._sock.close()


class TruthReferee:
    """The run's summary from the truth alone: goals reached by the true pose, cross-track error while
    driving, clearance, people, invariants."""

    def __init__(self, scenario: Scenario, plant: SimulatedPlant, profile: MachineProfile) -> None:
        self.plant = plant
        self.profile = profile
        s = scenario.world.start
        wps = list(scenario.mission.waypoints)
        ends = [(s.x_m, s.y_m), *wps]
        self.segments = [Segment(*a, *b) for a, b in zip(ends, wps, strict=False)]
        cfg = profile.mission
        self.arrival = MissionConfig(cfg.goal_tolerance_m + TRUTH_SLACK_M, cfg.pass_band_m)
        self.goal = 0
        self.cte_m: list[float] = []
        self.distance_m = 0.0
        self.collisions = 0
        self.unsafe_events = 0
        self.min_clearance_m = math.inf
        self.min_person_m = math.inf
        self.standstills = 0
        self._contact = False
        self._last: tuple[float, float] | None = None
        self._still_since: float | None = None
        self._moving = False
        self.done_at_s: float | None = None

    @property
    def goals_total(self) -> int:
        return len(self.segments)

    def update(self, t_s: float) -> None:
        truth = self.plant.truth(t_s, self.profile.safety.person_stop_radius_m)
        pose, v, w = truth.pose, truth.v_mps, self.plant.tractor.w_radps
        if self._last is not None:
            self.distance_m += math.hypot(pose.x_m - self._last[0], pose.y_m - self._last[1])
        self._last = (pose.x_m, pose.y_m)
        if self.goal < self.goals_total:
            seg = self.segments[self.goal]
            if arrived(seg, pose.x_m, pose.y_m, self.arrival):
                self.goal += 1
                if self.goal == self.goals_total:
                    self.done_at_s = t_s
            elif v > MOVING_MPS and abs(angle_diff(pose.yaw_rad, seg.yaw_rad)) < TRACKING_YAW_RAD:
                self.cte_m.append(distance_to_segment(seg, pose.x_m, pose.y_m))
        self.min_clearance_m = min(self.min_clearance_m, truth.clearance_m)
        self.min_person_m = min(self.min_person_m, truth.person_m)
        contact = truth.clearance_m <= 0.0
        self.collisions += contact and not self._contact
        self._contact = contact
        self.unsafe_events += truth.unsafe
        still = abs(v) < STILL_MPS and abs(w) < STILL_RADPS
        if still:
            if self._still_since is None:
                self._still_since = t_s
                if self._moving:
                    self.standstills += 1
            self._moving = False
        else:
            self._still_since = None
            self._moving = self._moving or abs(v) > MOVING_MPS

    def finished(self, t_s: float) -> bool:
        return (
            self.goal == self.goals_total
            and self._still_since is not None
            and t_s - self._still_since >= STILL_AFTER_LAST_GOAL_S
        )

    def cte_summary(self) -> dict[str, float | None]:
        return cte_summary(self.cte_m)

    def finished_why(self, t_s: float, limit_s: float) -> str | None:
        """Why a real-time run is over at `t_s` (None: it goes on)."""
        if self.finished(t_s):
            return f"stood still for {STILL_AFTER_LAST_GOAL_S:g} s after the last goal"
        return "duration limit" if t_s >= limit_s else None

    def summary(self, scenario: Scenario, seed: int, wall_s: float, ended_by: str) -> dict[str, Any]:
        """The keys of `forestnav run --json`, from the truth (the stops are the navigator's to tell)."""
        p = self.profile
        return {
            "scenario": scenario.name,
            "controller": p.controller,
            "planner": p.planner,
            "estimator": p.estimator,
            "seed": seed,
            "completed": self.goal == self.goals_total,
            "goals_reached": self.goal,
            "goals_total": self.goals_total,
            "collisions": self.collisions,
            "min_clearance_m": finite_or_none(self.min_clearance_m) if self.plant.world.obstacles else None,
            **self.cte_summary(),
            "distance_m": self.distance_m,
            "sim_time_s": self.plant.t_s,
            "wall_time_s": wall_s,
            "min_person_distance_m": finite_or_none(self.min_person_m),
            "unsafe_events": self.unsafe_events,
            "stops": {},  # the truth does not know why the machine stopped: the navigator's summary does
            "standstills": self.standstills,
            "ended_by": ended_by,
            "notes": [],
        }


class SimulatedMachine:
    """Everything on the far side of the cable and the receiver's port. `serve()` runs it in real time."""

    def __init__(
        self, scenario: Scenario, seed: int | None = None, gnss_format: str = "sbp", out_dir: Path | None = None
    ) -> None:
        if gnss_format not in ("nmea", "sbp"):
            raise ValueError(f"gnss_format must be nmea or sbp, got {gnss_format!r}")
        self.scenario = scenario
        self.seed = scenario.world.seed if seed is None else seed
        self.gnss_format = gnss_format
        streams = [np.random.default_rng(s) for s in np.random.SeedSequence(self.seed).spawn(8)]
        # the serial link is the real one over the pty here, not the in-process model
        world = scenario.with_world(serial_link=False)
        self.plant = SimulatedPlant(world, streams, imu_on_receiver=gnss_format == "sbp")
        self.profile = run_profile(scenario)
        self.referee = TruthReferee(scenario, self.plant, self.profile)
        self.emulator = FirmwareEmulator()
        self.runner = PtyEmulatorRunner(self.emulator)
        self.gnss = LoopbackServer("gnss", self._imu_header if gnss_format == "sbp" else None)
        self.imu = LoopbackServer("imu", self._imu_header) if gnss_format == "nmea" else None
        self.obstacles = LoopbackServer("obstacles")
        self.people = LoopbackServer("people")
        self.out_dir = out_dir if out_dir is not None else Path(tempfile.mkdtemp(prefix="forestnav-sim-machine-"))
        self._noise = streams[7]  # garbage on a stream: noise from the run's own stream, so reruns match
        self.watchdog_events: list[dict[str, Any]] = []
        self._trips = 0
        self._applied = self.emulator.applied
        self._last_aux_s = 0.0
        self.link_bytes_lost = 0
        self.wall_s = 0.0
        self.ended_by = ""

    # ------------------------------------------------------------------ what drive is given

    def write_documents(self) -> tuple[Path, Path]:
        devices = dataclasses.replace(
            self.profile.devices, gnss=self.gnss.url, gnss_format=self.gnss_format,
            imu=self.imu.url if self.imu is not None else None, port=self.runner.slave_path,
            obstacles=self.obstacles.url, people=self.people.url,
        )  # fmt: skip
        profile = dataclasses.replace(self.profile, devices=devices)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        machine, mission = self.out_dir / "machine.yaml", self.out_dir / "mission.yaml"
        header = f"# written by forestnav sim-machine for {self.scenario.source}, seed {self.seed}\n"
        machine.write_text(header + dump_yaml(profile_to_dict(profile)))
        mission.write_text(header + dump_yaml(mission_to_dict(self.scenario.mission)))
        return machine, mission

    def announce(self) -> dict[str, Any]:
        machine, mission = self.write_documents()
        return {
            "port": self.runner.slave_path, "gnss": self.gnss.url, "gnss_format": self.gnss_format,
            "imu": self.imu.url if self.imu is not None else None, "obstacles": self.obstacles.url,
            "people": self.people.url, "machine": str(machine), "mission": str(mission),
        }  # fmt: skip

    # ------------------------------------------------------------------ one physics step

    def _imu_header(self) -> bytes:
        return rx.sbp_imu_aux(ACC_RANGE_G, GYRO_RANGE_DPS)

    def step(self) -> None:
        plant = self.plant
        t_next = (plant.step_index + 1) / PHYSICS_RATE_HZ
        faults = self.scenario.world.faults
        if any(f.active(t_next) for f in faults.link_loss):
            self._cut_line(t_next)
        else:
            self.runner.pump(t_next)  # the microcontroller's loop(): what the host sent, then its answers
        self._watch(t_next)
        self._applied = self.emulator.applied
        plant.tractor.set_levels(self._applied)
        plant.advance()
        t = plant.t_s
        for server, stream in ((self.gnss, "receiver"), (self.imu, "imu"), (self.obstacles, "obstacles"),
                               (self.people, "people")):
            if server is not None:
                lost = faults.stream_lost(stream, t)
                if lost and not server.refusing:
                    server.disconnect_all()
                server.refusing = lost
                server.service()
        self._emit(t)
        if plant.step_index % SCORE_EVERY == 0:
            self.referee.update(t)

    def _cut_line(self, t_s: float) -> None:
        """The cable is cut: what the host writes is lost, the firmware runs on and its answers go nowhere."""
        with contextlib.suppress(BlockingIOError, OSError):
            while True:
                data = os.read(self.runner.master_fd, 4096)
                if not data:
                    break
                self.link_bytes_lost += len(data)
        self.link_bytes_lost += len(self.emulator.step(t_s))

    def _watch(self, t_s: float) -> None:
        trips = self.emulator.watchdog_trips
        if trips != self._trips:
            self._trips = trips
            last = self.emulator.last_command_ms
            after = None if last is None else round(t_s - last / 1000.0, 3)
            before = [self._applied.left, self._applied.right]
            self.watchdog_events.append({"t_s": round(t_s, 3), "after_last_command_s": after, "levels_before": before})
            sys.stderr.write(f"sim-machine: t={t_s:.2f} s: the microcontroller's watchdog zeroed the outputs"
                             f" (levels were {before[0]}, {before[1]}), {after} s after the last command\n")
            sys.stderr.flush()

    def _emit(self, t_s: float) -> None:
        gnss_out = bytearray()
        imu_out = bytearray()
        obstacles_out = bytearray()
        people_out = bytearray()
        nmea = self.gnss_format == "nmea"
        if t_s - self._last_aux_s >= AUX_PERIOD_S:
            self._last_aux_s = t_s
            imu_out += self._imu_header()
        for m in self.plant.poll(t_s):
            if isinstance(m, Imu):
                imu_out += rx.sbp_imu_raw(m, TOW0_S + m.t_s, ACC_RANGE_G, GYRO_RANGE_DPS)
            elif isinstance(m, MagField):
                imu_out += rx.sbp_mag_raw(m, TOW0_S + m.t_s)
            elif isinstance(m, GnssFix):
                if nmea:
                    gnss_out += rx.gst(UTC0_S + m.t_s, m.h_sigma_m) + rx.gga(m, UTC0_S + m.t_s)
                else:
                    gnss_out += rx.sbp_pos_llh(m, TOW0_S + m.t_s)
            elif isinstance(m, GnssHeading):
                if nmea:
                    gnss_out += rx.hdt(m)
            elif isinstance(m, ObstacleBoxes):
                obstacles_out += encode_boxes(m)
            elif isinstance(m, PersonDetections):
                people_out += encode_people(m)
        if nmea:
            assert self.imu is not None
            self.imu.send(self._garble("imu", t_s, imu_out))
            self.gnss.send(self._garble("receiver", t_s, gnss_out))
        else:
            self.gnss.send(self._garble("receiver", t_s, imu_out + gnss_out))
        self.obstacles.send(self._garble("obstacles", t_s, obstacles_out))
        self.people.send(self._garble("people", t_s, people_out))

    def _garble(self, stream: str, t_s: float, data: bytearray) -> bytes:
        """The stream's bytes, or as many bytes of noise while a `garbage` fault is on (the plant lost the data)."""
        if not self.scenario.world.faults.garbled(stream, t_s):
            return bytes(data)
        n = max(len(data), 16)
        return self._noise.integers(0, 256, n, dtype=np.uint8).tobytes()

    # ------------------------------------------------------------------ real time

    def serve(self, stop: threading.Event, clock: MonotonicClock | None = None) -> dict[str, Any]:
        """Step in real time until the run is over (the referee), the duration limit or `stop`; the summary."""
        clock = clock or MonotonicClock()
        start = clock.now()
        limit = self.scenario.world.duration_limit_s
        dt = 1.0 / PHYSICS_RATE_HZ
        try:
            while not stop.is_set():
                target = start + (self.plant.step_index + 1) * dt
                clock.sleep_until(target)
                while self.plant.step_index * dt <= clock.now() - start - dt:  # catch up after a stall
                    self.step()
                why = self.referee.finished_why(self.plant.t_s, limit)
                if why is not None:
                    self.ended_by = why
                    break
            else:
                self.ended_by = "signal"
        finally:
            self.wall_s = clock.now() - start
            self.close()
        return self.summary()

    def summary(self) -> dict[str, Any]:
        return {
            **self.referee.summary(self.scenario, self.seed, self.wall_s, self.ended_by),
            "gnss_format": self.gnss_format,
            "watchdog_trips": self.emulator.watchdog_trips,
            "watchdog_events": self.watchdog_events,
            "mcu_frames": self.emulator.counters().rx_ok,
            "link_bytes_lost": self.link_bytes_lost,
            "connections": {s.name: s.connections for s in self._servers()},
        }

    def _servers(self) -> list[LoopbackServer]:
        return [s for s in (self.gnss, self.imu, self.obstacles, self.people) if s is not None]

    def close(self) -> None:
        for s in self._servers():
            s.close()
        self.runner.close()


def run_sim_machine(
    scenario: Scenario, seed: int | None, gnss_format: str, out: TextIO, out_dir: Path | None = None
) -> dict[str, Any]:
    """The command: announce the interfaces on the first line, serve until done or signalled, return the summary."""
    import json
    import signal

    machine = SimulatedMachine(scenario, seed, gnss_format, out_dir)
    stop = threading.Event()

    def handler(signum: int, frame: object) -> None:
        stop.set()

    old = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        out.write(json.dumps(machine.announce()) + "\n")
        out.flush()
        return machine.serve(stop)
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)

