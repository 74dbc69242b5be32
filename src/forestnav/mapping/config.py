"""The occupancy grid's parameters, apart from the grid (which needs scipy) so a profile can hold them."""

from __future__ import annotations

import math
from dataclasses import dataclass

from forestnav.core.errors import ConfigError

OCCUPIED_THRESHOLD = 50  # cell value at and above which a cell counts as an obstacle


@dataclass(frozen=True, slots=True)
class GridConfig:
    """Occupancy grid parameters; every default with its unit.

    The thesis names the mechanism but not its numbers; these are ours:
    two hits (2 x 25 = 50) make a cell occupied, so one spurious cluster never blocks;
    a one-off ghost (25) is gone after 5 s, and a saturated cell (100) that is no longer
    seen stays occupied for 10 s, long enough to drive past an obstacle at 1 m/s.
    """

    resolution_m: float = 0.25  # cell side
    rows: int = 400  # window height (north), cells
    cols: int = 400  # window width (east), cells
    hit_increment: int = 25  # evidence added per reported box covering the cell (0..100 scale)
    decay_step: int = 5  # evidence removed from every cell each decay period
    decay_period_s: float = 1.0  # period of the decay
    occupied_threshold: int = OCCUPIED_THRESHOLD  # 0..100 scale
    half_width_m: float = 0.7  # half of the tractor's 1.4 m width
    safety_margin_m: float = 0.8  # extra clearance kept beyond the half width
    obstacle_range_m: float = 3.0  # distance transform is exact up to here, clipped beyond
    recenter_margin_m: float = 25.0  # shift the window when the tractor is this far from its centre

    def __post_init__(self) -> None:
        if not (self.resolution_m > 0 and math.isfinite(self.resolution_m)):
            raise ConfigError(f"grid resolution_m must be > 0, got {self.resolution_m}")
        if self.rows < 8 or self.cols < 8:
            raise ConfigError(f"grid must be at least 8 x 8 cells, got {self.rows} x {self.cols}")
        if not 0 < self.hit_increment <= 100:
            raise ConfigError(f"grid hit_increment must be in 1..100, got {self.hit_increment}")
        if not 0 <= self.decay_step <= 100:
            raise ConfigError(f"grid decay_step must be in 0..100, got {self.decay_step}")
        if not self.decay_period_s > 0:
            raise ConfigError(f"grid decay_period_s must be > 0, got {self.decay_period_s}")
        if not 0 < self.occupied_threshold <= 100:
            raise ConfigError(f"grid occupied_threshold must be in 1..100, got {self.occupied_threshold}")
        if self.half_width_m < 0 or self.safety_margin_m < 0:
            raise ConfigError("grid half_width_m and safety_margin_m must be >= 0")
        if not self.obstacle_range_m > self.inflation_radius_m:
            raise ConfigError(
                f"grid obstacle_range_m ({self.obstacle_range_m}) must exceed the inflation radius "
                f"({self.inflation_radius_m} m = half_width_m + safety_margin_m)"
            )

    @property
    def inflation_radius_m(self) -> float:
        return self.half_width_m + self.safety_margin_m
