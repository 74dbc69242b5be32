"""The simulated dual-antenna heading: off by default, white noise of sigma, RTK fixed only, at its rate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from forestnav.core.angles import angle_diff
from forestnav.core.types import FixMode
from forestnav.sim.sensors import GnssHeadingConfig, GnssHeadingModel, SensorsConfig

CONVERGENCE_RAD = math.radians(-0.9)


def test_disabled_by_default_so_scenarios_are_unchanged() -> None:
    cfg = SensorsConfig()
    assert cfg.gnss_heading == GnssHeadingConfig()
    assert cfg.gnss_heading.enabled is False
    rng = np.random.default_rng(1)
    model = GnssHeadingModel(cfg.gnss_heading, CONVERGENCE_RAD, rng)
    assert all(model.sample(0.1 * k, 0.3, FixMode.RTK_FIXED) is None for k in range(20))
    assert rng.random() == np.random.default_rng(1).random()  # nothing was drawn


def test_noise_is_white_with_the_configured_sigma_about_the_true_heading() -> None:
    cfg = GnssHeadingConfig(enabled=True, rate_hz=10.0, sigma_rad=math.radians(0.3), offset_rad=math.radians(90.0))
    model = GnssHeadingModel(cfg, CONVERGENCE_RAD, np.random.default_rng(2))
    yaw = 1.2  # grid-frame yaw of the body
    err = []
    for k in range(4000):
        h = model.sample(0.1 * k, yaw, FixMode.RTK_FIXED)
        assert h is not None
        assert h.sigma_rad == cfg.sigma_rad
        # the receiver reports the baseline (body + offset) from true north: grid yaw minus convergence
        err.append(angle_diff(h.yaw_rad, yaw + cfg.offset_rad - CONVERGENCE_RAD))
    e = np.array(err)
    assert abs(e.mean()) < 4 * cfg.sigma_rad / math.sqrt(len(e))
    assert e.std() == pytest.approx(cfg.sigma_rad, rel=0.05)
    assert abs(np.corrcoef(e[:-1], e[1:])[0, 1]) < 0.05  # white: no correlation between samples


def test_only_rtk_fixed_gives_a_heading() -> None:
    cfg = GnssHeadingConfig(enabled=True)
    for mode in (FixMode.NONE, FixMode.SINGLE, FixMode.DGPS, FixMode.RTK_FLOAT):
        model = GnssHeadingModel(cfg, 0.0, np.random.default_rng(3))
        assert all(model.sample(0.1 * k, 0.0, mode) is None for k in range(30))
    model = GnssHeadingModel(cfg, 0.0, np.random.default_rng(3))
    got = [model.sample(0.1 * k, 0.0, FixMode.RTK_FIXED if k >= 10 else FixMode.RTK_FLOAT) for k in range(20)]
    assert [h is not None for h in got] == [False] * 10 + [True] * 10


@pytest.mark.parametrize(("rate_hz", "expected"), [(10.0, 100), (5.0, 50), (1.0, 10), (20.0, 100)])
def test_reports_at_its_rate_whatever_the_caller_rate(rate_hz: float, expected: int) -> None:
    # called at 100 Hz (the physics step) for 10 s; a 20 Hz heading cannot come faster than every call at 10 Hz
    model = GnssHeadingModel(GnssHeadingConfig(enabled=True, rate_hz=rate_hz), 0.0, np.random.default_rng(4))
    step_s = 0.01 if rate_hz <= 10.0 else 0.1
    n = round(10.0 / step_s)
    times = [k * step_s for k in range(n) if model.sample(k * step_s, 0.0, FixMode.RTK_FIXED) is not None]
    assert len(times) == expected
    if rate_hz <= 10.0:
        assert np.diff(times) == pytest.approx(1.0 / rate_hz)
