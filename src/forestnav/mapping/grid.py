"""Occupancy grid of LiDAR obstacle boxes, thesis §5.2.2 ("Occupancy Grid Map").

Each cell holds an integer evidence value 0..100 (uint8). Every time the clustering node
reports a box, the cells inside the box (rasterised through the sensor's pose in the local
ENU frame) are raised by `hit_increment`, saturating at 100; every `decay_period_s` the whole
map is lowered by `decay_step`, down to 0, so "ghost" boxes caused by vibration fade away.
A cell is *occupied* at `occupied_threshold` (50) and above.

Layout and frames
-----------------
The grid is a rolling window in the local ENU frame. Cell ``(row, col)`` covers

    x in [origin_x_m + col * res, origin_x_m + (col + 1) * res)   (east)
    y in [origin_y_m + row * res, origin_y_m + (row + 1) * res)   (north)

so rows grow northwards and columns eastwards (draw it with ``imshow(origin="lower")``).
The default window is 400 x 400 cells of 0.25 m (100 m x 100 m, 160 kB); it is shifted by a
whole number of cells to stay centred on the tractor whenever the tractor gets more than
`recenter_margin_m` from its centre, forgetting what falls off the far edge. That serves a
200 m x 200 m mission (or any size) at 0.25 m cells: the planner only ever needs what the
LiDAR has seen in the last tens of metres, and obstacles out of the window are long decayed.

Inflation
---------
Evidence is stored as seen (no padding), and the configuration space for the tractor's
reference point (the centre of its ~2.0 m x 1.4 m footprint) is derived on demand:
`blocked_mask()` marks every cell whose centre lies within ``half_width_m + safety_margin_m``
of an occupied cell centre (a disc dilation computed from a distance transform, which the A*
heuristic reuses for its 1/d_obstacle term). Derived arrays are cached per map version.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from forestnav.core.types import ObstacleBox, Pose2D
from forestnav.mapping.config import GridConfig


def box_corners_world(pose: Pose2D, box: ObstacleBox) -> npt.NDArray[np.float64]:
    """The four corners (4, 2) of a sensor-frame box in the local ENU frame, counter-clockwise."""
    hl, hw = 0.5 * box.length_m, 0.5 * box.width_m
    local = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]])
    cb, sb = math.cos(box.yaw_rad), math.sin(box.yaw_rad)
    in_sensor = local @ np.array([[cb, sb], [-sb, cb]]) + (box.x_m, box.y_m)
    cp, sp = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
    return in_sensor @ np.array([[cp, sp], [-sp, cp]]) + (pose.x_m, pose.y_m)


class OccupancyGrid:
    """Rolling-window occupancy grid (thesis §5.2.2); state is the job, so it is a class."""

    def __init__(self, config: GridConfig | None = None, center_xy_m: tuple[float, float] = (0.0, 0.0)) -> None:
        self.config = config or GridConfig()
        c = self.config
        self.values = np.zeros((c.rows, c.cols), dtype=np.uint8)
        self.origin_x_m = 0.0
        self.origin_y_m = 0.0
        self._place_origin(*center_xy_m)
        self._last_decay_s: float | None = None
        self.version = 0  # bumped on every change of `values` or of the origin
        self.occupancy_version = 0  # bumped only when a cell crosses the occupied threshold or the window moves
        self._cache_version = -1
        self._dist_m: npt.NDArray[np.float32] | None = None
        self._blocked: npt.NDArray[np.bool_] | None = None

    # ----------------------------------------------------------------- geometry
    @property
    def resolution_m(self) -> float:
        return self.config.resolution_m

    @property
    def shape(self) -> tuple[int, int]:
        return (self.config.rows, self.config.cols)

    @property
    def center_xy_m(self) -> tuple[float, float]:
        c = self.config
        return (self.origin_x_m + 0.5 * c.cols * c.resolution_m, self.origin_y_m + 0.5 * c.rows * c.resolution_m)

    def _place_origin(self, cx_m: float, cy_m: float) -> None:
        c = self.config
        # origin on a multiple of the resolution so cells keep their world position across shifts
        self.origin_x_m = (math.floor(cx_m / c.resolution_m) - c.cols // 2) * c.resolution_m
        self.origin_y_m = (math.floor(cy_m / c.resolution_m) - c.rows // 2) * c.resolution_m

    def world_to_cell(self, x_m: float, y_m: float) -> tuple[int, int]:
        """(row, col) of the cell containing the point; may lie outside the window (see `in_bounds`)."""
        res = self.config.resolution_m
        return (math.floor((y_m - self.origin_y_m) / res), math.floor((x_m - self.origin_x_m) / res))

    def cell_to_world(self, row: float, col: float) -> tuple[float, float]:
        """Centre (x_m, y_m) of a cell; fractional indices interpolate."""
        res = self.config.resolution_m
        return (self.origin_x_m + (col + 0.5) * res, self.origin_y_m + (row + 0.5) * res)

    def cells_to_world(self, cells: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """(K, 2) [row, col] -> (K, 2) [x_m, y_m] cell centres."""
        rc = np.asarray(cells, dtype=np.float64).reshape(-1, 2)
        res = self.config.resolution_m
        return np.column_stack((self.origin_x_m + (rc[:, 1] + 0.5) * res, self.origin_y_m + (rc[:, 0] + 0.5) * res))

    def in_bounds(self, row: int, col: int) -> bool:
        return 0 <= row < self.config.rows and 0 <= col < self.config.cols

    def contains(self, x_m: float, y_m: float) -> bool:
        return self.in_bounds(*self.world_to_cell(x_m, y_m))

    # ------------------------------------------------------------------ updates
    def update(self, now_s: float, sensor_pose: Pose2D, boxes: Iterable[ObstacleBox]) -> None:
        """One detection message: decay for the time elapsed, follow the tractor, add the boxes."""
        self.decay(now_s)
        self.follow(sensor_pose.x_m, sensor_pose.y_m)
        self.add_boxes(sensor_pose, boxes)

    def add_boxes(self, sensor_pose: Pose2D, boxes: Iterable[ObstacleBox]) -> int:
        """Raise the cells whose centres lie inside each box; returns how many cell hits were applied."""
        hits = 0
        for box in boxes:
            hits += self._add_polygon(box_corners_world(sensor_pose, box))
        if hits:
            self.version += 1
        return hits

    def _add_polygon(self, corners: npt.NDArray[np.float64]) -> int:
        c = self.config
        res = c.resolution_m
        cmin = np.floor((corners.min(axis=0) - (self.origin_x_m, self.origin_y_m)) / res).astype(int)
        cmax = np.floor((corners.max(axis=0) - (self.origin_x_m, self.origin_y_m)) / res).astype(int)
        c0, r0 = max(int(cmin[0]), 0), max(int(cmin[1]), 0)
        c1, r1 = min(int(cmax[0]), c.cols - 1), min(int(cmax[1]), c.rows - 1)
        if c0 > c1 or r0 > r1:
            return 0
        xs = self.origin_x_m + (np.arange(c0, c1 + 1) + 0.5) * res
        ys = self.origin_y_m + (np.arange(r0, r1 + 1) + 0.5) * res
        px, py = np.meshgrid(xs, ys)
        inside = np.ones(px.shape, dtype=bool)
        for i in range(4):  # convex CCW polygon: inside = left of (or on) every edge
            ax, ay = corners[i]
            bx, by = corners[(i + 1) % 4]
            inside &= (bx - ax) * (py - ay) - (by - ay) * (px - ax) >= -1e-9
        if not inside.any():
            # a box thinner than a cell still marks the cell holding its centre
            mx, my = corners.mean(axis=0)
            row, col = self.world_to_cell(float(mx), float(my))
            if not self.in_bounds(row, col):
                return 0
            inside = np.zeros(px.shape, dtype=bool)
            inside[row - r0, col - c0] = True
        view = self.values[r0 : r1 + 1, c0 : c1 + 1]
        before = view[inside]
        raised = np.minimum(before.astype(np.int16) + c.hit_increment, 100)
        view[inside] = raised.astype(np.uint8)
        thr = c.occupied_threshold
        if ((before < thr) & (raised >= thr)).any():
            self.occupancy_version += 1
        return int(inside.sum())

    def decay(self, now_s: float) -> int:
        """Apply every decay period completed since the last one; returns how many were applied."""
        if self._last_decay_s is None or now_s < self._last_decay_s:
            self._last_decay_s = now_s  # first call, or the clock was reset
            return 0
        periods = math.floor((now_s - self._last_decay_s) / self.config.decay_period_s)
        if periods <= 0:
            return 0
        self._last_decay_s += periods * self.config.decay_period_s
        amount = min(periods * self.config.decay_step, 100)
        if amount and self.values.any():
            thr = self.config.occupied_threshold
            if ((self.values >= thr) & (self.values < thr + amount)).any():  # some occupied cell will free up
                self.occupancy_version += 1
            np.subtract(self.values, np.minimum(self.values, amount), out=self.values)
            self.version += 1
        return periods

    def follow(self, x_m: float, y_m: float) -> bool:
        """Shift the window to centre it on (x_m, y_m) once the point is far from the centre."""
        cx, cy = self.center_xy_m
        if max(abs(x_m - cx), abs(y_m - cy)) <= self.config.recenter_margin_m:
            return False
        self.recenter(x_m, y_m)
        return True

    def recenter(self, x_m: float, y_m: float) -> None:
        """Move the window so its centre cell holds (x_m, y_m); keeps the cells still in view."""
        res = self.config.resolution_m
        old_x, old_y = self.origin_x_m, self.origin_y_m
        self._place_origin(x_m, y_m)
        dc = round((self.origin_x_m - old_x) / res)
        dr = round((self.origin_y_m - old_y) / res)
        if dr == 0 and dc == 0:
            return
        shifted = np.zeros_like(self.values)
        rows, cols = self.shape
        # new[r, c] = old[r + dr, c + dc]
        src_r = slice(max(dr, 0), min(rows + dr, rows))
        dst_r = slice(max(-dr, 0), min(rows - dr, rows))
        src_c = slice(max(dc, 0), min(cols + dc, cols))
        dst_c = slice(max(-dc, 0), min(cols - dc, cols))
        if src_r.start < src_r.stop and src_c.start < src_c.stop:
            shifted[dst_r, dst_c] = self.values[src_r, src_c]
        self.values = shifted
        self.version += 1
        self.occupancy_version += 1

    def clear(self) -> None:
        self.values[:] = 0
        self.version += 1
        self.occupancy_version += 1

    # ---------------------------------------------------------------- queries
    def occupied_mask(self) -> npt.NDArray[np.bool_]:
        """Cells with evidence >= the occupied threshold (50)."""
        return self.values >= self.config.occupied_threshold

    def value_at(self, x_m: float, y_m: float) -> int:
        """Evidence at a point; 0 outside the window (unseen is free)."""
        row, col = self.world_to_cell(x_m, y_m)
        return int(self.values[row, col]) if self.in_bounds(row, col) else 0

    def _refresh(self) -> None:
        if self._cache_version == self.occupancy_version:  # the distances depend on occupied cells only
            return
        c = self.config
        self._dist_m = clipped_distance_cells(self.occupied_mask(), c.obstacle_range_m / c.resolution_m) * np.float32(
            c.resolution_m
        )
        # same rounding as the distance: centre-to-centre distance within the inflation radius
        self._blocked = self._dist_m <= np.float32(c.inflation_radius_m + 1e-6)
        self._cache_version = self.occupancy_version

    def obstacle_distance_m(self) -> npt.NDArray[np.float32]:
        """Distance from each cell centre to the nearest occupied cell centre, clipped at `obstacle_range_m`."""
        self._refresh()
        assert self._dist_m is not None
        return self._dist_m

    def blocked_mask(self) -> npt.NDArray[np.bool_]:
        """Configuration space of the reference point: occupied cells inflated by half width + margin."""
        self._refresh()
        assert self._blocked is not None
        return self._blocked

    def is_blocked_xy(self, x_m: float, y_m: float) -> bool:
        row, col = self.world_to_cell(x_m, y_m)
        return self.in_bounds(row, col) and bool(self.blocked_mask()[row, col])

    def path_clearance_m(self, path_xy: npt.ArrayLike, step_m: float | None = None) -> float:
        """Smallest obstacle distance met along a polyline (sampled at `step_m`, default half a cell)."""
        pts = np.asarray(path_xy, dtype=np.float64).reshape(-1, 2)
        if len(pts) == 0:
            return math.inf
        step = step_m or 0.5 * self.config.resolution_m
        samples = [pts[:1]]
        for a, b in itertools.pairwise(pts):
            n = max(math.ceil(float(np.hypot(*(b - a))) / step), 1)
            samples.append(a + (b - a) * (np.arange(1, n + 1)[:, None] / n))
        allp = np.concatenate(samples)
        rc = np.floor((allp[:, ::-1] - (self.origin_y_m, self.origin_x_m)) / self.config.resolution_m).astype(int)
        ok = (rc[:, 0] >= 0) & (rc[:, 0] < self.config.rows) & (rc[:, 1] >= 0) & (rc[:, 1] < self.config.cols)
        if not ok.any():
            return math.inf
        d = self.obstacle_distance_m()[rc[ok, 0], rc[ok, 1]]
        m = float(d.min())
        return math.inf if m >= self.config.obstacle_range_m else m


def clipped_distance_cells(occupied: npt.NDArray[np.bool_], range_cells: float) -> npt.NDArray[np.float32]:
    """Euclidean distance (cells) to the nearest occupied cell, exact up to `range_cells`, clipped beyond.

    The exact transform is only computed inside the bounding box of the occupied cells grown by
    the range (a sparse forest map is mostly empty), which is what "within a limited range" buys.
    """
    out = np.full(occupied.shape, np.float32(range_cells), dtype=np.float32)
    if not occupied.any():
        return out
    pad = math.ceil(range_cells) + 1
    rows = np.flatnonzero(occupied.any(axis=1))
    cols = np.flatnonzero(occupied.any(axis=0))
    r0, r1 = max(int(rows[0]) - pad, 0), min(int(rows[-1]) + pad + 1, occupied.shape[0])
    c0, c1 = max(int(cols[0]) - pad, 0), min(int(cols[-1]) + pad + 1, occupied.shape[1])
    sub = ndimage.distance_transform_edt(~occupied[r0:r1, c0:c1])
    out[r0:r1, c0:c1] = np.minimum(sub, range_cells).astype(np.float32)
    return out
