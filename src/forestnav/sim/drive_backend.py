"""The simulated machine as a drive-calibration backend: levels straight to the drive train,
motion measured by the simulated GNSS (RTK) and gyro, as the box would measure it."""

from __future__ import annotations

import numpy as np

from forestnav.actuation.calibrate_drive import slope_speed_mps
from forestnav.core.types import FixMode, Pose2D, TrackLevels
from forestnav.geo.frames import antenna_to_reference
from forestnav.sim.scenario import Scenario
from forestnav.sim.sensors import GnssModel, ImuModel
from forestnav.sim.tractor import TractorModel

DT_S = 0.01


class SimDriveBackend:
    def __init__(self, scenario: Scenario, seed: int) -> None:
        gnss_rng, imu_rng = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2))
        self.scenario = scenario
        self.tractor = TractorModel(scenario.world.tractor, Pose2D(0.0, 0.0, 0.0))
        self.gnss = GnssModel(scenario.world.sensors, scenario.frame, gnss_rng)
        self.imu = ImuModel(scenario.world.sensors.imu, imu_rng)
        self.t_s = 0.0
        self.gyro_bias_radps = 0.0
        self._calibrated_bias = False

    def _run(self, duration_s: float, measure_s: float) -> tuple[float, float]:
        steps = round(duration_s / DT_S)
        measure_from = steps - round(measure_s / DT_S)
        ts: list[float] = []
        xs: list[float] = []
        ys: list[float] = []
        gyro: list[float] = []
        s = self.scenario.world.sensors
        yaw_est = self.tractor.yaw_rad
        for k in range(steps):
            self.tractor.step(DT_S)
            self.t_s += DT_S
            tr = self.tractor
            imu = self.imu.sample(self.t_s, DT_S, tr.w_radps, tr.accel_mps2, tr.v_mps)
            yaw_est += (imu.gyro_radps[2] - self.gyro_bias_radps) * DT_S
            if k >= measure_from:
                gyro.append(imu.gyro_radps[2])
            if round(self.t_s / DT_S) % 10 == 0 and k >= measure_from:
                fix = self.gnss.sample(self.t_s, 0.1, tr.x_m, tr.y_m, tr.yaw_rad, FixMode.RTK_FIXED)
                if fix is not None:
                    ax, ay = self.scenario.frame.to_local(fix.lat_deg, fix.lon_deg)
                    x, y = antenna_to_reference(ax, ay, yaw_est, s.antenna_fwd_m, s.antenna_left_m)
                    ts.append(self.t_s)
                    xs.append(x)
                    ys.append(y)
        w = float(np.mean(gyro)) - self.gyro_bias_radps if gyro else 0.0
        if len(ts) < 3:
            return 0.0, w
        return slope_speed_mps(ts, xs, ys), w

    def hold(self, levels: TrackLevels, duration_s: float, measure_s: float) -> tuple[float, float]:
        self.tractor.set_levels(levels)
        return self._run(duration_s, measure_s)

    def rest(self, duration_s: float) -> None:
        self.tractor.set_levels(TrackLevels(0, 0))
        if not self._calibrated_bias:  # at rest the gyro reads its bias: learn it once
            _, w = self._run(duration_s, duration_s)
            self.gyro_bias_radps = w
            self._calibrated_bias = True
        else:
            self._run(duration_s, 0.0)
