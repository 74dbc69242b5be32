"""The real machine as a drive-calibration backend: levels through the serial link to the
microcontroller, motion measured by the GNSS receiver's RTK positions and its gyro.

Per control period (`period_s`, 0.05 s like the navigator's 20 Hz tick) the backend sends
the held levels with `SerialLink.send_levels` and reads what the receiver streams sent
(`StreamReader.poll`). Over the measure window:

- forward speed = least-squares slope of the antenna's local positions against the receiver's
  own epoch times, corrected to the reference point by the body-frame lever arm (below);
- yaw rate = mean gyro z, less the bias learnt during the first rest (as SimDriveBackend).

A calibration on a worse fix than RTK fixed is meaningless (decimetre noise over a 1 s window
is a speed error of the order of the dead band's speed), so the backend refuses it: before the
first motion, and at every level, it raises CalibrationError naming the fix it had.

Time and waiting are injected (`clock`, `sleep`): the CLI passes time.monotonic and time.sleep,
tests a simulated clock whose `sleep` advances a simulated machine. On any error, the link's
included, the levels are zeroed before the error propagates.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from forestnav.actuation.calibrate_drive import slope_speed_mps
from forestnav.actuation.link import LinkLostError, LinkState, LinkStatus, SerialLink
from forestnav.core.errors import CalibrationError, ConfigError, LinkError
from forestnav.core.types import FixMode, GnssFix, Imu, Measurement, TrackLevels
from forestnav.drivers.streams import StreamReader
from forestnav.geo.frames import LocalFrame

ZERO_LEVELS = TrackLevels(0, 0)


@dataclass(frozen=True)
class MachineBackendConfig:
    period_s: float = 0.05  # one command per control period, as the navigator sends them
    min_fix: FixMode = FixMode.RTK_FIXED  # worse fixes are refused
    min_fixes_per_window: int = 3  # a slope needs at least this many positions in the measure window
    antenna_fwd_m: float = 0.0  # antenna lever arm in the body frame (x forward, y left)
    antenna_left_m: float = 0.0
    connect_timeout_s: float = 2.0  # the microcontroller must answer within this after opening

    def __post_init__(self) -> None:
        if not self.period_s > 0.0:
            raise ConfigError(f"machine backend period_s must be > 0 s, got {self.period_s}")
        if self.min_fixes_per_window < 2:
            raise ConfigError(f"min_fixes_per_window must be >= 2, got {self.min_fixes_per_window}")


@dataclass(frozen=True, slots=True)
class _Received:
    rx_s: float  # host time of the poll that returned it (windows are cut on this clock)
    meas: Measurement


def reference_speed_mps(antenna_speed_mps: float, w_radps: float, fwd_m: float, left_m: float) -> float:
    """Forward speed of the reference point from the antenna's ground speed and the yaw rate.

    Rigid body: in the body frame the antenna moves at (v - w*left, w*fwd), so
    v = w*left + sqrt(|v_ant|^2 - (w*fwd)^2). Needs no absolute heading, which the
    calibration does not have. Takes the root of forward driving (v > w*left, the straight
    ramp); in a spin the other root may be the true one, but the turning ramp uses only w.
    """
    cross = w_radps * fwd_m
    along_sq = max(0.0, antenna_speed_mps * antenna_speed_mps - cross * cross)
    return w_radps * left_m + math.sqrt(along_sq)



class MachineDriveBackend:
    """DriveBackend for the machine: SerialLink out, receiver streams (GNSS + IMU) in."""

    def __init__(
        self,
        link: SerialLink,
        streams: Sequence[StreamReader],
        clock: Callable[[], float],
        sleep: Callable[[float], None],
        frame: LocalFrame | None = None,
        config: MachineBackendConfig | None = None,
    ) -> None:
        if not streams:
            raise ConfigError("the machine backend needs at least one receiver stream")
        self.link = link
        self.streams = tuple(streams)
        self.clock = clock
        self.sleep = sleep
        self.frame = frame  # None: the first fix becomes the datum (only differences matter here)
        self.config = config if config is not None else MachineBackendConfig()
        self.gyro_bias_radps = 0.0
        self._calibrated_bias = False
        self._connected = False
        self.last_status: LinkStatus | None = None
        self.commands_sent = 0

    # ------------------------------------------------------------------ DriveBackend

    def hold(self, levels: TrackLevels, duration_s: float, measure_s: float) -> tuple[float, float]:
        received = self._drive(levels, duration_s, measure_s)
        fixes = [r for r in received if isinstance(r.meas, GnssFix)]
        gyro = [r.meas.gyro_radps[2] for r in received if isinstance(r.meas, Imu)]
        try:
            self._check_fixes(fixes, f"while holding levels ({levels.left}, {levels.right})")
            if not gyro:
                raise CalibrationError(
                    f"no gyro samples in the last {measure_s:g} s at levels ({levels.left}, {levels.right});"
                    " the receiver stream stopped sending IMU data"
                )
            if len(fixes) < self.config.min_fixes_per_window:
                raise CalibrationError(
                    f"only {len(fixes)} GNSS fixes in the last {measure_s:g} s at levels ({levels.left}, "
                    f"{levels.right}); a speed needs {self.config.min_fixes_per_window} (is the receiver at >= 5 Hz?)"
                )
        except CalibrationError:
            self.stop()
            raise
        w = float(np.mean(gyro)) - self.gyro_bias_radps
        ts, xs, ys = self._positions([r.meas for r in fixes if isinstance(r.meas, GnssFix)],
                                     [r.rx_s for r in fixes])
        v_ant = slope_speed_mps(ts, xs, ys)
        return reference_speed_mps(v_ant, w, self.config.antenna_fwd_m, self.config.antenna_left_m), w

    def rest(self, duration_s: float) -> None:
        if self._calibrated_bias:
            self._drive(ZERO_LEVELS, duration_s, 0.0)
            return
        # the first rest, before any motion: learn the gyro bias and refuse a bad fix while still parked
        received = self._drive(ZERO_LEVELS, duration_s, duration_s)
        fixes = [r for r in received if isinstance(r.meas, GnssFix)]
        gyro = [r.meas.gyro_radps[2] for r in received if isinstance(r.meas, Imu)]
        try:
            if not fixes:
                raise CalibrationError(
                    f"no GNSS fix from the receiver in {duration_s:g} s at rest; check the --gnss stream and format"
                )
            self._check_fixes(fixes, "at rest, before ramping")
            if not gyro:
                raise CalibrationError(
                    f"no gyro samples in {duration_s:g} s at rest: the turning ramp needs the receiver's IMU"
                    " (SBP MSG_IMU_RAW after MSG_IMU_AUX; an NMEA stream has none, add --imu)"
                )
        except CalibrationError:
            self.stop()
            raise
        self.gyro_bias_radps = float(np.mean(gyro))
        self._calibrated_bias = True

    # ------------------------------------------------------------------ lifecycle

    def connect(self) -> LinkStatus:
        """Send zero levels each period until the microcontroller answers (raises LinkLostError if it never does)."""
        start = self.clock()
        tick = start
        while True:
            now = self.clock()
            st = self.link.send_levels(ZERO_LEVELS, now)
            self.commands_sent += 1
            self.last_status = st
            if st.ok:
                self._connected = True
                return st
            if st.state is LinkState.LOST or now - start >= self.config.connect_timeout_s:
                raise LinkLostError(st.reason or "the microcontroller did not answer", now)
            self._poll_streams()  # keep the receiver buffers drained while waiting
            tick += self.config.period_s
            self.sleep(max(0.0, tick - self.clock()))

    def stop(self) -> None:
        """Zero the levels, best effort: if this frame is lost too, the firmware zeroes 0.5 s after the last one."""
        try:
            self.last_status = self.link.send_levels(ZERO_LEVELS, self.clock())
            self.commands_sent += 1
        except (LinkError, OSError, ValueError):
            pass

    # ------------------------------------------------------------------ internals

    def _drive(self, levels: TrackLevels, duration_s: float, measure_s: float) -> list[_Received]:
        """Hold levels for duration_s, one command per period; return what arrived over the last measure_s."""
        if not self._connected:
            self.connect()
        period = self.config.period_s
        start = self.clock()
        end = start + duration_s
        measure_from = end - measure_s
        out: list[_Received] = []
        tick = start
        try:
            while True:
                now = self.clock()
                if now >= end - 1e-9:
                    for m in self._poll_streams():  # what arrived during the last period
                        out.append(_Received(now, m))
                    break
                st = self.link.send_levels(levels, now)
                self.commands_sent += 1
                self.last_status = st
                if not st.ok:
                    raise LinkLostError(st.reason or f"link {st.state.value}", now)
                # a poll returns what was measured over the last period: keep it once that period is in the window
                in_window = now >= measure_from + period - 1e-9
                for m in self._poll_streams():
                    if in_window:
                        out.append(_Received(now, m))
                tick += period
                self.sleep(max(0.0, min(tick, end) - self.clock()))
        except BaseException:
            self.stop()  # link loss, a receiver error, Ctrl-C: the machine must not keep the levels
            raise
        return out

    def _poll_streams(self) -> list[Measurement]:
        out: list[Measurement] = []
        for reader in self.streams:
            out.extend(reader.poll(None))  # None: keep the receiver's own epoch times for the slope
        return out

    def _check_fixes(self, fixes: Sequence[_Received], when: str) -> None:
        worst = min((r.meas.mode for r in fixes if isinstance(r.meas, GnssFix)), default=None)
        if worst is not None and worst < self.config.min_fix:
            raise CalibrationError(
                f"GNSS fix was {worst.label} {when}; calibration needs {self.config.min_fix.label}"
                " (a float fix makes the speeds meaningless): wait for RTK fixed and run again"
            )

    def _positions(
        self, fixes: Sequence[GnssFix], rx_s: Sequence[float]
    ) -> tuple[list[float], list[float], list[float]]:
        if self.frame is None:
            self.frame = LocalFrame(fixes[0].lat_deg, fixes[0].lon_deg)
        frame = self.frame
        xy = [frame.to_local(f.lat_deg, f.lon_deg) for f in fixes]
        ts = [f.t_s for f in fixes]
        if any(b <= a for a, b in itertools.pairwise(ts)):
            ts = list(rx_s)  # the receiver's epochs are not increasing (no time in its sentences): use arrival
        return ts, [p[0] for p in xy], [p[1] for p in xy]
