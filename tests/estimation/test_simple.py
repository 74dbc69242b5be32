"""The gnss_compass estimator with a dual-antenna heading: it leads while fresh, the compass takes over after."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_ekf import FRAME, LEVER_FWD_M, LEVER_LEFT_M, TICK_S, Drive, simulate
from test_ekf_gnss_heading import add_headings, turn_compass, without_mag, yaw_errors_rad

from forestnav.core.types import FixMode, State
from forestnav.estimation.simple import SimpleEstimator
from forestnav.geo.frames import magnetic_north_yaw_rad


def new_simple() -> SimpleEstimator:
    north = magnetic_north_yaw_rad(0.0, FRAME.convergence_rad)  # test_ekf's field has no declination
    return SimpleEstimator(FRAME, LEVER_FWD_M, LEVER_LEFT_M, north)


def run(drive: Drive, est: SimpleEstimator) -> list[State]:
    return [est.update(float(drive.t_s[k + 1]), tick, drive.cmds[k]) for k, tick in enumerate(drive.meas)]


def rtk_drive(seed: int, duration_s: float) -> Drive:
    return simulate(
        np.random.default_rng(seed), duration_s, mode=FixMode.RTK_FIXED, white_sigma_m=0.01, bias_sigma_m=0.003
    )


def test_a_dual_antenna_heading_alone_gives_a_valid_accurate_yaw() -> None:
    drive = rtk_drive(61, 60.0)
    without_mag(drive)
    add_headings(drive, np.random.default_rng(62))
    states = run(drive, new_simple())
    assert states[3].valid  # by the second fix (0.2 s): a fix is used once a yaw exists to remove the lever arm
    err = yaw_errors_rad(drive, states)[int(5.0 / TICK_S) :]
    print(f"gnss_compass, GNSS heading only: yaw RMS {math.degrees(np.sqrt(np.mean(err**2))):.3f} deg")
    assert math.degrees(float(np.sqrt(np.mean(err**2)))) < 0.5
    assert math.degrees(float(err.max())) < 1.5  # in the 0.25 rad/s turns too


def test_a_fresh_gnss_heading_shuts_out_a_disturbed_compass() -> None:
    with_gnss, compass_only = rtk_drive(63, 60.0), rtk_drive(63, 60.0)
    for d in (with_gnss, compass_only):
        turn_compass(d, 20.0, 50.0, math.radians(60.0))
    add_headings(with_gnss, np.random.default_rng(64))
    err = yaw_errors_rad(with_gnss, run(with_gnss, new_simple()))
    err_ref = yaw_errors_rad(compass_only, run(compass_only, new_simple()))
    disturbed = slice(int(20.0 / TICK_S), int(50.0 / TICK_S))
    assert math.degrees(err[disturbed].max()) < 1.5
    assert math.degrees(err_ref[disturbed].max()) > 30.0  # the compass alone follows the disturbance


def test_when_the_gnss_heading_goes_stale_the_compass_takes_over_and_the_state_says_so() -> None:
    drive = rtk_drive(65, 40.0)
    add_headings(drive, np.random.default_rng(66), until_s=20.0)
    states = run(drive, new_simple())
    at_30 = states[int(30.0 / TICK_S) - 1]
    assert at_30.last_gnss_heading_t_s == pytest.approx(20.0)
    assert at_30.last_heading_t_s == pytest.approx(30.0)  # the compass again, 1 s after the last GNSS heading
    assert math.degrees(float(yaw_errors_rad(drive, states)[-100:].max())) < 5.0
