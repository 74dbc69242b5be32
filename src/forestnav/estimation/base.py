"""The Estimator protocol and its registry."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

from forestnav.core.registry import Registry
from forestnav.core.types import Measurement, State, Twist
from forestnav.geo.frames import LocalFrame
from forestnav.sensing.calibration import MagCalibration


@dataclass(frozen=True)
class EstimatorSetup:
    """What every estimator is built from: the machine's mounts and the site's magnetic facts."""

    frame: LocalFrame
    lever_fwd_m: float  # GNSS antenna in the body frame
    lever_left_m: float
    mag_calibration: MagCalibration | None
    declination_rad: float  # magnetic north east of true north at the site
    gnss_heading_offset_rad: float = 0.0  # a dual-antenna receiver's baseline yaw in the body frame


class Estimator(Protocol):
    """Fuses timestamped measurements into the state of the tractor's reference point."""

    def reset(self) -> None: ...

    def update(self, now_s: float, measurements: Sequence[Measurement], last_cmd: Twist) -> State:
        """Consume the measurements that arrived since the last call and return the state at `now_s`."""
        ...


ESTIMATORS: Registry[Estimator] = Registry("estimator")  # factories take (setup: EstimatorSetup)
