"""Planar extended Kalman filter for the tractor's reference point (local ENU).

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
yaw (MagField, calibrated and tilt-compensated by sensing.heading), dual-antenna heading
(GnssHeading: the baseline's true yaw turned into the UTM grid by the meridian convergence,
minus the baseline's yaw in the body frame, is an absolute yaw measurement, H = e_YAW).

Late measurements (t_s before the filter's time, within ``history_s``) are shifted to the
current time by the motion the filter predicted since then, with the growth of the
position covariance over that interval added to R (a first-order form of Larsen et al.
1998, "Incorporation of time delayed measurements in a discrete-time Kalman filter").

The algebra is written out by hand in Python floats because numpy's per-call overhead
dominates 7×7 algebra (about 2.5 us a call, and a tick needed a hundred). P is kept as its
28 unique entries (upper triangle, row-major: symmetric by construction), unpacked into
locals named p<row><col> with x y t(yaw) v w b(gyro bias) k(speed scale); F = I + seven
known terms and the sparse H rows make F P F^T, P H^T and the updates short explicit sums.
It computes the same filter as the numpy form it replaced (tests/estimation/ekf_reference.py)
to rounding.
"""

from __future__ import annotations

import dataclasses
import math
from bisect import bisect_left
from collections import Counter, deque
from collections.abc import Sequence
from dataclasses import dataclass
from operator import attrgetter

import numpy as np
from numpy.typing import NDArray

from forestnav.core.types import FixMode, GnssFix, GnssHeading, Imu, MagField, Measurement, Pose2D, State, Twist
from forestnav.estimation.base import ESTIMATORS, EstimatorSetup
from forestnav.geo.frames import LocalFrame, antenna_to_reference, reference_to_antenna
from forestnav.sensing.calibration import MagCalibration
from forestnav.sensing.heading import HeadingEstimator

X, Y, YAW, V, W, BG, KV = range(7)
N_STATE = 7
FloatArray = NDArray[np.float64]


FUTURE_TOLERANCE_S = 1.0  # an input stamped this far past the tick's time is a clock error: counted, not used
MAX_PREDICT_STEPS = 1000  # the most steps one prediction takes (50 s at the default 0.05 s step)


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
    sigma_mag_yaw_rad: float = math.radians(20.0)  # per magnetometer yaw: 1/f compass noise is slow; GNSS + gyro lead
    declination_deg: float = 0.0  # magnetic declination at the site (east positive)
    use_gyro: bool = True
    use_mag: bool = True
    # a steel mass or a running engine adds a field, and such a sample's heading cannot be trusted
    mag_norm_gate: float | None = 0.1  # refuse a compass sample whose calibrated |B| is off the site's by this fraction
    # dual-antenna GNSS heading: the baseline vector's ~5 mm RTK-fixed error across a 1 m baseline is ~0.3 deg;
    # 0.5 deg leaves room for mount flex and the time-correlated multipath that white noise ignores
    sigma_gnss_heading_rad: float = math.radians(0.5)  # taken as max(this, reported) with use_reported_sigma
    gnss_heading_offset_rad: float = 0.0  # yaw of the antenna baseline (primary -> secondary) in the body frame
    use_gnss_heading: bool = True
    gnss_heading_fresh_s: float = 2.0  # a dual-antenna heading this recent vetoes re-initialising yaw from the mag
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


