"""EKF with a dual-antenna GNSS heading: alone, against a disturbed compass, gated, late, reported stale."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from test_ekf import FRAME, LEVER_FWD_M, LEVER_LEFT_M, TICK_S, Drive, run, simulate
from test_ekf_equivalence import assert_equivalent

from forestnav.core.angles import wrap_pi
from forestnav.core.types import FixMode, GnssFix, GnssHeading, MagField, Measurement, State, Twist
from forestnav.estimation.ekf import EkfConfig, EkfEstimator

HEADING_SIGMA_RAD = math.radians(0.3)  # what the simulated receiver's baseline gives (white)


def add_headings(
    drive: Drive,
    rng: np.random.Generator,
    every: int = 2,
    offset_rad: float = 0.0,
    until_s: float = math.inf,
    sigma_rad: float = HEADING_SIGMA_RAD,
) -> None:
    """A 10 Hz (every second tick) dual-antenna heading: the baseline's true yaw, clockwise-free ENU, plus noise."""
    for k, tick in enumerate(drive.meas):
        t = float(drive.t_s[k + 1])
        if (k + 1) % every == 0 and t <= until_s + 1e-9:
            # the truth is grid yaw; the receiver reports yaw from true north, convergence away
            true_yaw = drive.yaw_rad[k + 1] - FRAME.convergence_rad + offset_rad + sigma_rad * rng.normal()
            tick.append(GnssHeading(t, wrap_pi(true_yaw), sigma_rad))


def without_mag(drive: Drive) -> None:
    drive.meas = [[m for m in tick if not isinstance(m, MagField)] for tick in drive.meas]


