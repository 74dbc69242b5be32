"""Drive calibration on the machine path, hardware in the loop without the hardware.

Behind the "cable": the firmware emulator over a real pty applies the levels the host's
SerialLink sends, a TractorModel moves with the levels the emulator applies, and the
simulated GNSS and IMU are encoded as the bytes a Duro would send (SBP MSG_POS_LLH,
MSG_IMU_AUX, MSG_IMU_RAW; NMEA GGA for the NMEA case) into in-memory byte sources.
The clock is simulated: the backend's `sleep` advances this world. Real time only bounds
how long we wait for bytes to cross the pty; nothing asserts a wall-clock duration.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import select
import socket
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from forestnav.actuation import protocol as p
from forestnav.actuation.calibrate_drive import RampConfig, calibrate_drive, slope_speed_mps
from forestnav.actuation.emulator import FirmwareEmulator, PtyEmulatorRunner
from forestnav.actuation.link import LinkLostError, SerialLink
from forestnav.actuation.machine_backend import (
    MachineBackendConfig,
    MachineDriveBackend,
    reference_speed_mps,
)
from forestnav.cli import build_parser
from forestnav.commands.calibrate_drive import calibrate_on, run_machine
from forestnav.core.errors import CalibrationError
from forestnav.core.types import FixMode, GnssFix, Pose2D, TrackLevels
from forestnav.drivers.nmea import NmeaParser
from forestnav.drivers.sbp import SbpParser
from forestnav.drivers.streams import StreamReader
from forestnav.sim import receiver as rx
from forestnav.sim.drive_backend import SimDriveBackend
from forestnav.sim.scenario import Scenario, load_scenario
from forestnav.sim.sensors import GnssModel, ImuModel
from forestnav.sim.tractor import TractorConfig, TractorModel

pytestmark = pytest.mark.skipif(not hasattr(os, "openpty"), reason="needs a pty")

SQUARE = Path(__file__).resolve().parents[2] / "scenarios" / "square.yaml"
DT_S = 0.01  # physics and IMU step, as SimDriveBackend
GNSS_EVERY = 10  # GNSS at 10 Hz
TOW0_S = 345_600.0  # receiver time of week at simulated t = 0 (a Thursday, 00:00 GPS)
ACC_RANGE_G = 4.0  # the IMU's ranges as MSG_IMU_AUX announces them
GYRO_RANGE_DPS = 250.0
WAIT_S = 0.5  # real-time bound on bytes crossing the pty
CFG = RampConfig(step_level=2)


class MemorySource:
    """A ByteSource the simulated receiver writes into."""

    def __init__(self) -> None:
        self.buf = bytearray()

    def read(self, max_bytes: int) -> bytes:
        out = bytes(self.buf[:max_bytes])
        del self.buf[:max_bytes]
        return out

    def close(self) -> None:
        pass


class SimulatedMachine:
    """Everything on the far side of the serial port and the receiver's stream, on one simulated clock."""

    def __init__(self, scenario: Scenario, seed: int, gnss_format: str = "sbp", open_link: bool = True) -> None:
        gnss_rng, imu_rng = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2))
        self.scenario = scenario
        self.runner = PtyEmulatorRunner(FirmwareEmulator())
        self.link = SerialLink.open(self.runner.slave_path, now_s=0.0) if open_link else None
        self.tcp: socket.socket | None = None  # when set, what the receiver sends goes out on this connection
        self.tractor = TractorModel(scenario.world.tractor, Pose2D(0.0, 0.0, 0.0))
        self.gnss = GnssModel(scenario.world.sensors, scenario.frame, gnss_rng)
        self.imu = ImuModel(scenario.world.sensors.imu, imu_rng)
        self.gnss_format = gnss_format
        self.gnss_out = MemorySource()
        self.imu_out = MemorySource() if gnss_format == "nmea" else self.gnss_out  # NMEA carries no IMU
        self.imu_out.buf += rx.sbp_imu_aux(ACC_RANGE_G, GYRO_RANGE_DPS)
        self.k = 0  # physics steps since t = 0
        self.fix_mode = scenario.world.gnss_mode
        self.float_from_s: float | None = None  # the fix degrades to RTK float from here
        self.cut_at_s: float | None = None
        self.cut_both_ways = True  # False: only the MCU -> host line is cut (the MCU still hears the host)
        self.applied_log: list[tuple[float, TrackLevels]] = []
        self.distance_m = 0.0

    @property
    def t_s(self) -> float:
        return self.k * DT_S

    def clock(self) -> float:
        return self.t_s

    def cut(self) -> bool:
        return self.cut_at_s is not None and self.t_s >= self.cut_at_s - 1e-9

    def _pump(self) -> None:
        """The firmware's loop() at the current time, with whatever the host wrote since the last one."""
        if not self.cut():
            select.select([self.runner.master_fd], [], [], 0.0)
            self.runner.pump(self.t_s)
        elif self.cut_both_ways:
            self.runner.emulator.step(self.t_s)  # the firmware still runs: only the cable is cut
        else:
            data = b""
            with contextlib.suppress(BlockingIOError):
                data = os.read(self.runner.master_fd, 4096)
            self.runner.emulator.feed(data, self.t_s)  # its answers go nowhere

    def sleep(self, dt_s: float) -> None:
        if not self.cut():  # the host has just written a command: let it reach the emulator
            select.select([self.runner.master_fd], [], [], WAIT_S)
        self._pump()
        for _ in range(round(dt_s / DT_S)):
            self.tractor.set_levels(self.runner.emulator.applied)
            x0, y0 = self.tractor.x_m, self.tractor.y_m
            self.tractor.step(DT_S)
            self.k += 1
            tr = self.tractor
            self.distance_m += math.hypot(tr.x_m - x0, tr.y_m - y0)
            imu = self.imu.sample(self.t_s, DT_S, tr.w_radps, tr.accel_mps2, tr.v_mps)
            self.imu_out.buf += rx.sbp_imu_raw(imu, TOW0_S + self.t_s, ACC_RANGE_G, GYRO_RANGE_DPS)
            if self.k % GNSS_EVERY == 0:
                mode = self.fix_mode
                if self.float_from_s is not None and self.t_s >= self.float_from_s:
                    mode = FixMode.RTK_FLOAT
                fix = self.gnss.sample(self.t_s, GNSS_EVERY * DT_S, tr.x_m, tr.y_m, tr.yaw_rad, mode)
                if fix is not None:
                    self._send_fix(fix)
            self._pump()
            self.applied_log.append((self.t_s, self.runner.emulator.applied))
        if self.tcp is not None:
            self.tcp.sendall(self.gnss_out.read(1 << 20))
        if not self.cut() and self.link is not None:  # the acks are on their way back: let them reach the host
            select.select([self.link.port.fileno()], [], [], WAIT_S)

    def _send_fix(self, fix: GnssFix) -> None:
        if self.gnss_format == "nmea":
            self.gnss_out.buf += rx.gga(fix, self.t_s)  # time of day from the simulated time
        else:
            self.gnss_out.buf += rx.sbp_pos_llh(fix, TOW0_S + self.t_s)

    def backend(self) -> MachineDriveBackend:
        if self.gnss_format == "nmea":
            streams = [StreamReader(self.gnss_out, NmeaParser()), StreamReader(self.imu_out, SbpParser())]
        else:
            streams = [StreamReader(self.gnss_out, SbpParser())]
        assert self.link is not None
        s = self.scenario.world.sensors
        cfg = MachineBackendConfig(antenna_fwd_m=s.antenna_fwd_m, antenna_left_m=s.antenna_left_m)
        return MachineDriveBackend(self.link, streams, self.clock, self.sleep, config=cfg)

    def close(self) -> None:
        if self.link is not None:
            self.link.close()
        if self.tcp is not None:
            self.tcp.close()
        self.runner.close()