# index of P[i][j] in the 28 stored entries (upper triangle, row-major)
_IDX = [[(min(i, j) * (2 * N_STATE - min(i, j) + 1)) // 2 + abs(j - i) for j in range(N_STATE)] for i in range(N_STATE)]
_XX, _XY, _YY, _TT = _IDX[X][X], _IDX[X][Y], _IDX[Y][Y], _IDX[YAW][YAW]
_BY_TIME = attrgetter("t_s")  # a C-level sort key
_PI = math.pi
_TWO_PI = 2.0 * math.pi  # wrap_pi inlined as (a + pi) % 2pi - pi: the same result without a call


class EkfEstimator:
    """The ``"ekf"`` estimator: fuses GNSS, gyro and magnetometer into a State.

    The state lives in ``_s`` (7 floats) and the covariance in ``_P`` (its 28 unique
    entries); ``s`` and ``P`` give them as numpy arrays (copies; assign to replace).
    """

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
        self._s: list[float] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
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
        self.last_heading_t_s: float | None = None  # any absolute heading (magnetometer or GNSS)
        self.last_gnss_heading_t_s: float | None = None
        self._pending_fix: tuple[float, float, float, float, FixMode] | None = None  # (t, x_ant, y_ant, sigma, mode)
        self._pos_rejects: list[float] = []  # times of consecutive rejected fixes
        self._yaw_rejects: list[float] = []
        self._gnss_yaw_rejects: list[float] = []
        # (t_s, predicted-only antenna x, y and yaw accumulated since reset, P_xx, P_yy, P_yawyaw): all of
        # the past that a late measurement needs
        self._history: deque[tuple[float, float, float, float, float, float, float]] = deque()
        self._odo_x = self._odo_y = self._odo_yaw = 0.0
        self._cmd = Twist()
        self.heading = HeadingEstimator(
            calibration=self.mag_calibration,
            declination_rad=math.radians(self.config.declination_deg),
            convergence_rad=self.frame.convergence_rad,
            filter_kind=None,  # the EKF filters; a lagging input would bias it in turns
        )
        self.accepted: Counter[str] = Counter()
        self.rejected: Counter[str] = Counter()
        self.reinits = 0
        self._q = (
            c.pos_noise_m_per_sqrt_s**2,
            c.pos_noise_m_per_sqrt_s**2,
            c.yaw_noise_rad_per_sqrt_s**2,
            c.accel_noise_mps2**2,
            c.yaw_accel_noise_radps2**2,
            c.gyro_bias_walk_radps_per_sqrt_s**2,
            c.speed_scale_walk_per_sqrt_s**2,
        )
        self._var_gyro = c.sigma_gyro_radps**2
        # EkfConfig.sigma_for's table, built once (it builds a dict per call)
        self._mode_sigma = {
            FixMode.RTK_FIXED: c.sigma_rtk_fixed_m,
            FixMode.RTK_FLOAT: c.sigma_rtk_float_m,
            FixMode.DGPS: c.sigma_dgps_m,
            FixMode.SINGLE: c.sigma_single_m,
        }
        self._var_mag = c.sigma_mag_yaw_rad**2
        self._var_gnss_heading = c.sigma_gnss_heading_rad**2
        self._convergence_rad = self.frame.convergence_rad

    def _sigma_for(self, fix: GnssFix) -> float:
        base = self._mode_sigma.get(fix.mode, math.inf)
        if self.config.use_reported_sigma and math.isfinite(fix.h_sigma_m):
            base = max(base, fix.h_sigma_m)
        return base

    @property
    def s(self) -> FloatArray:
        """The state vector [x, y, yaw, v, w, gyro bias, speed scale] as a numpy array (a copy)."""
        return np.array(self._s)

    @s.setter
    def s(self, value: Sequence[float] | FloatArray) -> None:
        self._s = [float(v) for v in value]

    @property
    def P(self) -> FloatArray:
        """The 7x7 covariance as a numpy array (a copy)."""
        flat = self._P
        return np.array([[flat[k] for k in row] for row in _IDX])

    @P.setter
    def P(self, value: Sequence[Sequence[float]] | FloatArray) -> None:
        """Set from a symmetric 7x7 matrix (its upper triangle is kept)."""
        self._P = [float(value[i][j]) for i in range(N_STATE) for j in range(i, N_STATE)]

    def update(self, now_s: float, measurements: Sequence[Measurement], last_cmd: Twist) -> State:
        self._cmd = last_cmd
        ahead = now_s + FUTURE_TOLERANCE_S
        if any(m.t_s > ahead for m in measurements):  # a stamp from the future would drag the filter there
            kept = [m for m in measurements if m.t_s <= ahead]
            self.rejected["stamp_in_future"] += len(measurements) - len(kept)
            measurements = kept
        if self.t_s is None:
            # no earlier than history_s before the tick: one input stamped long ago (a source's clock not yet set)
            # would otherwise start the filter there and predict forward step by step for ever
            self.t_s = max(min([now_s, *(m.t_s for m in measurements)]), now_s - self.config.history_s)
        imu_batch: list[Imu] = []
        oldest = self.t_s - self.config.history_s
        for m in sorted(measurements, key=_BY_TIME):
            if type(m) is Imu or isinstance(m, Imu):  # the exact-type test first: most samples are IMU
                if m.t_s < oldest:  # one sample that old would drag the batch's mean time (and values) with it
                    self.rejected["gyro_late"] += 1
                    continue
                imu_batch.append(m)
            elif isinstance(m, GnssFix):
                if imu_batch:  # the filter must reach the fix's time with what came before
                    self._on_imu_batch(imu_batch)
                    imu_batch = []
                self._on_fix(m)
            elif isinstance(m, MagField):
                if imu_batch:
                    self._on_imu_batch(imu_batch)
                    imu_batch = []
                self._on_mag(m)
            elif isinstance(m, GnssHeading):
                if imu_batch:
                    self._on_imu_batch(imu_batch)
                    imu_batch = []
                self._on_gnss_heading(m)
        if imu_batch:
            self._on_imu_batch(imu_batch)
        self._predict_to(now_s)
        return self.state()

    def state(self) -> State:
        s, P = self._s, self._P
        return State(
            t_s=float(self.t_s if self.t_s is not None else 0.0),
            pose=Pose2D(s[X], s[Y], (s[YAW] + _PI) % _TWO_PI - _PI),
            v_mps=s[V],
            w_radps=s[W],
            cov_xy_m2=(P[_XX], P[_XY], P[_YY]),
            var_yaw_rad2=P[_TT],
            fix_mode=self.fix_mode,
            last_fix_t_s=self.last_fix_t_s,
            last_heading_t_s=self.last_heading_t_s,
            valid=self.has_position and self.has_heading,
            last_gnss_heading_t_s=self.last_gnss_heading_t_s,
        )

    # ------------------------------------------------------------------ prediction

    def _predict_to(self, t_s: float) -> None:
        """Predict to t_s in steps of at most max_step_s, accumulating the prediction-only antenna motion.

        Each step is P <- F P F^T + Q dt with F = I + the terms f.. below: M = F P by rows
        (m<row><col>, only the entries the upper triangle needs), then M F^T by columns. The
        terms that depend only on dt and the command are computed once for all the steps.
        """
        assert self.t_s is not None
        dt_total = t_s - self.t_s
        if dt_total <= 0.0:
            return
        c = self.config
        if dt_total <= c.max_step_s:  # the usual case, and exactly what ceil() below gives for it
            steps, dt = 1, dt_total
        else:  # a long gap (a paused loop, a clock jump) in coarser steps: time per tick stays bounded
            steps = min(math.ceil(dt_total / c.max_step_s), MAX_PREDICT_STEPS)
            dt = dt_total / steps
        lf, ll = self.lever_fwd_m, self.lever_left_m
        v_cmd, w_cmd = self._cmd.v_mps, self._cmd.w_radps
        av = 1.0 - math.exp(-dt / c.tau_v_s)
        aw = 1.0 - math.exp(-dt / c.tau_w_s)
        f33 = 1.0 - av  # F[V, V]
        f36 = av * v_cmd  # F[V, KV]
        f44 = 1.0 - aw  # F[W, W]; and F[YAW, W] = dt
        qx, qy, qt, qv, qw, qb, qk = self._q
        qx, qy, qt, qv, qw, qb, qk = qx * dt, qy * dt, qt * dt, qv * dt, qw * dt, qb * dt, qk * dt
        x, y, t, v, w, b, k = self._s
        # fmt: off
        (pxx, pxy, pxt, pxv, pxw, pxb, pxk,
              pyy, pyt, pyv, pyw, pyb, pyk,
                   ptt, ptv, ptw, ptb, ptk,
                        pvv, pvw, pvb, pvk,
                             pww, pwb, pwk,
                                  pbb, pbk,
                                       pkk) = self._P
        # fmt: on
        odo_x, odo_y, odo_yaw = self._odo_x, self._odo_y, self._odo_yaw
        cy, sy = math.cos(t), math.sin(t)
        for _ in range(steps):
            t_before = t
            bx, by = x + (cy * lf - sy * ll), y + (sy * lf + cy * ll)  # reference_to_antenna, inlined
            f02 = -v * sy * dt  # F[X, YAW]
            f03 = cy * dt  # F[X, V]
            f12 = v * cy * dt  # F[Y, YAW]
            f13 = sy * dt  # F[Y, V]
            x += v * cy * dt
            y += v * sy * dt
            t = (t + w * dt + _PI) % _TWO_PI - _PI
            v, w = v + av * (k * v_cmd - v), w + aw * (w_cmd - w)
            mxx = pxx + f02 * pxt + f03 * pxv
            mxy = pxy + f02 * pyt + f03 * pyv
            mxt = pxt + f02 * ptt + f03 * ptv
            mxv = pxv + f02 * ptv + f03 * pvv
            mxw = pxw + f02 * ptw + f03 * pvw
            mxb = pxb + f02 * ptb + f03 * pvb
            mxk = pxk + f02 * ptk + f03 * pvk
            myy = pyy + f12 * pyt + f13 * pyv
            myt = pyt + f12 * ptt + f13 * ptv
            myv = pyv + f12 * ptv + f13 * pvv
            myw = pyw + f12 * ptw + f13 * pvw
            myb = pyb + f12 * ptb + f13 * pvb
            myk = pyk + f12 * ptk + f13 * pvk
            mtt = ptt + dt * ptw
            mtv = ptv + dt * pvw
            mtw = ptw + dt * pww
            mtb = ptb + dt * pwb
            mtk = ptk + dt * pwk
            mvv = f33 * pvv + f36 * pvk
            mvw = f33 * pvw + f36 * pwk
            mvb = f33 * pvb + f36 * pbk
            mvk = f33 * pvk + f36 * pkk
            mww = f44 * pww
            mwb = f44 * pwb
            mwk = f44 * pwk
            pxx = mxx + f02 * mxt + f03 * mxv + qx
            pxy = mxy + f12 * mxt + f13 * mxv
            pxt = mxt + dt * mxw
            pxv = f33 * mxv + f36 * mxk
            pxw = f44 * mxw
            pxb = mxb
            pxk = mxk
            pyy = myy + f12 * myt + f13 * myv + qy
            pyt = myt + dt * myw
            pyv = f33 * myv + f36 * myk
            pyw = f44 * myw
            pyb = myb
            pyk = myk
            ptt = mtt + dt * mtw + qt
            ptv = f33 * mtv + f36 * mtk
            ptw = f44 * mtw
            ptb = mtb
            ptk = mtk
            pvv = f33 * mvv + f36 * mvk + qv
            pvw = f44 * mvw
            pvb = mvb
            pvk = mvk
            pww = f44 * mww + qw
            pwb = mwb
            pwk = mwk
            pbb = pbb + qb
            pkk = pkk + qk
            cy, sy = math.cos(t), math.sin(t)
            # motion of the prediction alone: corrections applied later must not shift a late fix
            odo_x += x + (cy * lf - sy * ll) - bx
            odo_y += y + (sy * lf + cy * ll) - by
            odo_yaw += (t - t_before + _PI) % _TWO_PI - _PI
        self._s = [x, y, t, v, w, b, k]
        # fmt: off
        self._P = [pxx, pxy, pxt, pxv, pxw, pxb, pxk,
                   pyy, pyt, pyv, pyw, pyb, pyk,
                   ptt, ptv, ptw, ptb, ptk,
                   pvv, pvw, pvb, pvk,
                   pww, pwb, pwk,
                   pbb, pbk,
                   pkk]
        # fmt: on
        self._odo_x, self._odo_y, self._odo_yaw = odo_x, odo_y, odo_yaw
        self.t_s = t_s
        hist = self._history
        hist.append((t_s, odo_x, odo_y, odo_yaw, pxx, pyy, ptt))
        oldest = t_s - c.history_s
        while hist and hist[0][0] < oldest:
            hist.popleft()

    def _snapshot_at(self, t_s: float) -> tuple[float, float, float, float, float, float] | None:
        """(predicted motion x, y, yaw, P_xx, P_yy, P_yawyaw) remembered closest to t_s (None if too old)."""
        hist = self._history
        if not hist or t_s < hist[0][0] - 1e-9:
            return None
        i = bisect_left(hist, t_s, key=_by_first)  # the history's times strictly increase
        if i == len(hist) or (i > 0 and abs(hist[i - 1][0] - t_s) <= abs(hist[i][0] - t_s)):
            i -= 1  # the earlier of two equally close entries, as min() picks
        _, ox, oy, oyaw, pxx, pyy, ptt = hist[i]
        return ox, oy, oyaw, pxx, pyy, ptt

    def _advance(self, t_meas: float) -> bool:
        """Predict to a measurement's time; False when it is late (t_meas < filter time)."""
        assert self.t_s is not None
        if t_meas >= self.t_s:
            self._predict_to(t_meas)
            return True
        return False

    # ------------------------------------------------------------------ correction

    def _correct_scalar(self, nu: float, gyro: bool, r: float, gate: float) -> tuple[bool, float]:
        """Update with one measurement given nu = z - h(s) and R: the gyro (H = e_W + e_BG) or a heading (H = e_YAW).

        P H^T (h<i>) is then the sum of P's W and BG columns or its YAW column; S = H P H^T + R
        is a number, K = P H^T / S, and P <- P - K (P H^T)^T: the short form (symmetric by storage).
        """
        # fmt: off
        (pxx, pxy, pxt, pxv, pxw, pxb, pxk,
              pyy, pyt, pyv, pyw, pyb, pyk,
                   ptt, ptv, ptw, ptb, ptk,
                        pvv, pvw, pvb, pvk,
                             pww, pwb, pwk,
                                  pbb, pbk,
                                       pkk) = self._P
        # fmt: on
        if gyro:
            hx, hy, ht, hv, hw, hb, hk = pxw + pxb, pyw + pyb, ptw + ptb, pvw + pvb, pww + pwb, pwb + pbb, pwk + pbk
            s_var = hw + hb + r
        else:
            hx, hy, ht, hv, hw, hb, hk = pxt, pyt, ptt, ptv, ptw, ptb, ptk
            s_var = ht + r
        if s_var <= 0.0:
            return False, math.inf
        d2 = nu * nu / s_var
        if d2 > gate:
            return False, d2
        kx, ky, kt, kv, kw, kb, kk = hx / s_var, hy / s_var, ht / s_var, hv / s_var, hw / s_var, hb / s_var, hk / s_var
        x, y, t, v, w, b, k = self._s
        self._s = [
            x + kx * nu,
            y + ky * nu,
            (t + kt * nu + _PI) % _TWO_PI - _PI,
            v + kv * nu,
            w + kw * nu,
            b + kb * nu,
            k + kk * nu,
        ]
        # fmt: off
        self._P = [
            pxx - kx * hx, pxy - kx * hy, pxt - kx * ht, pxv - kx * hv, pxw - kx * hw, pxb - kx * hb, pxk - kx * hk,
            pyy - ky * hy, pyt - ky * ht, pyv - ky * hv, pyw - ky * hw, pyb - ky * hb, pyk - ky * hk,
            ptt - kt * ht, ptv - kt * hv, ptw - kt * hw, ptb - kt * hb, ptk - kt * hk,
            pvv - kv * hv, pvw - kv * hw, pvb - kv * hb, pvk - kv * hk,
            pww - kw * hw, pwb - kw * hb, pwk - kw * hk,
            pbb - kb * hb, pbk - kb * hk,
            pkk - kk * hk,
        ]
        # fmt: on
        return True, d2

    def _correct_position(self, zx: float, zy: float, rx: float, ry: float) -> bool:
        """Antenna position update: h(s) = reference point + R(yaw) lever arm, R = diag(rx, ry).

        H has ones at X, Y and the lever arm's yaw derivative (hx, hy) at YAW, so P H^T is two
        sums of P's columns (u<i>, w<i>); S is 2x2 and inverted in closed form; K = P H^T S^-1
        has columns a<i>, b<i>; P <- P - K (P H^T)^T.
        """
        x, y, t, v, w, b, k = self._s
        lf, ll = self.lever_fwd_m, self.lever_left_m
        cy, sy = math.cos(t), math.sin(t)
        nx = zx - (x + (cy * lf - sy * ll))
        ny = zy - (y + (sy * lf + cy * ll))
        hx = -sy * lf - cy * ll  # d x_antenna / d yaw
        hy = cy * lf - sy * ll  # d y_antenna / d yaw
        # fmt: off
        (pxx, pxy, pxt, pxv, pxw, pxb, pxk,
              pyy, pyt, pyv, pyw, pyb, pyk,
                   ptt, ptv, ptw, ptb, ptk,
                        pvv, pvw, pvb, pvk,
                             pww, pwb, pwk,
                                  pbb, pbk,
                                       pkk) = self._P
        # fmt: on
        ux = pxx + hx * pxt
        uy = pxy + hx * pyt
        ut = pxt + hx * ptt
        uv = pxv + hx * ptv
        uw = pxw + hx * ptw
        ub = pxb + hx * ptb
        uk = pxk + hx * ptk
        wx = pxy + hy * pxt
        wy = pyy + hy * pyt
        wt = pyt + hy * ptt
        wv = pyv + hy * ptv
        ww = pyw + hy * ptw
        wb = pyb + hy * ptb
        wk = pyk + hy * ptk
        s00 = ux + hx * ut + rx
        s01 = wx + hx * wt
        s10 = uy + hy * ut
        s11 = wy + hy * wt + ry
        det = s00 * s11 - s01 * s10
        if det <= 0.0:
            return False
        i00, i01, i10, i11 = s11 / det, -s01 / det, -s10 / det, s00 / det
        d2 = (nx * i00 + ny * i10) * nx + (nx * i01 + ny * i11) * ny
        if d2 > self.config.gate_chi2_position:
            return False
        ax, bx = ux * i00 + wx * i10, ux * i01 + wx * i11
        ay, by = uy * i00 + wy * i10, uy * i01 + wy * i11
        at, bt = ut * i00 + wt * i10, ut * i01 + wt * i11
        av, bv = uv * i00 + wv * i10, uv * i01 + wv * i11
        aw, bw = uw * i00 + ww * i10, uw * i01 + ww * i11
        ab, bb = ub * i00 + wb * i10, ub * i01 + wb * i11
        ak, bk = uk * i00 + wk * i10, uk * i01 + wk * i11
        self._s = [
            x + (ax * nx + bx * ny),
            y + (ay * nx + by * ny),
            (t + (at * nx + bt * ny) + _PI) % _TWO_PI - _PI,
            v + (av * nx + bv * ny),
            w + (aw * nx + bw * ny),
            b + (ab * nx + bb * ny),
            k + (ak * nx + bk * ny),
        ]
        self._P = [
            pxx - (ax * ux + bx * wx),
            pxy - (ax * uy + bx * wy),
            pxt - (ax * ut + bx * wt),
            pxv - (ax * uv + bx * wv),
            pxw - (ax * uw + bx * ww),
            pxb - (ax * ub + bx * wb),
            pxk - (ax * uk + bx * wk),
            pyy - (ay * uy + by * wy),
            pyt - (ay * ut + by * wt),
            pyv - (ay * uv + by * wv),
            pyw - (ay * uw + by * ww),
            pyb - (ay * ub + by * wb),
            pyk - (ay * uk + by * wk),
            ptt - (at * ut + bt * wt),
            ptv - (at * uv + bt * wv),
            ptw - (at * uw + bt * ww),
            ptb - (at * ub + bt * wb),
            ptk - (at * uk + bt * wk),
            pvv - (av * uv + bv * wv),
            pvw - (av * uw + bv * ww),
            pvb - (av * ub + bv * wb),
            pvk - (av * uk + bv * wk),
            pww - (aw * uw + bw * ww),
            pwb - (aw * ub + bw * wb),
            pwk - (aw * uk + bw * wk),
            pbb - (ab * ub + bb * wb),
            pbk - (ab * uk + bb * wk),
            pkk - (ak * uk + bk * wk),
        ]
        return True

    def _on_fix(self, fix: GnssFix) -> None:
        c = self.config
        sigma = self._sigma_for(fix)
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
        zx, zy = xa, ya
        rx = ry = sigma**2
        on_time = self._advance(fix.t_s)
        if not on_time:
            snap = self._snapshot_at(fix.t_s)
            if snap is None:
                self.rejected["gnss_too_late"] += 1
                return
            ox, oy, _, pxx, pyy, _ = snap
            P = self._P
            # shifted by the motion predicted since then; R grows by the position covariance's growth
            zx += self._odo_x - ox
            zy += self._odo_y - oy
            rx += max(0.0, P[_XX] - pxx)
            ry += max(0.0, P[_YY] - pyy)
            self.accepted["gnss_late"] += 1
        if self._correct_position(zx, zy, rx, ry):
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
        s, P = self._s, self._P
        s[X], s[Y] = antenna_to_reference(xa, ya, s[YAW], self.lever_fwd_m, self.lever_left_m)
        lever = math.hypot(self.lever_fwd_m, self.lever_left_m)
        var = sigma**2 + (lever**2) * min(P[_TT], 1.0)
        _zero_row_col(P, X)
        _zero_row_col(P, Y)
        P[_XX] = P[_YY] = var
        self.has_position = True
        self.fix_mode = mode
        self.last_fix_t_s = t_fix
        self._pending_fix = None

    def _on_imu_batch(self, batch: list[Imu]) -> None:
        """Fuse the IMU samples that arrived between two other measurements as one.

        The mean of n white-noise gyro samples is one measurement with variance sigma^2 / n,
        taken at their mean time; over a control tick (50 ms) the state barely moves, so this
        gives the filter the same information at a fifth of the cost of fusing 100 Hz samples.
        """
        n = len(batch)
        if n == 0:
            return
        gx = gy = gz = ax = ay = az = t_sum = 0.0
        for b in batch:  # summed in arrival order, as sum() would
            (g0, g1, g2), (a0, a1, a2) = b.gyro_radps, b.accel_mps2
            gx += g0
            gy += g1
            gz += g2
            ax += a0
            ay += a1
            az += a2
            t_sum += b.t_s
        gz /= n
        self.heading.update_imu_values(batch[-1].t_s, (gx / n, gy / n, gz), (ax / n, ay / n, az / n))
        if not self.config.use_gyro:
            return
        t_mean = t_sum / n
        assert self.t_s is not None  # set by update() before any measurement
        if t_mean < self.t_s:
            self.rejected["gyro_late"] += n  # the gyro is frequent: late samples are simply dropped
            return
        self._predict_to(t_mean)  # _advance, inlined on this per-tick path
        # gyro z = yaw rate + bias: H has ones at W and BG, so P H^T is the sum of those two columns of P
        s = self._s
        self._correct_scalar(gz - (s[W] + s[BG]), True, self._var_gyro / n, math.inf)
        self.accepted["gyro"] += n

    def _on_mag(self, mag: MagField) -> None:
        if not self.config.use_mag:
            return
        gate, cal = self.config.mag_norm_gate, self.mag_calibration
        if gate is not None and cal is not None and math.isfinite(cal.field_norm_ut) and cal.field_norm_ut > 0.0:
            bx, by, bz = cal.apply_xyz(*mag.field_ut)
            if abs(math.sqrt(bx * bx + by * by + bz * bz) / cal.field_norm_ut - 1.0) > gate:
                self.rejected["mag_norm"] += 1
                return
        yaw = self.heading.update_mag(mag)
        if yaw is None:
            self.rejected["mag_invalid"] += 1
            return
        c = self.config
        s, P = self._s, self._P
        if not self.has_heading:
            self._advance(mag.t_s)
            s, P = self._s, self._P
            s[YAW] = yaw
            _zero_row_col(P, YAW)
            P[_TT] = self._var_mag
            self.has_heading = True
            self.last_heading_t_s = mag.t_s
            if self._pending_fix is not None:
                self._init_position()
            return
        z = yaw
        r = self._var_mag
        assert self.t_s is not None
        if mag.t_s >= self.t_s:  # _advance, inlined on this per-tick path
            self._predict_to(mag.t_s)
        else:
            snap = self._snapshot_at(mag.t_s)
            if snap is None:
                self.rejected["mag_too_late"] += 1
                return
            z = (yaw + self._odo_yaw - snap[2] + _PI) % _TWO_PI - _PI
            r = r + max(0.0, P[_TT] - snap[5])
        s, P = self._s, self._P
        # heading = yaw: P H^T is P's yaw row
        nu = (z - s[YAW] + _PI) % _TWO_PI - _PI
        ok, _ = self._correct_scalar(nu, False, r, c.gate_chi2_heading)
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
                self._yaw_rejects.clear()  # the GNSS heading holds the yaw: the compass is what is disturbed
                return
            s[YAW] = yaw
            P[_TT] = max(P[_TT], self._var_mag)
            self.reinits += 1
            self._yaw_rejects.clear()

    def _on_gnss_heading(self, h: GnssHeading) -> None:
        """Dual-antenna heading as an absolute yaw of the body: gated, shifted when late, initialises yaw."""
        c = self.config
        if not c.use_gnss_heading:
            return
        if not math.isfinite(h.yaw_rad):
            self.rejected["gnss_heading_invalid"] += 1
            return
        # true yaw -> UTM grid yaw of the baseline -> yaw of the body
        yaw = (h.yaw_rad + self._convergence_rad - c.gnss_heading_offset_rad + _PI) % _TWO_PI - _PI
        r = self._var_gnss_heading
        if c.use_reported_sigma and math.isfinite(h.sigma_rad):
            r = max(c.sigma_gnss_heading_rad, h.sigma_rad) ** 2
        if not self.has_heading:
            self._advance(h.t_s)
            s, P = self._s, self._P
            s[YAW] = yaw
            _zero_row_col(P, YAW)
            P[_TT] = r
            self.has_heading = True
            self.last_heading_t_s = self.last_gnss_heading_t_s = h.t_s
            self.accepted["gnss_heading_init"] += 1
            if self._pending_fix is not None:
                self._init_position()
            return
        z = yaw
        if not self._advance(h.t_s):
            snap = self._snapshot_at(h.t_s)
            if snap is None:
                self.rejected["gnss_heading_too_late"] += 1
                return
            # shifted by the yaw change predicted since then; R grows by the yaw variance's growth
            z = (yaw + self._odo_yaw - snap[2] + _PI) % _TWO_PI - _PI
            r += max(0.0, self._P[_TT] - snap[5])
            self.accepted["gnss_heading_late"] += 1
        nu = (z - self._s[YAW] + _PI) % _TWO_PI - _PI
        ok, _ = self._correct_scalar(nu, False, r, c.gate_chi2_heading)
        if ok:
            self._gnss_yaw_rejects.clear()
            self.accepted["gnss_heading"] += 1
            self.last_gnss_heading_t_s = _latest(self.last_gnss_heading_t_s, h.t_s)
            self.last_heading_t_s = _latest(self.last_heading_t_s, h.t_s)
            return
        self.rejected["gnss_heading_gate"] += 1
        self._gnss_yaw_rejects.append(h.t_s)
        span = self._gnss_yaw_rejects[-1] - self._gnss_yaw_rejects[0]
        if len(self._gnss_yaw_rejects) >= c.reinit_after_rejections and span >= c.reinit_after_s:
            # the receiver keeps disagreeing: the filter's yaw (e.g. from a disturbed compass) is what is wrong;
            # the reference point turns about the antenna, which is where the fixes put it
            s, lf, ll = self._s, self.lever_fwd_m, self.lever_left_m
            xa, ya = reference_to_antenna(s[X], s[Y], s[YAW], lf, ll)
            s[X], s[Y] = antenna_to_reference(xa, ya, yaw, lf, ll)
            s[YAW] = yaw
            self._P[_TT] = max(self._P[_TT], r)
            self.reinits += 1
            self._gnss_yaw_rejects.clear()


def _latest(prev_s: float | None, t_s: float) -> float:
    return t_s if prev_s is None else max(prev_s, t_s)


def _by_first(h: tuple[float, ...]) -> float:
    return h[0]


def _zero_row_col(P: list[float], k: int) -> None:
    for i in _IDX[k]:
        P[i] = 0.0


@ESTIMATORS.register("ekf")
def _from_setup(setup: EstimatorSetup, config: EkfConfig | None = None) -> EkfEstimator:
    # the site's declination and the baseline's mounting come from the mission and the profile's mounts
    cfg = dataclasses.replace(
        config or EkfConfig(),
        declination_deg=math.degrees(setup.declination_rad),
        gnss_heading_offset_rad=setup.gnss_heading_offset_rad,
    )
    return EkfEstimator(setup.frame, setup.lever_fwd_m, setup.lever_left_m, setup.mag_calibration, cfg)


_from_setup.config_type = EkfConfig  # type: ignore[attr-defined]  # the profile's estimators.ekf section
SETUP_FIELDS = ("declination_deg", "gnss_heading_offset_rad")  # EkfConfig fields the setup sets
