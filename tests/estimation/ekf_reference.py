"""Frozen copy of the numpy EKF (forestnav.estimation.ekf before the hand-written rewrite): the test oracle.

Test-only. The filter is the original code verbatim; it is not registered as a plugin
(the name "ekf" belongs to the real one), and the magnetometer heading chain it used
(calibration apply, tilt compensation, the complementary attitude filter) is copied
below as it was, so that changes to forestnav.sensing are checked against it too. The
dual-antenna heading update (GnssHeading) was added to both later; here it is written in
the same numpy form as the magnetometer's, as the oracle for the hand-written one.

Planar extended Kalman filter for the tractor's reference point (local ENU).

After robot_localization's ekf_localization_node (Moore & Stouch 2014, "A Generalized
Extended Kalman Filter Implementation for the Robot Operating System"): prediction from a
motion model driven by the last command, partial updates from each sensor, Mahalanobis
gating of outliers, prediction only through sensor gaps, covariance by GNSS fix quality.

State s = [x_m, y_m, yaw_rad, v_mps, w_radps, gyro_bias_radps, speed_scale]:
- x, y: reference point (centre of the footprint) in the local UTM-grid frame;
- v relaxes to speed_scale * v_cmd with time constant tau_v (the drive train's lag), and
  speed_scale (~1) learns the track slip, so dead reckoning through a GNSS dropout uses
  the speed actually achieved, not the commanded one;
- w relaxes to w_cmd with tau_w; the gyro measures w + gyro_bias.
Measurements: gyro z (Imu), antenna position (GnssFix, lever arm inside h(s)), magnetometer
yaw (MagField, calibrated and tilt-compensated by sensing.heading).

Late measurements (t_s before the filter's time, within ``history_s``) are shifted to the
current time by the motion the filter predicted since then, with the growth of the
position covariance over that interval added to R (a first-order form of Larsen et al.
1998, "Incorporation of time delayed measurements in a discrete-time Kalman filter").
"""

from __future__ import annotations

import math
from collections import Counter, deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from forestnav.core.angles import angle_diff, wrap_pi
from forestnav.core.types import FixMode, GnssFix, GnssHeading, Imu, MagField, Measurement, Pose2D, State, Twist
from forestnav.geo.frames import LocalFrame, antenna_to_reference, reference_to_antenna
from forestnav.sensing.calibration import MagCalibration

X, Y, YAW, V, W, BG, KV = range(7)
N_STATE = 7
FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class EkfConfig:
    """EKF tuning; every value in the unit its name says."""

    # GNSS 1-sigma horizontal position noise per fix mode
    sigma_rtk_fixed_m: float = 0.02
    sigma_rtk_float_m: float = 0.4
    sigma_dgps_m: float = 0.7
    sigma_single_m: float = 1.5
    use_reported_sigma: bool = False  # take max(mode sigma, receiver's h_sigma_m)
    # other sensors
    sigma_gyro_radps: float = 0.01  # per gyro sample
    sigma_mag_yaw_rad: float = math.radians(3.0)  # per magnetometer yaw
    declination_deg: float = 0.0  # magnetic declination at the site (east positive)
    use_gyro: bool = True
    use_mag: bool = True
    mag_norm_gate: float | None = 0.1
    sigma_gnss_heading_rad: float = math.radians(0.5)
    gnss_heading_offset_rad: float = 0.0
    use_gnss_heading: bool = True
    gnss_heading_fresh_s: float = 2.0
    # process model
    tau_v_s: float = 0.5  # speed response time constant of the drive train
    tau_w_s: float = 0.3  # yaw-rate response time constant
    accel_noise_mps2: float = 0.3  # white acceleration driving v
    yaw_accel_noise_radps2: float = 0.5  # white angular acceleration driving w
    pos_noise_m_per_sqrt_s: float = 0.02  # unmodelled lateral slip and vibration
    yaw_noise_rad_per_sqrt_s: float = 0.002
    gyro_bias_walk_radps_per_sqrt_s: float = 2e-4
    speed_scale_walk_per_sqrt_s: float = 0.003
    max_step_s: float = 0.05  # longer predictions are split into steps of at most this
    # initial uncertainty
    init_sigma_speed_mps: float = 0.2
    init_sigma_yaw_rate_radps: float = 0.1
    init_sigma_gyro_bias_radps: float = 0.01
    init_sigma_speed_scale: float = 0.1
    # outlier gating (squared Mahalanobis distance) and recovery
    gate_chi2_position: float = 13.8  # 2 dof, p = 0.999
    gate_chi2_heading: float = 10.8  # 1 dof, p = 0.999
    reinit_after_rejections: int = 5  # consecutive rejected fixes ...
    reinit_after_s: float = 2.0  # ... spanning at least this long -> the fix really moved
    history_s: float = 2.0  # how late a measurement may be and still be used

    def sigma_for(self, fix: GnssFix) -> float:
        base = {
            FixMode.RTK_FIXED: self.sigma_rtk_fixed_m,
            FixMode.RTK_FLOAT: self.sigma_rtk_float_m,
            FixMode.DGPS: self.sigma_dgps_m,
            FixMode.SINGLE: self.sigma_single_m,
        }.get(fix.mode, math.inf)
        if self.use_reported_sigma and math.isfinite(fix.h_sigma_m):
            base = max(base, fix.h_sigma_m)
        return base


