"""Following a planned polyline leg by leg.

The controllers track straight segments; a planned path is a polyline. `PathTracker`
says which leg the tractor is on and hands the controller that leg, extended past its
end when it is not the last one so that a controller's speed profile does not brake at
every corner of a detour.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

from forestnav.control.common import segment_frame
from forestnav.core.types import Segment


@dataclass
class PathTracker:
    """Which leg of a planned polyline the tractor is on, advanced as it drives."""

    path: list[tuple[float, float]]
    switch_m: float = 0.4  # move to the next leg this far before the current leg's end
    extend_m: float = 3.0  # a non-final leg is presented this much longer than it is
    leg: int = 0
    _legs: list[Segment] = field(default_factory=list)

    def __post_init__(self) -> None:
        pts = [p for i, p in enumerate(self.path) if i == 0 or math.dist(p, self.path[i - 1]) > 1e-6]
        if len(pts) < 2:
            pts = [pts[0], pts[0]]
        self.path = pts
        self._legs = [Segment(a[0], a[1], b[0], b[1]) for a, b in itertools.pairwise(pts)]

    @property
    def legs(self) -> list[Segment]:
        return self._legs

    @property
    def on_last_leg(self) -> bool:
        return self.leg >= len(self._legs) - 1

    def update(self, x_m: float, y_m: float) -> Segment:
        """Advance past legs the tractor has finished; return the segment to track now."""
        while not self.on_last_leg:
            f = segment_frame(self._legs[self.leg], x_m, y_m)
            nxt = segment_frame(self._legs[self.leg + 1], x_m, y_m)
            if f.remaining_m <= self.switch_m or (nxt.along_m > 0.0 and abs(nxt.cross_m) < abs(f.cross_m)):
                self.leg += 1
            else:
                break
        seg = self._legs[self.leg]
        if self.on_last_leg or seg.length_m == 0.0:
            return seg
        k = (seg.length_m + self.extend_m) / seg.length_m
        return Segment(seg.x0_m, seg.y0_m, seg.x0_m + k * (seg.x1_m - seg.x0_m), seg.y0_m + k * (seg.y1_m - seg.y0_m))

    def remaining_path(self, x_m: float, y_m: float) -> list[tuple[float, float]]:
        """The current position followed by the path's points still ahead."""
        return [(x_m, y_m), *self.path[self.leg + 1 :]]

    @property
    def end(self) -> tuple[float, float]:
        return self.path[-1]
