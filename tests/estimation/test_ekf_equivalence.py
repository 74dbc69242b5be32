"""The hand-written EKF computes what the numpy EKF it replaced did (tests/estimation/ekf_reference.py).

Both run on the same streams — synthetic drives (RTK fixed, RTK float with a jump, a dropout,
late and too-late fixes and headings, a moved receiver and a turned compass that force
re-initialisation) and the square mission's recorded navigator inputs — and must agree at
every tick to 1e-6 m / rad, with the same accept / reject / reinit counts.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import ekf_reference as ref
import numpy as np
import pytest
from test_ekf import FRAME, LEVER_FWD_M, LEVER_LEFT_M, Drive, simulate

from forestnav.assembly import build_estimator
from forestnav.core.types import FixMode, GnssFix, MagField, Measurement, State, Twist
from forestnav.estimation.ekf import EkfConfig, EkfEstimator
from forestnav.navigator import Navigator
from forestnav.sensing.calibration import MagCalibration
from forestnav.sim import runner
from forestnav.sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
TOL = 1e-6  # m, rad, m/s, rad/s
Stream = list[tuple[float, list[Measurement], Twist]]
WORST: dict[str, float] = {}  # stream -> largest state difference seen, for the summary


def _from_drive(drive: Drive) -> Stream:
    return [(float(drive.t_s[k + 1]), tick, drive.cmds[k]) for k, tick in enumerate(drive.meas)]


def _delay(drive: Drive, ticks: Callable[[Measurement], int]) -> None:
    delayed: list[list[Measurement]] = [[] for _ in drive.meas]
    for k, tick in enumerate(drive.meas):
        for m in tick:
            if k + ticks(m) < len(delayed):
                delayed[k + ticks(m)].append(m)
    drive.meas = delayed


def _map_fixes(drive: Drive, f: Callable[[GnssFix], GnssFix]) -> None:
    drive.meas = [[f(m) if isinstance(m, GnssFix) else m for m in tick] for tick in drive.meas]


def rtk_fixed() -> Stream:
    return _from_drive(
        simulate(np.random.default_rng(21), 60.0, mode=FixMode.RTK_FIXED, white_sigma_m=0.01, bias_sigma_m=0.003)
    )


def rtk_float_jump() -> Stream:
    return _from_drive(simulate(np.random.default_rng(7), 90.0, jump_at_s=80.0, white_sigma_m=0.3, bias_sigma_m=0.1))


def dropout() -> Stream:
    return _from_drive(
        simulate(
            np.random.default_rng(5),
            115.0,
            dropout=(100.0, 110.0),
            mode=FixMode.RTK_FIXED,
            white_sigma_m=0.01,
            bias_sigma_m=0.005,
        )
    )


def late_fixes_and_headings() -> Stream:
    drive = simulate(np.random.default_rng(13), 60.0, mode=FixMode.RTK_FIXED, white_sigma_m=0.01, bias_sigma_m=0.003)

    def ticks(m: Measurement) -> int:
        if isinstance(m, GnssFix):
            return 100 if abs(m.t_s - 30.0) < 1e-6 else 6  # 0.3 s late, one 5 s late (too late)
        if isinstance(m, MagField) and round(m.t_s / 0.05) % 4 == 0:
            return 3 if abs(m.t_s - 40.0) > 1e-6 else 60  # every fourth heading 0.15 s late, one too late
        return 0

    _delay(drive, ticks)
    return _from_drive(drive)


def moved_receiver() -> Stream:
    drive = simulate(np.random.default_rng(9), 75.0, mode=FixMode.RTK_FIXED, white_sigma_m=0.01, bias_sigma_m=0.003)

    def moved(m: GnssFix) -> GnssFix:
        if m.t_s < 60.0:
            return m
        x, y = FRAME.to_local(m.lat_deg, m.lon_deg)
        return dataclasses.replace(m, lat_deg=FRAME.to_wgs84(x + 5.0, y)[0], lon_deg=FRAME.to_wgs84(x + 5.0, y)[1])

    _map_fixes(drive, moved)
    return _from_drive(drive)


def turned_compass() -> Stream:
    # from 40 s the magnetometer reads 40 degrees off (a new steel tool): rejected, then re-initialised
    drive = simulate(np.random.default_rng(31), 60.0, mode=FixMode.RTK_FLOAT, white_sigma_m=0.3, bias_sigma_m=0.1)
    rot = math.radians(40.0)
    c, s = math.cos(rot), math.sin(rot)

    def turned(m: Measurement) -> Measurement:
        if not isinstance(m, MagField) or m.t_s < 40.0:
            return m
        fx, fy, fz = m.field_ut
        return MagField(m.t_s, (c * fx - s * fy, s * fx + c * fy, fz))

    drive.meas = [[turned(m) for m in tick] for tick in drive.meas]
    return _from_drive(drive)


def square_mission(monkeypatch: pytest.MonkeyPatch) -> tuple[Stream, Any]:
    """The square scenario's navigator inputs, recorded from a simulated run (calibrated magnetometer)."""
    sc = load_scenario(ROOT / "scenarios" / "square.yaml")
    calls: Stream = []
    orig = Navigator.step

    def rec(self: Navigator, now: float, ms: Any) -> Any:
        calls.append((now, list(ms), self._last_cmd))
        return orig(self, now, ms)

    monkeypatch.setattr(Navigator, "step", rec)
    runner.simulate(sc)
    monkeypatch.setattr(Navigator, "step", orig)
    return calls, build_estimator(runner.run_profile(sc), sc.mission, "ekf")