class ReferenceEkf:
    """The ``"ekf"`` estimator: fuses GNSS, gyro and magnetometer into a State."""

    def __init__(
        self,
        frame: LocalFrame,
        lever_fwd_m: float,
        lever_left_m: float,
        mag_calibration: MagCalibration | None = None,
        config: EkfConfig | None = None,
    ) -> None:
        self.frame = frame
        self.lever_fwd_m = lever_fwd_m
        self.lever_left_m = lever_left_m
        self.mag_calibration = mag_calibration
        self.config = config or EkfConfig()
        self.reset()

    # ------------------------------------------------------------------ public

    def reset(self) -> None:
        c = self.config
        self.s = np.zeros(N_STATE)
        self.s[KV] = 1.0
        self.P = np.diag(
            [
                1e6,
                1e6,
                math.pi**2,
                c.init_sigma_speed_mps**2,
                c.init_sigma_yaw_rate_radps**2,
                c.init_sigma_gyro_bias_radps**2,
                c.init_sigma_speed_scale**2,
            ]
        )
        self.t_s: float | None = None
        self.has_position = False
        self.has_heading = False
        self.fix_mode = FixMode.NONE
        self.last_fix_t_s: float | None = None
        self.last_heading_t_s: float | None = None
        self.last_gnss_heading_t_s: float | None = None
        self._pending_fix: tuple[float, float, float, float, FixMode] | None = None  # (t, x_ant, y_ant, sigma, mode)
        self._pos_rejects: list[float] = []  # times of consecutive rejected fixes
        self._yaw_rejects: list[float] = []
        self._gnss_yaw_rejects: list[float] = []
        # (t_s, predicted-only antenna x, y and yaw accumulated since reset, P) for late measurements
        self._history: deque[tuple[float, FloatArray, FloatArray]] = deque()
        self._odo = np.zeros(3)
        self._cmd = Twist()
        self.heading = _HeadingEstimator(
            calibration=self.mag_calibration,
            declination_rad=math.radians(self.config.declination_deg),
            convergence_rad=self.frame.convergence_rad,
            filter_kind=None,  # the EKF filters; a lagging input would bias it in turns
        )
        self.accepted: Counter[str] = Counter()
        self.rejected: Counter[str] = Counter()
        self.reinits = 0
        self._eye = np.eye(N_STATE)
        self._q = self._q_per_s()

    def update(self, now_s: float, measurements: Sequence[Measurement], last_cmd: Twist) -> State:
        self._cmd = last_cmd
        if self.t_s is None:
            self.t_s = min([now_s, *(m.t_s for m in measurements)])
        imu_batch: list[Imu] = []
        for m in sorted(measurements, key=lambda m: m.t_s):
            if isinstance(m, Imu):
                imu_batch.append(m)
            elif isinstance(m, GnssFix | MagField | GnssHeading):
                self._on_imu_batch(imu_batch)  # the filter must reach the fix's time with what came before
                imu_batch = []
                if isinstance(m, GnssFix):
                    self._on_fix(m)
                elif isinstance(m, MagField):
                    self._on_mag(m)
                else:
                    self._on_gnss_heading(m)
        self._on_imu_batch(imu_batch)
        self._predict_to(now_s)
        return self.state()

    def state(self) -> State:
        s, P = self.s, self.P
        valid = self.has_position and self.has_heading
        return State(
            t_s=float(self.t_s if self.t_s is not None else 0.0),
            pose=Pose2D(float(s[X]), float(s[Y]), float(wrap_pi(s[YAW]))),
            v_mps=float(s[V]),
            w_radps=float(s[W]),
            cov_xy_m2=(float(P[X, X]), float(P[X, Y]), float(P[Y, Y])),
            var_yaw_rad2=float(P[YAW, YAW]),
            fix_mode=self.fix_mode,
            last_fix_t_s=self.last_fix_t_s,
            last_heading_t_s=self.last_heading_t_s,
            valid=valid,
            last_gnss_heading_t_s=self.last_gnss_heading_t_s,
        )

    # ------------------------------------------------------------------ prediction

    def _predict_to(self, t_s: float) -> None:
        assert self.t_s is not None
        dt_total = t_s - self.t_s
        if dt_total <= 0.0:
            return
        steps = max(1, math.ceil(dt_total / self.config.max_step_s))
        dt = dt_total / steps
        lf, ll = self.lever_fwd_m, self.lever_left_m
        for _ in range(steps):
            s = self.s
            yaw_before = float(s[YAW])
            bx, by = reference_to_antenna(float(s[X]), float(s[Y]), yaw_before, lf, ll)
            self._predict(dt)
            s = self.s
            ax, ay = reference_to_antenna(float(s[X]), float(s[Y]), float(s[YAW]), lf, ll)
            # motion of the prediction alone: corrections applied later must not shift a late fix
            self._odo[0] += ax - bx
            self._odo[1] += ay - by
            self._odo[2] += angle_diff(float(s[YAW]), yaw_before)
        self.t_s = t_s
        self._remember()

    _H_GYRO = np.array([[0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0]])  # gyro z = yaw rate + bias

    def _q_per_s(self) -> FloatArray:
        c = self.config
        return np.diag(
            [
                c.pos_noise_m_per_sqrt_s**2,
                c.pos_noise_m_per_sqrt_s**2,
                c.yaw_noise_rad_per_sqrt_s**2,
                c.accel_noise_mps2**2,
                c.yaw_accel_noise_radps2**2,
                c.gyro_bias_walk_radps_per_sqrt_s**2,
                c.speed_scale_walk_per_sqrt_s**2,
            ]
        )

    def _predict(self, dt: float) -> None:
        c = self.config
        s = self.s
        yaw, v = s[YAW], s[V]
        cy, sy = math.cos(yaw), math.sin(yaw)
        av = 1.0 - math.exp(-dt / c.tau_v_s)
        aw = 1.0 - math.exp(-dt / c.tau_w_s)
        v_cmd, w_cmd = self._cmd.v_mps, self._cmd.w_radps
        F = self._eye.copy()
        F[X, YAW] = -v * sy * dt
        F[X, V] = cy * dt
        F[Y, YAW] = v * cy * dt
        F[Y, V] = sy * dt
        F[YAW, W] = dt
        F[V, V] = 1.0 - av
        F[V, KV] = av * v_cmd
        F[W, W] = 1.0 - aw
        s[X] += v * cy * dt
        s[Y] += v * sy * dt
        s[YAW] = wrap_pi(s[YAW] + s[W] * dt)
        s[V] += av * (s[KV] * v_cmd - v)
        s[W] += aw * (w_cmd - s[W])
        self.P = F @ self.P @ F.T + self._q * dt

    def _remember(self) -> None:
        assert self.t_s is not None
        self._history.append((self.t_s, self._odo.copy(), self.P.copy()))
        while self._history and self._history[0][0] < self.t_s - self.config.history_s:
            self._history.popleft()

    def _snapshot_at(self, t_s: float) -> tuple[FloatArray, FloatArray] | None:
        """(predicted motion, P) remembered closest to t_s (None if t_s is older than the history)."""
        if not self._history or t_s < self._history[0][0] - 1e-9:
            return None
        best = min(self._history, key=lambda h: abs(h[0] - t_s))
        return best[1], best[2]

    def _advance(self, t_meas: float) -> bool:
        """Predict to a measurement's time; False when it is late (t_meas < filter time)."""
        assert self.t_s is not None
        if t_meas >= self.t_s:
            self._predict_to(t_meas)
            return True
        return False

    # ------------------------------------------------------------------ correction

    def _correct(
        self,
        z: FloatArray,
        h: FloatArray,
        H: FloatArray,
        R: FloatArray,
        gate: float,
        angle_rows: tuple[int, ...] = (),
    ) -> tuple[bool, float]:
        if H.shape[0] == 1:
            return self._correct_scalar(z, h, H, R, gate, bool(angle_rows))
        nu = z - h
        for i in angle_rows:
            nu[i] = angle_diff(z[i], h[i])
        S = H @ self.P @ H.T + R
        S_inv = _inv_small(S)
        if S_inv is None:
            return False, math.inf
        d2 = float(nu @ S_inv @ nu)
        if d2 > gate:
            return False, d2
        K = self.P @ H.T @ S_inv
        self.s = self.s + K @ nu
        self.s[YAW] = wrap_pi(self.s[YAW])
        P = self.P - K @ (H @ self.P)
        self.P = 0.5 * (P + P.T)  # the short form, re-symmetrised: a third of the Joseph form's cost
        return True, d2

    def _correct_scalar(
        self, z: FloatArray, h: FloatArray, H: FloatArray, R: FloatArray, gate: float, angle: bool
    ) -> tuple[bool, float]:
        """The same update for one measurement: P H^T is a vector and S a number (a few numpy calls)."""
        nu = angle_diff(float(z[0]), float(h[0])) if angle else float(z[0] - h[0])
        pht = self.P @ H[0]
        s_var = float(H[0] @ pht) + float(R[0, 0])
        if s_var <= 0.0:
            return False, math.inf
        d2 = nu * nu / s_var
        if d2 > gate:
            return False, d2
        k = pht / s_var
        self.s = self.s + k * nu
        self.s[YAW] = wrap_pi(self.s[YAW])
        P = self.P - np.outer(k, pht)
        self.P = 0.5 * (P + P.T)
        return True, d2

    def _antenna_h(self, s: FloatArray) -> tuple[FloatArray, FloatArray]:
        xa, ya = reference_to_antenna(s[X], s[Y], s[YAW], self.lever_fwd_m, self.lever_left_m)
        cy, sy = math.cos(s[YAW]), math.sin(s[YAW])
        lf, ll = self.lever_fwd_m, self.lever_left_m
        H = np.zeros((2, N_STATE))
        H[0, X] = 1.0
        H[1, Y] = 1.0
        H[0, YAW] = -sy * lf - cy * ll
        H[1, YAW] = cy * lf - sy * ll
        return np.array([xa, ya]), H

    def _on_fix(self, fix: GnssFix) -> None:
        c = self.config
        sigma = c.sigma_for(fix)
        if not math.isfinite(sigma) or not (math.isfinite(fix.lat_deg) and math.isfinite(fix.lon_deg)):
            self.rejected["gnss_no_fix"] += 1
            return
        xa, ya = self.frame.to_local(fix.lat_deg, fix.lon_deg)
        if not self.has_position:
            self._pending_fix = (fix.t_s, xa, ya, sigma, fix.mode)
            self._advance(fix.t_s)
            if self.has_heading:
                self._init_position()
            return
        z = np.array([xa, ya])
        R = np.eye(2) * sigma**2
        on_time = self._advance(fix.t_s)
        if not on_time:
            shifted = self._shift_late(fix.t_s, z, R)
            if shifted is None:
                self.rejected["gnss_too_late"] += 1
                return
            z, R = shifted
            self.accepted["gnss_late"] += 1
        h, H = self._antenna_h(self.s)
        ok, _ = self._correct(z, h, H, R, c.gate_chi2_position)
        if ok:
            self._pos_rejects.clear()
            self.accepted["gnss"] += 1
            self.fix_mode = fix.mode
            self.last_fix_t_s = fix.t_s if self.last_fix_t_s is None else max(self.last_fix_t_s, fix.t_s)
            return
        self.rejected["gnss_gate"] += 1
        self._pos_rejects.append(fix.t_s)
        span = self._pos_rejects[-1] - self._pos_rejects[0]
        if len(self._pos_rejects) >= c.reinit_after_rejections and span >= c.reinit_after_s:
            # the receiver has really moved (or the filter drifted): trust the fix again
            self._pending_fix = (fix.t_s, xa, ya, sigma, fix.mode)
            self._init_position()
            self.reinits += 1
            self._pos_rejects.clear()

    def _init_position(self) -> None:
        assert self._pending_fix is not None
        t_fix, xa, ya, sigma, mode = self._pending_fix
        xr, yr = antenna_to_reference(xa, ya, self.s[YAW], self.lever_fwd_m, self.lever_left_m)
        self.s[X], self.s[Y] = xr, yr
        lever = math.hypot(self.lever_fwd_m, self.lever_left_m)
        var = sigma**2 + (lever**2) * min(self.P[YAW, YAW], 1.0)
        self.P[X, :] = 0.0
        self.P[:, X] = 0.0
        self.P[Y, :] = 0.0
        self.P[:, Y] = 0.0
        self.P[X, X] = self.P[Y, Y] = var
        self.has_position = True
        self.fix_mode = mode
        self.last_fix_t_s = t_fix
        self._pending_fix = None

    def _shift_late(self, t_meas: float, z: FloatArray, R: FloatArray) -> tuple[FloatArray, FloatArray] | None:
        snap = self._snapshot_at(t_meas)
        if snap is None:
            return None
        odo_then, P_then = snap
        growth = np.clip(np.diag(self.P[:2, :2] - P_then[:2, :2]), 0.0, None)
        return z + (self._odo[:2] - odo_then[:2]), R + np.diag(growth)

    def _on_imu_batch(self, batch: list[Imu]) -> None:
        """Fuse the IMU samples that arrived between two other measurements as one.

        The mean of n white-noise gyro samples is one measurement with variance sigma^2 / n,
        taken at their mean time; over a control tick (50 ms) the state barely moves, so this
        gives the filter the same information at a fifth of the cost of fusing 100 Hz samples.
        """
        n = len(batch)
        if n == 0:
            return
        g = [sum(b.gyro_radps[i] for b in batch) / n for i in range(3)]
        a = [sum(b.accel_mps2[i] for b in batch) / n for i in range(3)]
        self.heading.update_imu(Imu(batch[-1].t_s, (g[0], g[1], g[2]), (a[0], a[1], a[2])))
        if not self.config.use_gyro:
            return
        t_mean = sum(b.t_s for b in batch) / n
        if not self._advance(t_mean):
            self.rejected["gyro_late"] += n  # the gyro is frequent: late samples are simply dropped
            return
        z = np.array([g[2]])
        h = np.array([self.s[W] + self.s[BG]])
        R = np.array([[self.config.sigma_gyro_radps**2 / n]])
        self._correct(z, h, self._H_GYRO, R, math.inf)
        self.accepted["gyro"] += n

    def _on_mag(self, mag: MagField) -> None:
        if not self.config.use_mag:
            return
        gate, cal = self.config.mag_norm_gate, self.mag_calibration
        if gate is not None and cal is not None and math.isfinite(cal.field_norm_ut) and cal.field_norm_ut > 0.0:
            field = (np.asarray(mag.field_ut) - np.asarray(cal.hard_iron_ut)) @ np.asarray(cal.soft_iron).T
            if abs(float(np.linalg.norm(field)) / cal.field_norm_ut - 1.0) > gate:
                self.rejected["mag_norm"] += 1
                return
        yaw = self.heading.update_mag(mag)
        if yaw is None:
            self.rejected["mag_invalid"] += 1
            return
        c = self.config
        if not self.has_heading:
            self._advance(mag.t_s)
            self.s[YAW] = yaw
            self.P[YAW, :] = 0.0
            self.P[:, YAW] = 0.0
            self.P[YAW, YAW] = c.sigma_mag_yaw_rad**2
            self.has_heading = True
            self.last_heading_t_s = mag.t_s
            if self._pending_fix is not None:
                self._init_position()
            return
        z = np.array([yaw])
        R = np.array([[c.sigma_mag_yaw_rad**2]])
        if not self._advance(mag.t_s):
            snap = self._snapshot_at(mag.t_s)
            if snap is None:
                self.rejected["mag_too_late"] += 1
                return
            z = np.array([wrap_pi(yaw + self._odo[2] - snap[0][2])])
            R = R + max(0.0, self.P[YAW, YAW] - snap[1][YAW, YAW])
        H = np.zeros((1, N_STATE))
        H[0, YAW] = 1.0
        ok, _ = self._correct(z, np.array([self.s[YAW]]), H, R, c.gate_chi2_heading, angle_rows=(0,))
        if ok:
            self._yaw_rejects.clear()
            self.accepted["mag"] += 1
            self.last_heading_t_s = mag.t_s if self.last_heading_t_s is None else max(self.last_heading_t_s, mag.t_s)
            return
        self.rejected["mag_gate"] += 1
        self._yaw_rejects.append(mag.t_s)
        span = self._yaw_rejects[-1] - self._yaw_rejects[0]
        if len(self._yaw_rejects) >= c.reinit_after_rejections and span >= c.reinit_after_s:
            g = self.last_gnss_heading_t_s
            if g is not None and mag.t_s - g <= c.gnss_heading_fresh_s:
                self._yaw_rejects.clear()
                return
            self.s[YAW] = yaw
            self.P[YAW, YAW] = max(self.P[YAW, YAW], c.sigma_mag_yaw_rad**2)
            self.reinits += 1
            self._yaw_rejects.clear()

    def _on_gnss_heading(self, head: GnssHeading) -> None:
        c = self.config
        if not c.use_gnss_heading:
            return
        if not math.isfinite(head.yaw_rad):
            self.rejected["gnss_heading_invalid"] += 1
            return
        yaw = wrap_pi(head.yaw_rad + self.frame.convergence_rad - c.gnss_heading_offset_rad)
        var = c.sigma_gnss_heading_rad**2
        if c.use_reported_sigma and math.isfinite(head.sigma_rad):
            var = max(c.sigma_gnss_heading_rad, head.sigma_rad) ** 2
        if not self.has_heading:
            self._advance(head.t_s)
            self.s[YAW] = yaw
            self.P[YAW, :] = 0.0
            self.P[:, YAW] = 0.0
            self.P[YAW, YAW] = var
            self.has_heading = True
            self.last_heading_t_s = self.last_gnss_heading_t_s = head.t_s
            self.accepted["gnss_heading_init"] += 1
            if self._pending_fix is not None:
                self._init_position()
            return
        z = np.array([yaw])
        R = np.array([[var]])
        if not self._advance(head.t_s):
            snap = self._snapshot_at(head.t_s)
            if snap is None:
                self.rejected["gnss_heading_too_late"] += 1
                return
            z = np.array([wrap_pi(yaw + self._odo[2] - snap[0][2])])
            R = R + max(0.0, self.P[YAW, YAW] - snap[1][YAW, YAW])
            self.accepted["gnss_heading_late"] += 1
        H = np.zeros((1, N_STATE))
        H[0, YAW] = 1.0
        ok, _ = self._correct(z, np.array([self.s[YAW]]), H, R, c.gate_chi2_heading, angle_rows=(0,))
        if ok:
            self._gnss_yaw_rejects.clear()
            self.accepted["gnss_heading"] += 1
            for name in ("last_gnss_heading_t_s", "last_heading_t_s"):
                prev = getattr(self, name)
                setattr(self, name, head.t_s if prev is None else max(prev, head.t_s))
            return
        self.rejected["gnss_heading_gate"] += 1
        self._gnss_yaw_rejects.append(head.t_s)
        span = self._gnss_yaw_rejects[-1] - self._gnss_yaw_rejects[0]
        if len(self._gnss_yaw_rejects) >= c.reinit_after_rejections and span >= c.reinit_after_s:
            xa, ya = reference_to_antenna(self.s[X], self.s[Y], self.s[YAW], self.lever_fwd_m, self.lever_left_m)
            self.s[X], self.s[Y] = antenna_to_reference(xa, ya, yaw, self.lever_fwd_m, self.lever_left_m)
            self.s[YAW] = yaw
            self.P[YAW, YAW] = max(self.P[YAW, YAW], var)
            self.reinits += 1
            self._gnss_yaw_rejects.clear()