def turn_compass(drive: Drive, from_s: float, to_s: float, angle_rad: float) -> None:
    """A steel tool near the magnetometer rotates the field it reads between from_s and to_s."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)

    def turned(m: Measurement) -> Measurement:
        if not isinstance(m, MagField) or not from_s <= m.t_s < to_s:
            return m
        fx, fy, fz = m.field_ut
        return MagField(m.t_s, (c * fx - s * fy, s * fx + c * fy, fz))

    drive.meas = [[turned(m) for m in tick] for tick in drive.meas]


def yaw_errors_rad(drive: Drive, states: list[State]) -> np.ndarray:
    return np.array([abs(wrap_pi(s.pose.yaw_rad - drive.yaw_rad[k + 1])) for k, s in enumerate(states)])


def rtk_drive(seed: int, duration_s: float) -> Drive:
    return simulate(
        np.random.default_rng(seed), duration_s, mode=FixMode.RTK_FIXED, white_sigma_m=0.01, bias_sigma_m=0.003
    )


def new_ekf(config: EkfConfig | None = None) -> EkfEstimator:
    return EkfEstimator(FRAME, LEVER_FWD_M, LEVER_LEFT_M, config=config)


def test_gnss_gyro_and_dual_antenna_heading_without_a_compass_converge_to_the_true_yaw() -> None:
    drive = rtk_drive(41, 80.0)
    without_mag(drive)
    add_headings(drive, np.random.default_rng(42))
    ekf = new_ekf()
    states = run(drive, ekf)
    assert states[1].valid  # the first fix and heading (t = 0.1 s) make the state valid, no compass needed
    assert ekf.accepted["gnss_heading_init"] == 1
    assert ekf.accepted["gnss_heading"] == 800 - 1
    err = yaw_errors_rad(drive, states)
    settle = int(2.0 / TICK_S)
    rms_deg = math.degrees(float(np.sqrt(np.mean(err[settle:] ** 2))))
    print(f"GNSS heading only: yaw RMS {rms_deg:.3f} deg, max {math.degrees(err[settle:].max()):.3f} deg")
    assert rms_deg < 0.2  # below the 0.3 deg of one heading: the gyro smooths between them
    assert math.degrees(err[settle:].max()) < 0.6  # in the turns too (0.25 rad/s)
    assert abs(ekf.s[5] - 0.01) < 0.002  # the gyro bias (0.01 rad/s) is learnt from the heading


def test_a_disturbed_compass_does_not_pull_the_yaw_away_from_a_good_gnss_heading() -> None:
    for angle_deg in (40.0, 90.0):  # 40: inside the compass's gate, accepted; 90: gated, would re-initialise
        with_gnss, compass_only = rtk_drive(43, 70.0), rtk_drive(43, 70.0)
        for d in (with_gnss, compass_only):
            turn_compass(d, 20.0, 60.0, math.radians(angle_deg))
        add_headings(with_gnss, np.random.default_rng(44))
        ekf, ref = new_ekf(), new_ekf()
        err = yaw_errors_rad(with_gnss, run(with_gnss, ekf))
        err_ref = yaw_errors_rad(compass_only, run(compass_only, ref))
        disturbed = slice(int(20.0 / TICK_S), int(60.0 / TICK_S))
        worst, worst_ref = math.degrees(err[disturbed].max()), math.degrees(err_ref[disturbed].max())
        print(f"compass turned {angle_deg:.0f} deg: worst yaw error {worst:.2f} deg, compass only {worst_ref:.1f} deg")
        assert worst < 0.6
        assert worst_ref > {40.0: 2.0, 90.0: 10.0}[angle_deg]  # without the GNSS heading the yaw is pulled off
        assert ekf.reinits == 0  # a fresh GNSS heading vetoes re-initialising the yaw from the compass
        assert ekf.rejected["gnss_heading_gate"] == 0
    assert ekf.rejected["mag_gate"] > 500  # the 90 degree compass is gated throughout


def test_a_gnss_heading_outlier_is_gated() -> None:
    drive = rtk_drive(45, 40.0)
    without_mag(drive)
    add_headings(drive, np.random.default_rng(46))
    k_out = int(30.0 / TICK_S) - 1  # the tick that ends at t = 30 s
    drive.meas[k_out] = [
        dataclasses.replace(m, yaw_rad=wrap_pi(m.yaw_rad + math.radians(20.0))) if isinstance(m, GnssHeading) else m
        for m in drive.meas[k_out]
    ]
    ekf = new_ekf()
    err = yaw_errors_rad(drive, run(drive, ekf))
    assert ekf.rejected["gnss_heading_gate"] == 1
    assert ekf.accepted["gnss_heading"] == 400 - 2  # all but the first (initialises) and the outlier
    assert math.degrees(err[k_out : k_out + 20].max()) < 0.6  # the 20 degree jump never reaches the estimate


def test_a_wrong_compass_yaw_is_re_initialised_from_a_heading_that_keeps_disagreeing() -> None:
    # standing still with a compass 90 degrees off (a steel tool beside it): the yaw starts wrong and
    # confident; the GNSS heading, from 5 s, is gated five times over 2 s, then trusted
    drive = simulate(
        np.random.default_rng(47), 20.0, mode=FixMode.RTK_FIXED, white_sigma_m=0.01, bias_sigma_m=0.003, slip=0.0
    )
    turn_compass(drive, 0.0, 20.0, math.radians(90.0))
    add_headings(drive, np.random.default_rng(48))
    drive.meas = [[m for m in tick if not isinstance(m, GnssHeading) or m.t_s >= 5.0] for tick in drive.meas]
    ekf = new_ekf()
    states = run(drive, ekf)
    err = yaw_errors_rad(drive, states)
    assert math.degrees(err[int(4.9 / TICK_S)]) > 80.0  # the compass's yaw, before any GNSS heading
    assert ekf.reinits == 1
    assert 5 <= ekf.rejected["gnss_heading_gate"] <= 25
    assert math.degrees(err[-20:].max()) < 0.6
    # the reference point turned about the antenna, so the fixes still fit it: no position re-initialisation
    assert math.hypot(states[-1].pose.x_m - drive.x_m[-1], states[-1].pose.y_m - drive.y_m[-1]) < 0.03


def test_late_headings_are_shifted_and_too_late_ones_dropped() -> None:
    drive = rtk_drive(49, 40.0)
    without_mag(drive)
    add_headings(drive, np.random.default_rng(50))
    delayed: list[list[Measurement]] = [[] for _ in drive.meas]
    for k, tick in enumerate(drive.meas):
        for m in tick:
            late = isinstance(m, GnssHeading) and m.t_s > 1.0
            delay = (100 if abs(m.t_s - 25.0) < 1e-6 else 4) if late else 0  # 0.2 s late; one 5 s late
            if k + delay < len(delayed):
                delayed[k + delay].append(m)
    drive.meas = delayed
    ekf = new_ekf()
    err = yaw_errors_rad(drive, run(drive, ekf))
    assert ekf.accepted["gnss_heading_late"] > 350
    assert ekf.rejected["gnss_heading_too_late"] == 1
    assert math.degrees(float(np.sqrt(np.mean(err[int(5.0 / TICK_S) :] ** 2)))) < 0.25


def test_the_baseline_offset_turns_the_antenna_heading_into_the_body_yaw() -> None:
    # antennas mounted across the machine: the baseline points to the left, 90 degrees from the body's x
    drive = rtk_drive(51, 20.0)
    without_mag(drive)
    add_headings(drive, np.random.default_rng(52), offset_rad=math.pi / 2)
    states = run(drive, new_ekf(EkfConfig(gnss_heading_offset_rad=math.pi / 2)))
    assert math.degrees(yaw_errors_rad(drive, states)[40:].max()) < 0.6


def test_use_reported_sigma_takes_the_larger_of_config_and_receiver() -> None:
    ekf = new_ekf(EkfConfig(use_reported_sigma=True, sigma_gnss_heading_rad=math.radians(0.5)))
    ekf.update(0.0, [GnssHeading(0.0, 0.3, math.radians(2.0))], Twist())
    assert ekf.state().var_yaw_rad2 == pytest.approx(math.radians(2.0) ** 2)
    ekf = new_ekf(EkfConfig(use_reported_sigma=True))
    ekf.update(0.0, [GnssHeading(0.0, 0.3, math.radians(0.1))], Twist())
    assert ekf.state().var_yaw_rad2 == pytest.approx(math.radians(0.5) ** 2)
    # a heading whose yaw is not a number is counted and dropped, and the state stays without heading
    ekf = new_ekf()
    ekf.update(0.0, [GnssHeading(0.0, math.nan, math.nan)], Twist())
    assert ekf.rejected["gnss_heading_invalid"] == 1 and not ekf.has_heading


def test_the_state_reports_how_old_the_gnss_heading_is() -> None:
    drive = rtk_drive(53, 40.0)
    add_headings(drive, np.random.default_rng(54), until_s=30.0)
    states = run(drive, new_ekf())
    at_35 = states[int(35.0 / TICK_S) - 1]
    assert at_35.t_s == pytest.approx(35.0)
    assert at_35.last_gnss_heading_t_s == pytest.approx(30.0)  # 5 s stale ...
    assert at_35.last_heading_t_s == pytest.approx(35.0)  # ... while the compass still gives a heading
    plain = run(rtk_drive(53, 2.0), new_ekf())
    assert plain[-1].last_gnss_heading_t_s is None and plain[-1].last_heading_t_s == pytest.approx(2.0)


def test_matches_the_numpy_reference_with_gnss_headings() -> None:
    # compass turned 90 degrees for 20 s (gated, re-initialisation vetoed), headings 0.2 s late from 30 s,
    # one 20 degree outlier and reported sigmas in use
    drive = simulate(np.random.default_rng(55), 60.0, white_sigma_m=0.3, bias_sigma_m=0.1)
    turn_compass(drive, 10.0, 30.0, math.radians(90.0))
    add_headings(drive, np.random.default_rng(56), sigma_rad=math.radians(0.6))
    for tick in drive.meas:
        for i, m in enumerate(tick):
            if isinstance(m, GnssHeading) and abs(m.t_s - 20.0) < 1e-6:
                tick[i] = dataclasses.replace(m, yaw_rad=wrap_pi(m.yaw_rad + math.radians(20.0)))
    delayed: list[list[Measurement]] = [[] for _ in drive.meas]
    for k, tick in enumerate(drive.meas):
        for m in tick:
            delay = 4 if isinstance(m, GnssHeading) and m.t_s >= 30.0 else 0
            if k + delay < len(delayed):
                delayed[k + delay].append(m)
    stream = [(float(drive.t_s[k + 1]), tick, drive.cmds[k]) for k, tick in enumerate(delayed)]
    ekf = new_ekf(EkfConfig(use_reported_sigma=True))
    assert_equivalent("gnss_headings", stream, ekf)
    assert ekf.rejected["gnss_heading_gate"] == 1
    assert ekf.accepted["gnss_heading_late"] > 250
    assert ekf.rejected["mag_gate"] > 100 and ekf.reinits == 0
    assert not any(isinstance(m, GnssFix) and m.mode != FixMode.RTK_FLOAT for tick in delayed for m in tick)
