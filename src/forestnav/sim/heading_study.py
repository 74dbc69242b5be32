"""Heading error of each stage of the compass pipeline, driving a scenario in the simulator.

Stages: the raw magnetometer (no calibration, level assumption), hard/soft-iron calibrated,
calibrated + tilt-compensated (roll/pitch from the complementary filter), that filtered by
EMAF (size 10) or by the streaming Butterworth (order 2, 4 Hz), and the EKF's fused heading.
RMSE is against the simulator's true yaw at each magnetometer sample.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from forestnav.core.angles import angle_diff
from forestnav.core.types import Imu, MagField, Measurement
from forestnav.sensing.heading import HeadingEstimator
from forestnav.sim.runner import installed_mag_calibration, simulate
from forestnav.sim.scenario import Scenario


def heading_study(scenario: Scenario, seed: int = 1) -> dict[str, Any]:
    frame = scenario.frame
    cal = installed_mag_calibration(scenario)
    d = scenario.world.sensors.mag.declination_rad
    g = frame.convergence_rad
    identity = dataclasses.replace(cal, hard_iron_ut=(0.0, 0.0, 0.0),
                                   soft_iron=((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)))
    stages = {
        "raw": HeadingEstimator(identity, d, g, filter_kind=None),
        "calibrated_level": HeadingEstimator(cal, d, g, filter_kind=None),
        "calibrated_tilt": HeadingEstimator(cal, d, g, filter_kind=None),
        "calibrated_tilt_emaf": HeadingEstimator(cal, d, g, filter_kind="emaf"),
        "calibrated_tilt_butterworth": HeadingEstimator(cal, d, g, filter_kind="butterworth"),
    }
    yaws: dict[str, list[tuple[float, float]]] = {k: [] for k in stages}

    def on_measurements(t_s: float, ms: Sequence[Measurement]) -> None:
        for m in ms:
            if isinstance(m, Imu):
                for name, est in stages.items():
                    if name not in ("raw", "calibrated_level"):  # those two assume level ground
                        est.update_imu(m)
            elif isinstance(m, MagField):
                for name, est in stages.items():
                    y = est.update_mag(m)
                    if y is not None:
                        yaws[name].append((m.t_s, y))

    result = simulate(scenario, seed=seed, on_measurements=on_measurements)
    tr = result.trace
    true_at = dict(zip((round(t, 4) for t in tr.t_s), tr.yaw_rad, strict=True))
    out: dict[str, Any] = {"scenario": scenario.name, "seed": seed, "samples": 0}
    for name, series in yaws.items():
        errs = [angle_diff(y, true_at[round(t, 4)]) for t, y in series if round(t, 4) in true_at]
        out[f"{name}_rmse_deg"] = math.degrees(float(np.sqrt(np.mean(np.square(errs)))))
        out["samples"] = max(out["samples"], len(errs))
    fused = [angle_diff(e, y) for e, y in zip(tr.est_yaw_rad, tr.yaw_rad, strict=True)]
    out[f"{scenario.profile.estimator}_fused_rmse_deg"] = math.degrees(float(np.sqrt(np.mean(np.square(fused[20:])))))
    out["completed"] = result.summary["completed"]
    return out