def _inv_small(S: FloatArray) -> FloatArray | None:
    """Inverse of the 1x1 or 2x2 innovation covariance in closed form (numpy's general inverse costs 30 us)."""
    if S.shape == (1, 1):
        return None if S[0, 0] <= 0.0 else np.array([[1.0 / S[0, 0]]])
    if S.shape == (2, 2):
        det = S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]
        if det <= 0.0:
            return None
        inv2: FloatArray = np.array([[S[1, 1], -S[0, 1]], [-S[1, 0], S[0, 0]]], dtype=np.float64) / det
        return inv2
    try:
        out: FloatArray = np.linalg.inv(S)
    except np.linalg.LinAlgError:
        return None
    return out


# ---------------------------------------------------------------------------- frozen heading chain


def _level_field(field_b: FloatArray, roll_rad: float, pitch_rad: float) -> tuple[float, float, float]:
    x, y, z = (float(v) for v in field_b)
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    y1, z1 = cr * y - sr * z, sr * y + cr * z  # Rx(roll)
    return cp * x + sp * z1, y1, -sp * x + cp * z1  # Ry(pitch)


def _mag_yaw_rad(
    field_b: FloatArray, roll_rad: float, pitch_rad: float, declination_rad: float, convergence_rad: float
) -> float:
    hx, hy, _ = _level_field(field_b, roll_rad, pitch_rad)
    if hx == 0.0 and hy == 0.0:
        return math.nan
    return wrap_pi(math.pi / 2.0 - declination_rad - math.atan2(hy, hx) + convergence_rad)