def scenario_with(straight: float, turn: float, saturation: float = 110.0) -> Scenario:
    sc = load_scenario(SQUARE)
    return sc.with_world(tractor=TractorConfig(deadband_straight_level=straight,
                                               deadband_turn_level=turn, saturation_level=saturation))


@pytest.fixture
def machine_factory() -> Iterator[list[SimulatedMachine]]:
    made: list[SimulatedMachine] = []
    yield made
    for m in made:
        m.close()


def new_machine(made: list[SimulatedMachine], sc: Scenario, seed: int = 3, fmt: str = "sbp",
                open_link: bool = True) -> SimulatedMachine:
    m = SimulatedMachine(sc, seed, fmt, open_link)
    made.append(m)
    return m


def host_commands(m: SimulatedMachine) -> list[TrackLevels]:
    """Commands the host wrote that are still unread in the pty (after a cut)."""
    data = bytearray()
    for _ in range(20):
        if not select.select([m.runner.master_fd], [], [], 0.05)[0]:
            break
        data += os.read(m.runner.master_fd, 4096)
    frames = p.FrameDecoder(accept=p.HOST_TO_MCU, check_sequence=False).feed(bytes(data))
    return [msg.levels for msg in map(p.parse_message, frames) if isinstance(msg, p.Command)]