def _pair(new: EkfEstimator) -> Any:
    cfg = ref.EkfConfig(**dataclasses.asdict(new.config))
    return ref.ReferenceEkf(new.frame, new.lever_fwd_m, new.lever_left_m, new.mag_calibration, cfg)


def _diff(a: State, b: State) -> float:
    dyaw = abs((a.pose.yaw_rad - b.pose.yaw_rad + math.pi) % (2 * math.pi) - math.pi)
    dpos = max(abs(a.pose.x_m - b.pose.x_m), abs(a.pose.y_m - b.pose.y_m))
    return max(dpos, dyaw, abs(a.v_mps - b.v_mps), abs(a.w_radps - b.w_radps))


def assert_equivalent(name: str, stream: Stream, new: EkfEstimator) -> None:
    old = _pair(new)
    worst = 0.0
    for k, (now, ms, cmd) in enumerate(stream):
        a, b = new.update(now, ms, cmd), old.update(now, ms, cmd)
        d = _diff(a, b)
        worst = max(worst, d)
        assert d <= TOL, (name, k, now, a, b)
        assert (a.valid, a.fix_mode, a.last_fix_t_s, a.last_heading_t_s, a.t_s) == (
            b.valid,
            b.fix_mode,
            b.last_fix_t_s,
            b.last_heading_t_s,
            b.t_s,
        ), (name, k)
        assert a.cov_xy_m2 == pytest.approx(b.cov_xy_m2, rel=1e-6, abs=1e-12), (name, k)
        assert a.var_yaw_rad2 == pytest.approx(b.var_yaw_rad2, rel=1e-6, abs=1e-14), (name, k)
    assert (new.accepted, new.rejected, new.reinits) == (old.accepted, old.rejected, old.reinits), name
    np.testing.assert_allclose(new.s, old.s, rtol=0, atol=TOL)
    np.testing.assert_allclose(new.P, old.P, rtol=1e-6, atol=1e-12)
    assert np.array_equal(new.P, new.P.T)  # kept exactly symmetric
    WORST[name] = worst
    print(f"{name}: {len(stream)} ticks, max state difference {worst:.2e}")


STREAMS: dict[str, Callable[[], Stream]] = {
    "rtk_fixed": rtk_fixed,
    "rtk_float_jump": rtk_float_jump,
    "dropout": dropout,
    "late_fixes_and_headings": late_fixes_and_headings,
    "moved_receiver": moved_receiver,
    "turned_compass": turned_compass,
}


@pytest.mark.parametrize("name", list(STREAMS))
def test_matches_the_numpy_reference_on_synthetic_streams(name: str) -> None:
    assert_equivalent(name, STREAMS[name](), EkfEstimator(FRAME, LEVER_FWD_M, LEVER_LEFT_M))


def test_the_streams_exercise_gating_late_measurements_and_reinitialisation() -> None:
    seen: dict[str, EkfEstimator] = {}
    tight_compass = EkfConfig(sigma_mag_yaw_rad=math.radians(3.0))  # a trusted compass, so its gate is narrow
    for name, make in STREAMS.items():
        ekf = EkfEstimator(FRAME, LEVER_FWD_M, LEVER_LEFT_M, config=tight_compass)
        for now, ms, cmd in make():
            ekf.update(now, ms, cmd)
        seen[name] = ekf
    assert seen["rtk_float_jump"].rejected["gnss_gate"] == 1
    late = seen["late_fixes_and_headings"]
    assert late.accepted["gnss_late"] > 500 and late.rejected["gnss_too_late"] == 1
    assert late.rejected["mag_too_late"] == 1
    assert seen["moved_receiver"].reinits == 1
    assert seen["turned_compass"].reinits >= 1 and seen["turned_compass"].rejected["mag_gate"] >= 5


def test_matches_the_numpy_reference_with_other_settings() -> None:
    cfg = EkfConfig(use_reported_sigma=True, use_gyro=False, declination_deg=-1.5, max_step_s=0.02)
    cal = MagCalibration((3.0, -2.0, 1.0), ((1.02, 0.01, 0.0), (0.01, 0.97, -0.02), (0.0, -0.02, 1.01)), 44.7)
    assert_equivalent("other_settings", rtk_float_jump(), EkfEstimator(FRAME, LEVER_FWD_M, LEVER_LEFT_M, cal, cfg))


def test_matches_the_numpy_reference_on_the_square_mission(monkeypatch: pytest.MonkeyPatch) -> None:
    stream, ekf = square_mission(monkeypatch)
    assert isinstance(ekf, EkfEstimator)
    assert_equivalent("square_mission", stream, ekf)