class _HeadingEstimator:
    """sensing.heading.HeadingEstimator as it was, without the optional yaw filter (the EKF uses none)."""

    def __init__(
        self,
        calibration: MagCalibration | None,
        declination_rad: float,
        convergence_rad: float,
        filter_kind: str | None,
    ) -> None:
        assert filter_kind is None
        self.calibration = calibration
        self.declination_rad = declination_rad
        self.convergence_rad = convergence_rad
        self.attitude = _ComplementaryFilter()
        self.last_yaw_rad: float | None = None
        self.last_t_s: float | None = None

    def update_imu(self, imu: Imu) -> None:
        self.attitude.update(imu)

    def update_mag(self, mag: MagField) -> float | None:
        field = np.asarray(mag.field_ut, dtype=float)
        if not np.isfinite(field).all():
            return None
        if self.calibration is not None:
            cal = self.calibration
            field = (field - np.asarray(cal.hard_iron_ut, dtype=float)) @ np.asarray(cal.soft_iron, dtype=float).T
        roll, pitch = self.attitude.roll_pitch if self.attitude.initialized else (0.0, 0.0)
        yaw = _mag_yaw_rad(field, roll, pitch, self.declination_rad, self.convergence_rad)
        if math.isnan(yaw):
            return None
        self.last_yaw_rad = yaw
        self.last_t_s = mag.t_s
        return yaw