# ------------------------------------------------------------------------------ the whole calibration


@pytest.mark.parametrize(("straight", "turn"), [(66.0, 82.0), (58.0, 90.0)])
def test_machine_backend_over_the_serial_link_recovers_the_simulator_backends_levels(
        machine_factory: list[SimulatedMachine], straight: float, turn: float) -> None:
    sc = scenario_with(straight, turn)
    m = new_machine(machine_factory, sc)
    hil = calibrate_on(m.backend(), CFG).table()
    sim = calibrate_drive(SimDriveBackend(sc, seed=3), CFG).table()
    keys = ("linear_min_level", "linear_max_level", "angular_min_level", "angular_max_level")
    for k in keys:
        assert abs(int(hil[k]) - int(sim[k])) <= 1, (k, hil[k], sim[k])
    # and both find the configured machine, within the simulator test's tolerance
    assert abs(int(hil["linear_min_level"]) - straight) <= 3
    assert abs(int(hil["angular_min_level"]) - turn) <= 3
    assert abs(int(hil["linear_max_level"]) - 110) <= 3
    assert float(hil["speed_per_level_mps"]) == pytest.approx(1.3 / (110 - straight), rel=0.1)
    # the levels reached the tracks through the firmware, and the calibration ended at zero
    assert max(lv.right for _, lv in m.applied_log) == CFG.last_level
    assert m.runner.emulator.applied == TrackLevels(0, 0)
    assert m.runner.emulator.counters().watchdog_trips == 0
    assert m.link is not None
    st = m.link.status(m.t_s)
    assert st.ok and st.missed_acks == 0 and st.nacked == 0


# ------------------------------------------------------------------------------ link loss


@pytest.mark.parametrize("both_ways", [True, False], ids=["cable-cut", "mcu-tx-cut"])
def test_a_link_cut_mid_ramp_zeroes_the_levels_and_raises_link_lost(
        machine_factory: list[SimulatedMachine], both_ways: bool) -> None:
    m = new_machine(machine_factory, scenario_with(66.0, 82.0))
    m.cut_at_s = 34.0  # 3 s rest, then 1.5 s per level from 40 in steps of 2: level 80, moving
    m.cut_both_ways = both_ways
    with pytest.raises(LinkLostError, match=re.escape("serial link lost at t=34.300 s")) as err:
        calibrate_on(m.backend(), CFG)
    assert err.value.now_s == pytest.approx(34.3)  # the link's 0.3 s timeout, on the simulated clock
    assert m.tractor.v_mps > 0.3  # it was moving when the link went
    if both_ways:
        # nothing reaches the firmware; the host's last word was zero, and the firmware zeroes by itself
        cmds = host_commands(m)
        # level 80 at 34.00 .. 34.30 s (the last one finds the link lost), then zero (backend, then CLI finally)
        assert cmds[:7] == [TrackLevels(80, 80)] * 7 and cmds[7:] == [TrackLevels(0, 0)] * 2
        # the last command crossed at 33.95 s: the firmware drives until 0.5 s after it, then zeroes
        m.runner.emulator.step(34.44)
        assert m.runner.emulator.applied == TrackLevels(80, 80)
        m.runner.emulator.step(34.45)
        assert m.runner.emulator.applied == TrackLevels(0, 0)
        assert m.runner.emulator.watchdog_state is p.WatchdogState.TRIPPED
    else:
        # the firmware still hears the host: the zero command itself stops the tracks, before any watchdog
        select.select([m.runner.master_fd], [], [], WAIT_S)
        m.runner.emulator.feed(os.read(m.runner.master_fd, 4096), 34.3)
        assert m.runner.emulator.applied == TrackLevels(0, 0)
        assert m.runner.emulator.watchdog_state is p.WatchdogState.ACTIVE
        assert m.runner.emulator.counters().watchdog_trips == 0


