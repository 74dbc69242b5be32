"""The foundation's estimator: GNSS position with the lever arm removed, dead-reckoned
between fixes, and a gyro + compass complementary heading with gyro-bias integral. A
dual-antenna GNSS heading, while fresh, takes the compass's place in that loop with a
stronger pull (it is accurate to a fraction of a degree, the compass to several).

Kept as the simple, explainable baseline; the EKF of the sensing issue is the default
once it is registered.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

from forestnav.core.angles import angle_diff, wrap_pi
from forestnav.core.types import FixMode, GnssFix, GnssHeading, Imu, MagField, Measurement, Pose2D, State, Twist
from forestnav.estimation.base import ESTIMATORS, EstimatorSetup
from forestnav.geo.frames import LocalFrame, antenna_to_reference, magnetic_north_yaw_rad
from forestnav.sensing.calibration import MagCalibration


@dataclass(frozen=True)
class SimpleEstimatorConfig:
    heading_gain_per_s: float = 0.5  # pull of the compass on the gyro-integrated yaw
    bias_gain_per_s2: float = 0.02  # integral gain that learns the gyro bias from the compass
    speed_smoothing: float = 0.6  # weight of the previous speed estimate per fix (0 = raw)
    mag_norm_gate: float = 0.08  # reject a compass sample whose |b| is off the expected field by this fraction
    gnss_heading_gain_per_s: float = 5.0  # pull of a dual-antenna heading (0.2 s: it is ~0.5 deg, not ~5 deg, noisy)
    gnss_heading_fresh_s: float = 1.0  # the compass is not used while a GNSS heading is at most this old
    gnss_heading_offset_rad: float = 0.0  # yaw of the antenna baseline (primary -> secondary) in the body frame


class SimpleEstimator:
    def __init__(
        self,
        frame: LocalFrame,
        lever_fwd_m: float,
        lever_left_m: float,
        north_yaw_rad: float,
        mag: MagCalibration | None = None,
        config: SimpleEstimatorConfig | None = None,
    ) -> None:
        self.frame = frame
        self.lever = (lever_fwd_m, lever_left_m)
        self.north_yaw_rad = north_yaw_rad
        self.mag = mag
        self.cfg = config or SimpleEstimatorConfig()
        self._offset = mag.hard_iron_ut if mag is not None else (0.0, 0.0, 0.0)
        matrix = mag.soft_iron if mag is not None else ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
        self._inv = [[float(v) for v in row] for row in matrix]  # plain floats: this runs at 20 Hz in Python
        self.reset()

    def reset(self) -> None:
        self.yaw_rad: float | None = None
        self.bias_radps = 0.0
        self.w_radps = 0.0
        self.v_mps = 0.0
        self._t_imu: float | None = None
        self._fix_xy: tuple[float, float] | None = None
        self._fix_t: float | None = None
        self._fix_mode = FixMode.NONE
        self._heading_t: float | None = None
        self._gnss_heading_t: float | None = None
        self.rejected_mag = 0

    def _mag_yaw(self, m: MagField) -> float | None:
        """Level-ground compass yaw, or None when the sample is disturbed (wrong field magnitude)."""
        h, inv = self._offset, self._inv
        d = (m.field_ut[0] - h[0], m.field_ut[1] - h[1], m.field_ut[2] - h[2])
        bx = inv[0][0] * d[0] + inv[0][1] * d[1] + inv[0][2] * d[2]
        by = inv[1][0] * d[0] + inv[1][1] * d[1] + inv[1][2] * d[2]
        expected = self.mag.field_norm_ut if self.mag is not None else None
        if expected is not None:
            bz = inv[2][0] * d[0] + inv[2][1] * d[1] + inv[2][2] * d[2]
            if abs(math.sqrt(bx * bx + by * by + bz * bz) - expected) > self.cfg.mag_norm_gate * expected:
                self.rejected_mag += 1
                return None
        return wrap_pi(self.north_yaw_rad - math.atan2(by, bx))

    def update(self, now_s: float, measurements: Sequence[Measurement], last_cmd: Twist) -> State:
        cfg = self.cfg
        for m in measurements:
            if isinstance(m, Imu):
                gz = m.gyro_radps[2] - self.bias_radps
                if self._t_imu is not None and self.yaw_rad is not None:
                    self.yaw_rad = wrap_pi(self.yaw_rad + gz * (m.t_s - self._t_imu))
                self._t_imu = m.t_s
                self.w_radps = gz
            elif isinstance(m, MagField):
                g = self._gnss_heading_t
                if g is not None and m.t_s - g <= cfg.gnss_heading_fresh_s:
                    continue  # the GNSS heading leads while fresh; the compass would only pull it off
                yaw_m = self._mag_yaw(m)
                if yaw_m is None:
                    continue
                if self.yaw_rad is None:
                    self.yaw_rad = yaw_m
                else:
                    dt = 1.0 / 20.0 if self._heading_t is None else max(0.0, m.t_s - self._heading_t)
                    err = angle_diff(yaw_m, self.yaw_rad)
                    self.yaw_rad = wrap_pi(self.yaw_rad + cfg.heading_gain_per_s * dt * err)
                    self.bias_radps -= cfg.bias_gain_per_s2 * dt * err
                self._heading_t = m.t_s
            elif isinstance(m, GnssHeading):
                self._on_gnss_heading(m)
            elif isinstance(m, GnssFix) and m.mode != FixMode.NONE and self.yaw_rad is not None:
                ax, ay = self.frame.to_local(m.lat_deg, m.lon_deg)
                x, y = antenna_to_reference(ax, ay, self.yaw_rad, *self.lever)
                if self._fix_xy is not None and self._fix_t is not None and m.t_s > self._fix_t:
                    dt = m.t_s - self._fix_t
                    v_meas = (
                        (x - self._fix_xy[0]) * math.cos(self.yaw_rad) + (y - self._fix_xy[1]) * math.sin(self.yaw_rad)
                    ) / dt
                    self.v_mps = cfg.speed_smoothing * self.v_mps + (1.0 - cfg.speed_smoothing) * v_meas
                self._fix_xy, self._fix_t, self._fix_mode = (x, y), m.t_s, m.mode
        if self.yaw_rad is None or self._fix_xy is None or self._fix_t is None:
            return State(
                now_s,
                Pose2D(0.0, 0.0, self.yaw_rad or 0.0),
                0.0,
                0.0,
                valid=False,
                last_heading_t_s=self._heading_t,
                last_gnss_heading_t_s=self._gnss_heading_t,
            )
        ahead = self.v_mps * max(0.0, now_s - self._fix_t)  # dead-reckon from the last fix to now
        pose = Pose2D(
            self._fix_xy[0] + ahead * math.cos(self.yaw_rad),
            self._fix_xy[1] + ahead * math.sin(self.yaw_rad),
            self.yaw_rad,
        )
        return State(
            t_s=now_s,
            pose=pose,
            v_mps=self.v_mps,
            w_radps=self.w_radps,
            fix_mode=self._fix_mode,
            last_fix_t_s=self._fix_t,
            last_heading_t_s=self._heading_t,
            valid=True,
            last_gnss_heading_t_s=self._gnss_heading_t,
        )

    def _on_gnss_heading(self, m: GnssHeading) -> None:
        """The baseline's true yaw, into the grid frame and the body, pulls the yaw and trains the gyro bias."""
        if not math.isfinite(m.yaw_rad):
            return
        cfg = self.cfg
        yaw_g = wrap_pi(m.yaw_rad + self.frame.convergence_rad - cfg.gnss_heading_offset_rad)
        if self.yaw_rad is None:
            self.yaw_rad = yaw_g
        else:
            last = self._heading_t
            dt = 1.0 / 20.0 if last is None else max(0.0, m.t_s - last)
            err = angle_diff(yaw_g, self.yaw_rad)
            self.yaw_rad = wrap_pi(self.yaw_rad + min(1.0, cfg.gnss_heading_gain_per_s * dt) * err)
            self.bias_radps -= cfg.bias_gain_per_s2 * dt * err
        self._heading_t = m.t_s if self._heading_t is None else max(self._heading_t, m.t_s)
        self._gnss_heading_t = m.t_s if self._gnss_heading_t is None else max(self._gnss_heading_t, m.t_s)


@ESTIMATORS.register("gnss_compass")
def _from_setup(setup: EstimatorSetup, config: SimpleEstimatorConfig | None = None) -> SimpleEstimator:
    north = magnetic_north_yaw_rad(setup.declination_rad, setup.frame.convergence_rad)
    offset = setup.gnss_heading_offset_rad  # the baseline's mounting comes from the profile's mounts
    config = dataclasses.replace(config or SimpleEstimatorConfig(), gnss_heading_offset_rad=offset)
    return SimpleEstimator(setup.frame, setup.lever_fwd_m, setup.lever_left_m, north, setup.mag_calibration, config)


_from_setup.config_type = SimpleEstimatorConfig  # type: ignore[attr-defined]  # the profile's estimators section