# ---------------------------------------------------------------------------- frozen attitude filter (sensing.attitude)

G_MPS2 = 9.80665
Quat = tuple[float, float, float, float]


def quat_mul(a: Quat, b: Quat) -> Quat:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def quat_normalize(q: Quat) -> Quat:
    n = math.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2)
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def quat_rotate(q: Quat, v: tuple[float, float, float]) -> tuple[float, float, float]:
    """Rotate v by q (body -> world for a body-to-world q)."""
    w, x, y, z = q
    vx, vy, vz = v
    # v' = v + 2 w (u x v) + 2 u x (u x v), u = (x, y, z)
    cx, cy, cz = y * vz - z * vy, z * vx - x * vz, x * vy - y * vx
    return (
        vx + 2.0 * (w * cx + y * cz - z * cy),
        vy + 2.0 * (w * cy + z * cx - x * cz),
        vz + 2.0 * (w * cz + x * cy - y * cx),
    )


def quat_to_rpy(q: Quat) -> tuple[float, float, float]:
    """Roll, pitch, yaw (rad) of a body-to-ENU quaternion, ZYX convention (R = Rz Ry Rx)."""
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def accel_roll_pitch(accel_mps2: tuple[float, float, float]) -> tuple[float, float]:
    """Roll and pitch (rad) of a level-at-rest accelerometer reading (+g on z when level)."""
    ax, ay, az = accel_mps2
    return math.atan2(ay, az), math.atan2(-ax, math.hypot(ay, az))


