"""EKF on a synthetic drive: noise reduction, dropout, jump gating, late fixes, lever arm."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pytest

from forestnav.core.types import FixMode, GnssFix, Imu, MagField, Measurement, State, Twist
from forestnav.estimation.base import ESTIMATORS, EstimatorSetup
from forestnav.estimation.ekf import EkfConfig, EkfEstimator
from forestnav.geo.frames import LocalFrame, antenna_to_reference, reference_to_antenna
from forestnav.sensing.heading import body_field_from_yaw

FRAME = LocalFrame(40.2033, -8.4103)
LEVER_FWD_M, LEVER_LEFT_M = 0.8, -0.3
FIELD_UT, INCLINATION_RAD = 44.7, math.radians(54.6)
TICK_S = 0.05


@dataclass
class Drive:
    """Ground truth and the measurements of one synthetic run."""

    t_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    yaw_rad: np.ndarray
    cmds: list[Twist]
    meas: list[list[Measurement]] = field(default_factory=list)  # per tick
    raw_err_m: list[float] = field(default_factory=list)  # raw GNSS error of the reference point per fix
    fix_tick: list[int] = field(default_factory=list)


def command_at(t_s: float) -> Twist:
    """Straight lines joined by left turns at 1 m/s, like a headland pattern."""
    phase = t_s % 40.0
    return Twist(1.0, 0.25 if 25.0 <= phase < 31.0 else 0.0)


def simulate(
    rng: np.random.Generator,
    duration_s: float = 160.0,
    white_sigma_m: float = 0.3,
    bias_sigma_m: float = 0.1,
    bias_tau_s: float = 60.0,
    mode: FixMode = FixMode.RTK_FLOAT,
    dropout: tuple[float, float] | None = None,
    jump_at_s: float | None = None,
    jump_m: float = 5.0,
    slip: float = 0.95,
    gyro_bias_radps: float = 0.01,
) -> Drive:
    n = round(duration_s / TICK_S)
    t = np.arange(n + 1) * TICK_S
    x = np.zeros(n + 1)
    y = np.zeros(n + 1)
    yaw = np.zeros(n + 1)
    yaw[0] = 0.3
    v = w = 0.0
    cmds = []
    bias = np.zeros(2)
    drive = Drive(t, x, y, yaw, cmds)
    sub = 5  # truth integrated at 100 Hz
    for k in range(n):
        cmd = command_at(t[k])
        cmds.append(cmd)
        tick: list[Measurement] = []
        xs, ys, ps = x[k], y[k], yaw[k]
        for j in range(sub):
            dt = TICK_S / sub
            v += (slip * cmd.v_mps - v) * (1 - math.exp(-dt / 0.4))
            w += (cmd.w_radps - w) * (1 - math.exp(-dt / 0.25))
            xs += v * math.cos(ps) * dt
            ys += v * math.sin(ps) * dt
            ps += w * dt
            ts = t[k] + (j + 1) * dt
            if j % 2 == 1:  # 50 Hz IMU
                gz = w + gyro_bias_radps + rng.normal(0.0, 0.005)
                acc = (rng.normal(0, 0.05), rng.normal(0, 0.05), 9.81 + rng.normal(0, 0.05))
                tick.append(Imu(ts, (rng.normal(0, 0.005), rng.normal(0, 0.005), gz), acc))
        x[k + 1], y[k + 1], yaw[k + 1] = xs, ys, ps
        tk = t[k + 1]
        if (k + 1) % 1 == 0:  # 20 Hz magnetometer
            hb = body_field_from_yaw(ps, FIELD_UT, INCLINATION_RAD, convergence_rad=FRAME.convergence_rad)
            tick.append(MagField(tk, tuple(float(c) for c in np.asarray(hb) + rng.normal(0, 0.3, 3))))
        if (k + 1) % 2 == 0:  # 10 Hz GNSS
            a = math.exp(-2 * TICK_S / bias_tau_s)
            bias = a * bias + math.sqrt(1 - a * a) * bias_sigma_m * rng.normal(size=2)
            in_dropout = dropout is not None and dropout[0] <= tk < dropout[1]
            if not in_dropout:
                xa, ya = reference_to_antenna(xs, ys, ps, LEVER_FWD_M, LEVER_LEFT_M)
                ex, ey = bias + white_sigma_m * rng.normal(size=2)
                if jump_at_s is not None and abs(tk - jump_at_s) < 1e-6:
                    ex += jump_m
                lat, lon = FRAME.to_wgs84(xa + ex, ya + ey)
                tick.append(GnssFix(tk, lat, lon, 100.0, mode, white_sigma_m))
                xr, yr = antenna_to_reference(xa + ex, ya + ey, ps, LEVER_FWD_M, LEVER_LEFT_M)
                drive.raw_err_m.append(math.hypot(xr - xs, yr - ys))
                drive.fix_tick.append(k)
        drive.meas.append(tick)
    return drive


def run(drive: Drive, ekf: EkfEstimator) -> list[State]:
    states = []
    for k, tick in enumerate(drive.meas):
        states.append(ekf.update(drive.t_s[k + 1], tick, drive.cmds[k]))
    return states


def errors_m(drive: Drive, states: list[State]) -> np.ndarray:
    return np.array(
        [math.hypot(s.pose.x_m - drive.x_m[k + 1], s.pose.y_m - drive.y_m[k + 1]) for k, s in enumerate(states)]
    )


def new_ekf(config: EkfConfig | None = None) -> EkfEstimator:
    return EkfEstimator(FRAME, LEVER_FWD_M, LEVER_LEFT_M, config=config)


def test_ekf_is_registered_as_ekf() -> None:
    assert "ekf" in ESTIMATORS
    est = ESTIMATORS.create("ekf", EstimatorSetup(FRAME, LEVER_FWD_M, LEVER_LEFT_M, None, 0.0))
    assert isinstance(est, EkfEstimator)


def test_state_becomes_valid_once_position_and_heading_are_seen() -> None:
    drive = simulate(np.random.default_rng(3), duration_s=2.0)
    ekf = new_ekf()
    first = ekf.update(0.0, [], Twist())
    assert not first.valid
    states = run(drive, ekf)
    last = states[-1]
    assert last.valid
    assert last.fix_mode == FixMode.RTK_FLOAT
    assert last.last_fix_t_s == pytest.approx(2.0)
    assert last.last_heading_t_s == pytest.approx(2.0)


def test_fused_rmse_is_at_most_0_6_of_raw_rtk_float_rmse() -> None:
    drive = simulate(np.random.default_rng(11))
    states = run(drive, new_ekf())
    err = errors_m(drive, states)
    settle = int(10.0 / TICK_S)
    fused_rmse = float(np.sqrt(np.mean(err[settle:] ** 2)))
    raw = np.array(drive.raw_err_m)[np.array(drive.fix_tick) >= settle]
    raw_rmse = float(np.sqrt(np.mean(raw**2)))
    print(f"rtk_float: raw RMSE {raw_rmse:.3f} m, fused {fused_rmse:.3f} m, ratio {fused_rmse / raw_rmse:.3f}")
    assert 0.35 < raw_rmse < 0.55  # the noise is what the test claims
    assert fused_rmse <= 0.6 * raw_rmse


def test_ten_second_dropout_at_one_mps_stays_within_half_a_metre() -> None:
    drop = (100.0, 110.0)
    drive = simulate(
        np.random.default_rng(5),
        duration_s=115.0,
        dropout=drop,
        mode=FixMode.RTK_FIXED,
        white_sigma_m=0.01,
        bias_sigma_m=0.005,
    )
    states = run(drive, new_ekf())
    err = errors_m(drive, states)
    inside = (drive.t_s[1:] >= drop[0]) & (drive.t_s[1:] < drop[1])
    worst = float(err[inside].max())
    print(f"10 s dropout at 1 m/s: worst position error {worst:.3f} m")
    assert states[int(109.0 / TICK_S)].last_fix_t_s == pytest.approx(99.9, abs=0.11)
    assert worst <= 0.5


def test_single_five_metre_jump_is_rejected_by_the_gate() -> None:
    jump_t = 80.0
    for mode, sigma in ((FixMode.RTK_FLOAT, 0.3), (FixMode.RTK_FIXED, 0.01)):
        drive = simulate(
            np.random.default_rng(7),
            duration_s=90.0,
            jump_at_s=jump_t,
            mode=mode,
            white_sigma_m=sigma,
            bias_sigma_m=sigma / 3,
        )
        ekf = new_ekf()
        states = run(drive, ekf)
        assert ekf.rejected["gnss_gate"] == 1, (mode, dict(ekf.rejected))
        assert ekf.reinits == 0
        err = errors_m(drive, states)
        k = int(jump_t / TICK_S)
        assert err[k : k + 20].max() < 0.5  # the jump never reaches the estimate


def test_a_fix_that_really_moved_is_accepted_again_after_reinitialisation() -> None:
    # every fix from 60 s on is 5 m off (e.g. a new base station): the gate rejects the first
    # few, then the filter re-initialises and follows the receiver
    drive = simulate(
        np.random.default_rng(9), duration_s=75.0, mode=FixMode.RTK_FIXED, white_sigma_m=0.01, bias_sigma_m=0.003
    )
    for k, tick in enumerate(drive.meas):
        if drive.t_s[k + 1] >= 60.0:
            drive.meas[k] = [
                GnssFix(
                    m.t_s,
                    *FRAME.to_wgs84(*(np.add(FRAME.to_local(m.lat_deg, m.lon_deg), (5.0, 0.0)))),
                    m.alt_m,
                    m.mode,
                    m.h_sigma_m,
                )
                if isinstance(m, GnssFix)
                else m
                for m in tick
            ]
    ekf = new_ekf()
    states = run(drive, ekf)
    assert ekf.reinits == 1
    assert 5 <= ekf.rejected["gnss_gate"] <= 25
    final = states[-1]
    assert final.pose.x_m - drive.x_m[-1] == pytest.approx(5.0, abs=0.1)


def test_late_fixes_are_used_and_too_late_ones_dropped() -> None:
    drive = simulate(
        np.random.default_rng(13), duration_s=60.0, mode=FixMode.RTK_FIXED, white_sigma_m=0.01, bias_sigma_m=0.003
    )
    # deliver every fix 0.3 s late (6 ticks), and one fix 5 s late
    delayed: list[list[Measurement]] = [[] for _ in drive.meas]
    for k, tick in enumerate(drive.meas):
        for m in tick:
            delay = 6 if isinstance(m, GnssFix) else 0
            if isinstance(m, GnssFix) and abs(m.t_s - 30.0) < 1e-6:
                delay = 100
            if k + delay < len(delayed):
                delayed[k + delay].append(m)
    drive.meas = delayed
    ekf = new_ekf()
    states = run(drive, ekf)
    err = errors_m(drive, states)
    assert ekf.accepted["gnss_late"] > 500
    assert ekf.rejected["gnss_too_late"] == 1
    assert float(np.sqrt(np.mean(err[200:] ** 2))) < 0.05


def test_infrequent_fixes_every_five_seconds_still_bound_the_error() -> None:
    drive = simulate(
        np.random.default_rng(17), duration_s=120.0, mode=FixMode.RTK_FIXED, white_sigma_m=0.02, bias_sigma_m=0.005
    )
    drive.meas = [[m for m in tick if not isinstance(m, GnssFix) or round(m.t_s * 10) % 50 == 0] for tick in drive.meas]
    states = run(drive, new_ekf())
    err = errors_m(drive, states)
    assert float(err[int(20 / TICK_S) :].max()) < 0.5


def test_lever_arm_is_removed_from_the_antenna_position() -> None:
    # stationary, yaw 0.3 rad: the antenna is 0.85 m from the reference point
    drive = simulate(
        np.random.default_rng(19),
        duration_s=5.0,
        mode=FixMode.RTK_FIXED,
        white_sigma_m=0.005,
        bias_sigma_m=0.0,
        slip=0.0,
    )
    states = run(drive, new_ekf())
    assert math.hypot(states[-1].pose.x_m - drive.x_m[-1], states[-1].pose.y_m - drive.y_m[-1]) < 0.03
    assert states[-1].pose.yaw_rad == pytest.approx(0.3, abs=math.radians(1.5))


def test_an_input_stamped_long_before_the_first_tick_is_dropped_as_late_not_predicted_from() -> None:
    # a ROS node heard a sensor before its first /clock: stamped 0 s, the tick at the clock's epoch
    epoch_s = 1.78e9
    ekf = new_ekf()
    state = ekf.update(epoch_s, [Imu(0.0, (0.0, 0.0, 0.01), (0.0, 0.0, 9.81)), Imu(epoch_s - 0.01, (0.0, 0.0, 0.01),
                       (0.0, 0.0, 9.81))], Twist())  # fmt: skip
    assert state.t_s == epoch_s and ekf.t_s == epoch_s
    assert ekf.rejected["gyro_late"] == 1  # the old one; the fresh one is used


def test_an_input_stamped_in_the_future_is_counted_and_does_not_drag_the_filter_ahead() -> None:
    ekf = new_ekf()
    ekf.update(10.0, [], Twist())
    state = ekf.update(10.05, [Imu(1e10, (0.0, 0.0, 0.01), (0.0, 0.0, 9.81))], Twist())
    assert state.t_s == 10.05 and ekf.rejected["stamp_in_future"] == 1


def test_a_long_gap_between_ticks_is_predicted_in_bounded_steps() -> None:
    from forestnav.estimation.ekf import MAX_PREDICT_STEPS

    ekf = new_ekf()
    ekf.update(0.0, [], Twist())
    state = ekf.update(1e7, [], Twist(1.0, 0.0))  # 2e8 steps of 0.05 s unbounded: returns in 1000
    assert state.t_s == 1e7 and MAX_PREDICT_STEPS == 1000
    assert all(math.isfinite(v) for v in (state.pose.x_m, state.cov_xy_m2[0]))
