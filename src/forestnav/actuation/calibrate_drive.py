"""Find the drive's level calibration (thesis Table 4) by ramping levels and watching the motion.

From standstill, each level is held for `hold_s`; over the last `measure_s` of the hold the
forward speed (least-squares slope of GNSS positions) or the yaw rate (mean gyro, less the
bias measured at rest) is taken. Above the dead band the response is linear in the level
until saturation, so a line fitted through the moving samples below saturation crosses zero
at the dead band; the first integer level above that crossing is the minimum level, and the
level where that line meets the plateau of the top speed is the maximum. Straight motion ramps both tracks
alike; turning ramps them in opposite directions.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from forestnav.core.errors import CalibrationError
from forestnav.core.types import TrackLevels


@dataclass(frozen=True)
class RampConfig:
    first_level: int = 40  # ramps start here (well inside any dead band)
    last_level: int = 130  # and stop here
    step_level: int = 1
    hold_s: float = 1.5  # each level is held this long
    measure_s: float = 1.0  # the motion is measured over the end of the hold
    moving_speed_mps: float = 0.05  # a straight ramp sample above this is moving
    moving_yaw_rate_radps: float = 0.02  # a turning ramp sample above this is moving
    saturation_gain: float = 0.02  # samples within this fraction of the top speed form the plateau


@dataclass(frozen=True)
class RampSample:
    level: int
    response: float  # m/s for straight, rad/s for turning


class DriveBackend(Protocol):
    """What the calibration drives: the simulator, or the machine through its serial link."""

    def hold(self, levels: TrackLevels, duration_s: float, measure_s: float) -> tuple[float, float]:
        """Apply levels for duration_s; return (forward speed m/s, yaw rate rad/s) over the last measure_s."""
        ...

    def rest(self, duration_s: float) -> None:
        """Zero the levels and wait until the machine stands still."""
        ...


@dataclass(frozen=True)
class LevelFit:
    min_level: int  # first level that moves the machine
    max_level: int  # level beyond which it goes no faster
    dead_band: float  # fitted level at which motion starts
    slope_per_level: float  # response per level in the linear part
    samples: tuple[RampSample, ...]


def slope_speed_mps(ts: Sequence[float], xs: Sequence[float], ys: Sequence[float]) -> float:
    """Ground speed (both backends) as the norm of the least-squares slopes of x(t) and y(t)."""
    t = np.asarray(ts, dtype=float)
    vx = np.polyfit(t, np.asarray(xs, dtype=float), 1)[0]
    vy = np.polyfit(t, np.asarray(ys, dtype=float), 1)[0]
    return float(math.hypot(vx, vy))


def fit_ramp(samples: list[RampSample], moving: float, saturation_gain: float) -> LevelFit:
    """Dead band and saturation from a ramp (pure: samples in, fit out)."""
    levels = np.array([s.level for s in samples], dtype=float)
    resp = np.array([abs(s.response) for s in samples])
    move = np.nonzero(resp > moving)[0]
    if len(move) < 4:
        raise CalibrationError(
            f"the machine moved at only {len(move)} of {len(samples)} ramp levels; raise last_level or check the link"
        )
    first = int(move[0])
    peak = float(resp[first:].max())
    # the linear part: moving, and below 90 % of the top speed (saturation bends the line)
    lin = [i for i in range(first, len(resp)) if resp[i] < 0.9 * peak]
    if len(lin) < 3:
        raise CalibrationError("the response saturates too soon after the dead band to fit a line; use a finer step")
    slope, intercept = np.polyfit(levels[lin], resp[lin], 1)
    if slope <= 0.0:
        raise CalibrationError("the response does not grow with the level; check the wiring and the track signs")
    dead_band = -intercept / slope
    # the plateau: the top samples that the line would overshoot; the maximum is where the line meets it
    top = resp[resp >= peak * (1.0 - saturation_gain)]
    plateau = float(np.median(top))
    max_level = min(int(levels[-1]), round((plateau - intercept) / slope))
    return LevelFit(
        min_level=math.floor(dead_band + 1e-6) + 1,  # the crossing's own level does not move: the next one does
        max_level=max_level,
        dead_band=float(dead_band),
        slope_per_level=float(slope),
        samples=tuple(samples),
    )


def ramp_levels(cfg: RampConfig) -> range:
    """The levels one ramp holds, in order."""
    return range(cfg.first_level, cfg.last_level + 1, cfg.step_level)


def ramp_steps(cfg: RampConfig) -> int:
    """Levels held by a whole calibration (a straight ramp, then a turning one): a progress bar's total."""
    return 2 * len(ramp_levels(cfg))


def ramp(
    backend: DriveBackend, turning: bool, cfg: RampConfig, on_level: Callable[[], None] | None = None
) -> list[RampSample]:
    """Hold each level in turn from rest; `on_level` is called after each level (a progress bar's tick)."""
    backend.rest(3.0)
    out = []
    for level in ramp_levels(cfg):
        levels = TrackLevels(-level, level) if turning else TrackLevels(level, level)
        v, w = backend.hold(levels, cfg.hold_s, cfg.measure_s)
        out.append(RampSample(level, w if turning else v))
        if on_level is not None:
            on_level()
    backend.rest(3.0)
    return out


@dataclass(frozen=True)
class DriveCalibrationResult:
    straight: LevelFit
    turning: LevelFit

    def table(self) -> dict[str, float | int]:
        return {
            "linear_min_level": self.straight.min_level,
            "linear_max_level": self.straight.max_level,
            "angular_min_level": self.turning.min_level,
            "angular_max_level": self.turning.max_level,
            "linear_dead_band": round(self.straight.dead_band, 2),
            "angular_dead_band": round(self.turning.dead_band, 2),
            "speed_per_level_mps": round(self.straight.slope_per_level, 5),
            "yaw_rate_per_level_radps": round(self.turning.slope_per_level, 5),
        }


def calibrate_drive(
    backend: DriveBackend, cfg: RampConfig | None = None, on_level: Callable[[], None] | None = None
) -> DriveCalibrationResult:
    """Ramp straight, then turning, and fit both; `on_level` ticks once per held level (`ramp_steps` in all)."""
    cfg = cfg or RampConfig()
    straight = fit_ramp(ramp(backend, False, cfg, on_level), cfg.moving_speed_mps, cfg.saturation_gain)
    turning = fit_ramp(ramp(backend, True, cfg, on_level), cfg.moving_yaw_rate_radps, cfg.saturation_gain)
    return DriveCalibrationResult(straight, turning)