def adaptive_gain(gain: float, accel_mps2: tuple[float, float, float], lo: float = 0.1, hi: float = 0.2) -> float:
    """Valenti eq. 60: full gain while | |a| - g | / g < lo, none above hi, linear between."""
    err = abs(math.sqrt(sum(a * a for a in accel_mps2)) - G_MPS2) / G_MPS2
    if err < lo:
        return gain
    if err < hi:
        return gain * (hi - err) / (hi - lo)
    return 0.0


@dataclass(frozen=True)
class ComplementaryConfig:
    """imu_tools' defaults."""

    gain_acc: float = 0.01  # accelerometer correction gain per update (0..1)
    adaptive: bool = True  # scale the gain down under non-gravitational acceleration
    adaptive_lo: float = 0.1  # fraction of g below which the full gain applies
    adaptive_hi: float = 0.2  # fraction of g above which no correction applies
    bias_estimation: bool = True
    bias_alpha: float = 0.01  # gyro-bias low-pass gain while steady
    steady_accel_tol: float = 0.1  # | |a| - g | below this (m/s^2) counts as steady
    steady_dw_tol_radps: float = 0.01  # change of angular rate between samples below this
    steady_w_tol_radps: float = 0.2  # |w - bias| below this on every axis
    slerp_threshold: float = 0.9  # dq.w below this -> SLERP instead of LERP