def test_ctrl_c_during_the_cli_machine_run_zeroes_the_levels(machine_factory: list[SimulatedMachine]) -> None:
    """The CLI's machine path end to end: the pty by path, the receiver over loopback TCP, Ctrl-C at 8 s."""
    m = new_machine(machine_factory, scenario_with(66.0, 82.0), open_link=False)
    server = socket.create_server(("127.0.0.1", 0))
    host, port = server.getsockname()[:2]
    args = build_parser(["calibrate-drive"]).parse_args(
        ["calibrate-drive", "--port", m.runner.slave_path, "--gnss", f"tcp://{host}:{port}", "--gnss-format", "sbp",
         "--antenna=-0.6,0.8", "--yes-the-area-is-clear"])

    def sleep(dt_s: float) -> None:
        if m.tcp is None:
            m.tcp, _ = server.accept()  # run_machine has connected by the first sleep
            server.close()
        if m.t_s >= 8.0:
            raise KeyboardInterrupt
        m.sleep(dt_s)

    with pytest.raises(KeyboardInterrupt):
        run_machine(args, CFG, m.clock, sleep)
    assert m.t_s == pytest.approx(8.0, abs=0.06)
    assert m.runner.emulator.applied == TrackLevels(46, 46)  # the ramp was running (3 s rest, 40, 42, 44, 46)
    select.select([m.runner.master_fd], [], [], WAIT_S)
    m.runner.pump(m.t_s)  # what the host sent on its way out
    assert m.runner.emulator.applied == TrackLevels(0, 0)
    assert m.runner.emulator.counters().watchdog_trips == 0  # zeroed by the host's command, not the watchdog


# ------------------------------------------------------------------------------ fix quality


def test_a_float_fix_is_refused_before_the_machine_moves(machine_factory: list[SimulatedMachine]) -> None:
    sc = scenario_with(66.0, 82.0).with_world(gnss_mode=FixMode.RTK_FLOAT)
    m = new_machine(machine_factory, sc, fmt="nmea")  # GGA quality 5, IMU on a separate SBP stream
    with pytest.raises(CalibrationError, match="GNSS fix was rtk_float at rest, before ramping; "
                                               "calibration needs rtk_fixed"):
        calibrate_on(m.backend(), CFG)
    assert m.t_s == pytest.approx(3.0 + 0.05, abs=0.06)  # connect, then the 3 s rest: no ramp
    assert m.distance_m == 0.0
    assert all(lv == TrackLevels(0, 0) for _, lv in m.applied_log)


def test_a_fix_that_degrades_to_float_mid_ramp_stops_the_calibration(
        machine_factory: list[SimulatedMachine]) -> None:
    m = new_machine(machine_factory, scenario_with(66.0, 82.0))
    m.float_from_s = 12.0
    with pytest.raises(CalibrationError, match=r"GNSS fix was rtk_float while holding levels \((\d+), \1\)"):
        calibrate_on(m.backend(), CFG)
    assert m.t_s < 12.0 + 1.5 + 0.06  # within the hold in which it happened
    select.select([m.runner.master_fd], [], [], WAIT_S)
    m.runner.pump(m.t_s)
    assert m.runner.emulator.applied == TrackLevels(0, 0)  # zeroed by the host, not by a watchdog
    assert m.runner.emulator.counters().watchdog_trips == 0


def test_nmea_gnss_with_a_separate_imu_stream_measures_the_straight_ramp(
        machine_factory: list[SimulatedMachine]) -> None:
    m = new_machine(machine_factory, scenario_with(66.0, 82.0), fmt="nmea")
    b = m.backend()
    b.rest(3.0)
    speeds = [b.hold(TrackLevels(lv, lv), 1.5, 1.0)[0] for lv in (60, 88, 120)]
    b.stop()
    # standing (only RTK noise, below the ramp's 0.05 m/s moving threshold); 22/44 of the top speed; the top speed
    assert speeds[0] == pytest.approx(0.0, abs=CFG.moving_speed_mps)
    assert speeds[1] == pytest.approx(1.3 * 22 / 44, rel=0.05)
    assert speeds[2] == pytest.approx(1.3, rel=0.05)


# ------------------------------------------------------------------------------ pure helpers


def test_reference_speed_removes_the_lever_arm_without_a_heading() -> None:
    # straight: the antenna moves like the reference point
    assert reference_speed_mps(1.0, 0.0, -0.6, 0.8) == pytest.approx(1.0)
    # a drifting straight run: w = 0.03 rad/s adds w * left = 0.024 m/s at the antenna... taken back off
    assert reference_speed_mps(math.hypot(1.3 - 0.024, -0.018), 0.03, -0.6, 0.8) == pytest.approx(1.3)
    # v = 1, w = 0.1, r = (-0.6, 0.8): antenna body velocity (1 - 0.08, -0.06)
    assert reference_speed_mps(math.hypot(0.92, -0.06), 0.1, -0.6, 0.8) == pytest.approx(1.0)


def test_slope_speed_is_the_least_squares_ground_speed() -> None:
    ts = [0.0, 0.1, 0.2, 0.3, 0.4]
    assert slope_speed_mps(ts, [0.3 * t for t in ts], [0.4 * t + 5.0 for t in ts]) == pytest.approx(0.5)
