"""The compass calibration of the simulated box, done as in the field: samples, then `calibrate-mag`'s fit.

A profile that names no magnetometer calibration gets the one a field engineer would install: the
simulated magnetometer (its hard- and soft-iron distortion and its noise) is sampled while the
machine turns slowly on the spot over uneven ground (`DANCE`: four full turns, roll and pitch
swinging within about ±12°, what a tracked machine can do on a bumpy clearing), and
`forestnav.sensing.calibration.calibrate` (the `lsq` method with the accelerometer's dip
invariance, the site's field strength) fits the correction. The residual error of that fit, not
a perfect inverse of the distortion, is what the simulated compass then carries.

The samples come from their own random stream, so the rest of a run draws exactly what it drew
before; `calibration_samples` also writes them as the CSV `calibrate-mag` reads.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from forestnav.sensing.calibration import MagCalibration, calibrate
from forestnav.sim.sensors import GRAVITY_MPS2, MagConfig, MagModel


@dataclass(frozen=True)
class CalibrationDance:
    """How the machine moves while the samples are taken."""

    turns: float = 4.0  # full turns on the spot
    samples: int = 800  # magnetometer samples over the whole dance (40 s at 20 Hz)
    roll_amplitude_rad: float = math.radians(12.0)
    pitch_amplitude_rad: float = math.radians(12.0)


DANCE = CalibrationDance()


def calibration_samples(
    mag: MagConfig, convergence_rad: float, rng: np.random.Generator, dance: CalibrationDance = DANCE
) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) raw magnetometer samples in microtesla and (N, 3) accelerometer samples at rest (m/s^2)."""
    model = MagModel(mag, convergence_rad, rng)
    dt = 1.0 / mag.rate_hz
    n = dance.samples
    s = np.linspace(0.0, 1.0, n, endpoint=False)
    yaw = 2.0 * math.pi * dance.turns * s
    # roll and pitch at incommensurate rates, so the tilts cover the turn rather than repeat with it
    roll = dance.roll_amplitude_rad * np.sin(2.0 * math.pi * 2.6 * s)
    pitch = dance.pitch_amplitude_rad * np.sin(2.0 * math.pi * 1.7 * s + 0.9)
    m_out = np.empty((n, 3))
    a_out = np.empty((n, 3))
    for i in range(n):
        f = model.sample(i * dt, dt, float(yaw[i]), float(roll[i]), float(pitch[i])).field_ut
        m_out[i] = f
        sr, cr, sp, cp = math.sin(roll[i]), math.cos(roll[i]), math.sin(pitch[i]), math.cos(pitch[i])
        a_out[i] = (-GRAVITY_MPS2 * sp, GRAVITY_MPS2 * sr * cp, GRAVITY_MPS2 * cr * cp)  # at rest: gravity only
    return m_out, a_out


def fitted_calibration(mag: MagConfig, convergence_rad: float, rng: np.random.Generator) -> MagCalibration:
    """The calibration `forestnav calibrate-mag` fits from the dance's samples (lsq, site field, accelerometer)."""
    m, a = calibration_samples(mag, convergence_rad, rng)
    return calibrate(m, method="lsq", field_norm_ut=mag.field_ut, accel=a, source="simulated calibration dance")


def write_samples_csv(path: str | Path, mag_ut: np.ndarray, accel_mps2: np.ndarray, rate_hz: float) -> None:
    """The samples as `calibrate-mag` reads them: t,mx,my,mz,ax,ay,az."""
    lines = ["t,mx,my,mz,ax,ay,az"]
    for i, (m, a) in enumerate(zip(mag_ut, accel_mps2, strict=True)):
        lines.append(f"{i / rate_hz:.3f}," + ",".join(repr(float(v)) for v in (*m, *a)))
    Path(path).write_text("\n".join(lines) + "\n")