class _ComplementaryFilter:
    """Stateful roll/pitch filter fed with Imu samples (times from the samples)."""

    def __init__(self, config: ComplementaryConfig | None = None) -> None:
        self.config = config or ComplementaryConfig()
        self.reset()

    def reset(self) -> None:
        self.q: Quat = (1.0, 0.0, 0.0, 0.0)
        self.bias_radps: list[float] = [0.0, 0.0, 0.0]
        self._t_s: float | None = None
        self._last_w: tuple[float, float, float] | None = None
        self.initialized = False

    @property
    def roll_pitch(self) -> tuple[float, float]:
        r, p, _ = quat_to_rpy(self.q)
        return r, p

    def _init_from_accel(self, a: tuple[float, float, float]) -> None:
        roll, pitch = accel_roll_pitch(a)
        cr, sr = math.cos(roll / 2), math.sin(roll / 2)
        cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
        self.q = (cr * cp, sr * cp, cr * sp, -sr * sp)  # Rz(0) Ry(pitch) Rx(roll)
        self.initialized = True

    def _update_bias(self, w: tuple[float, float, float], a: tuple[float, float, float]) -> None:
        c = self.config
        a_norm = math.sqrt(sum(v * v for v in a))
        steady = abs(a_norm - G_MPS2) < c.steady_accel_tol and self._last_w is not None
        if steady and self._last_w is not None:
            steady = all(abs(w[i] - self._last_w[i]) < c.steady_dw_tol_radps for i in range(3)) and all(
                abs(w[i] - self.bias_radps[i]) < c.steady_w_tol_radps for i in range(3)
            )
        if steady:
            for i in range(3):
                self.bias_radps[i] += c.bias_alpha * (w[i] - self.bias_radps[i])
        self._last_w = w

    def update(self, imu: Imu) -> tuple[float, float]:
        """Consume one sample; returns (roll_rad, pitch_rad)."""
        c = self.config
        a = imu.accel_mps2
        if not self.initialized:
            if math.sqrt(sum(v * v for v in a)) > 0.0:
                self._init_from_accel(a)
            self._t_s = imu.t_s
            self._last_w = imu.gyro_radps
            return self.roll_pitch
        dt = 0.0 if self._t_s is None else imu.t_s - self._t_s
        self._t_s = imu.t_s
        if dt < 0.0 or dt > 1.0:
            dt = 0.0  # a late or long-delayed sample is not integrated
        if c.bias_estimation:
            self._update_bias(imu.gyro_radps, a)
        wx, wy, wz = (imu.gyro_radps[i] - self.bias_radps[i] for i in range(3))
        # prediction: q <- q (x) [1, w dt / 2]
        q = self.q
        q = quat_normalize(quat_mul(q, (1.0, 0.5 * wx * dt, 0.5 * wy * dt, 0.5 * wz * dt)))
        a_norm = math.sqrt(sum(v * v for v in a))
        if a_norm > 0.0:
            gain = adaptive_gain(c.gain_acc, a, c.adaptive_lo, c.adaptive_hi) if c.adaptive else c.gain_acc
            gx, gy, gz = quat_rotate(q, (a[0] / a_norm, a[1] / a_norm, a[2] / a_norm))
            gz = max(gz, -1.0 + 1e-9)
            d0 = math.sqrt((gz + 1.0) * 0.5)
            # world-frame rotation taking the measured up to +z (conjugate of Valenti's dq_acc)
            dq = (d0, gy / (2.0 * d0), -gx / (2.0 * d0), 0.0)
            dq = _scale_correction(dq, gain, c.slerp_threshold)
            q = quat_normalize(quat_mul(dq, q))
        self.q = q
        return self.roll_pitch


def _scale_correction(dq: Quat, gain: float, threshold: float) -> Quat:
    """Valenti eqs. 50-52: LERP towards identity by gain, SLERP for a large correction."""
    if dq[0] > threshold:
        return quat_normalize(((1.0 - gain) + gain * dq[0], gain * dq[1], gain * dq[2], gain * dq[3]))
    angle = math.acos(max(-1.0, min(1.0, dq[0])))
    s = math.sin(angle)
    if s < 1e-12:
        return (1.0, 0.0, 0.0, 0.0)
    ka = math.sin((1.0 - gain) * angle) / s
    kb = math.sin(gain * angle) / s
    return quat_normalize((ka + kb * dq[0], kb * dq[1], kb * dq[2], kb * dq[3]))
