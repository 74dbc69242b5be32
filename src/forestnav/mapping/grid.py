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

import math
from collections.abc import Iterable

import numba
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


@numba.njit(cache=True, nogil=True)
def _raise_boxes(values: npt.NDArray[np.uint8], boxes: npt.NDArray[np.float64], pose_x_m: float, pose_y_m: float,
                 pose_yaw_rad: float, origin_x_m: float, origin_y_m: float, res_m: float, hit_increment: int,
                 threshold: int) -> tuple[int, int]:
    """Raise the cells whose centres lie inside each sensor-frame box (K, 5: x, y, length, width, yaw) seen from
    the sensor pose, in order; returns (cell hits, boxes that made a cell cross `threshold`).

    Per box: the corners as `box_corners_world` computes them, the cells of their bounding range clipped to the
    window, and a cell is inside when its centre is left of (or on, within 1e-9) every edge of the CCW
    rectangle; a box thinner than a cell marks the cell holding its corners' mean."""
    rows, cols = values.shape
    cp, sp = math.cos(pose_yaw_rad), math.sin(pose_yaw_rad)
    qx = np.empty(4)
    qy = np.empty(4)
    hits = 0
    crossings = 0
    for k in range(boxes.shape[0]):
        hl, hw = 0.5 * boxes[k, 2], 0.5 * boxes[k, 3]
        cb, sb = math.cos(boxes[k, 4]), math.sin(boxes[k, 4])
        for i in range(4):  # (hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw): counter-clockwise
            lx = hl if i == 0 or i == 3 else -hl
            ly = hw if i < 2 else -hw
            sx = lx * cb + ly * -sb + boxes[k, 0]
            sy = lx * sb + ly * cb + boxes[k, 1]
            qx[i] = sx * cp + sy * -sp + pose_x_m
            qy[i] = sx * sp + sy * cp + pose_y_m
        c0 = max(math.floor((min(qx[0], qx[1], qx[2], qx[3]) - origin_x_m) / res_m), 0)
        r0 = max(math.floor((min(qy[0], qy[1], qy[2], qy[3]) - origin_y_m) / res_m), 0)
        c1 = min(math.floor((max(qx[0], qx[1], qx[2], qx[3]) - origin_x_m) / res_m), cols - 1)
        r1 = min(math.floor((max(qy[0], qy[1], qy[2], qy[3]) - origin_y_m) / res_m), rows - 1)
        if c0 > c1 or r0 > r1:
            continue
        n = 0
        crossed = False
        for r in range(r0, r1 + 1):
            py = origin_y_m + (r + 0.5) * res_m
            for c in range(c0, c1 + 1):
                px = origin_x_m + (c + 0.5) * res_m
                inside = True
                for i in range(4):
                    j = (i + 1) % 4
                    if not (qx[j] - qx[i]) * (py - qy[i]) - (qy[j] - qy[i]) * (px - qx[i]) >= -1e-9:
                        inside = False  # (written so that a NaN is outside)
                        break
                if inside:
                    before = int(values[r, c])
                    raised = min(before + hit_increment, 100)
                    values[r, c] = raised
                    crossed |= before < threshold <= raised
                    n += 1
        if n == 0:  # a box thinner than a cell still marks the cell holding its centre
            mx = (qx[0] + qx[1] + qx[2] + qx[3]) / 4.0
            my = (qy[0] + qy[1] + qy[2] + qy[3]) / 4.0
            r = math.floor((my - origin_y_m) / res_m)
            c = math.floor((mx - origin_x_m) / res_m)
            if not (0 <= r < rows and 0 <= c < cols):
                continue
            before = int(values[r, c])
            raised = min(before + hit_increment, 100)
            values[r, c] = raised
            crossed = before < threshold <= raised
            n = 1
        hits += n
        crossings += crossed
    return hits, crossings


_warm = False


def warm_up() -> None:
    """Compile (or load from numba's cache) the grid's kernels on a tiny grid; the grid calls it when built."""
    global _warm
    if not _warm:
        _raise_boxes(np.zeros((8, 8), dtype=np.uint8), np.array([[1.0, 1.0, 0.5, 0.5, 0.1]]), 0.0, 0.0, 0.0,
                     0.0, 0.0, 0.25, 25, 50)
        path = np.array([[0.1, 0.1], [1.0, 1.2]])
        _path_min(np.zeros((8, 8), dtype=np.float32), path, 0.125, 0.0, 0.0, 0.25)
        _path_min_occupied(np.full((8, 8), 60, dtype=np.uint8), 50, path, 0.125, 0.0, 0.0, 0.25, 12.0)
        _warm = True


class OccupancyGrid:
    """Rolling-window occupancy grid (thesis §5.2.2); state is the job, so it is a class."""

    def __init__(self, config: GridConfig | None = None, center_xy_m: tuple[float, float] = (0.0, 0.0)) -> None:
        warm_up()  # at construction, never inside a control tick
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
        arr = np.array([(b.x_m, b.y_m, b.length_m, b.width_m, b.yaw_rad) for b in boxes], dtype=np.float64)
        if arr.size == 0:
            return 0
        c = self.config
        hits, crossings = _raise_boxes(self.values, arr.reshape(-1, 5), float(sensor_pose.x_m),
                                       float(sensor_pose.y_m), float(sensor_pose.yaw_rad), self.origin_x_m,
                                       self.origin_y_m, c.resolution_m, c.hit_increment, c.occupied_threshold)
        self.occupancy_version += crossings
        if hits:
            self.version += 1
        return int(hits)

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
        """Smallest obstacle distance met along a polyline (sampled at `step_m`, default half a cell).

        The same value `obstacle_distance_m()` holds at the samples' cells, found about each sample alone: the
        navigator asks after every change of the occupied cells, far more often than it replans."""
        pts = np.ascontiguousarray(np.asarray(path_xy, dtype=np.float64).reshape(-1, 2))
        if len(pts) == 0:
            return math.inf
        c = self.config
        step = step_m or 0.5 * c.resolution_m
        if self._cache_version == self.occupancy_version and self._dist_m is not None:
            m = _path_min(self._dist_m, pts, float(step), self.origin_x_m, self.origin_y_m, c.resolution_m)
        else:
            m = _path_min_occupied(self.values, c.occupied_threshold, pts, float(step), self.origin_x_m,
                                   self.origin_y_m, c.resolution_m, c.obstacle_range_m / c.resolution_m)
        return math.inf if m >= c.obstacle_range_m else m


@numba.njit(cache=True, nogil=True)
def _path_cells(pts: npt.NDArray[np.float64], step_m: float, origin_x_m: float, origin_y_m: float, res_m: float,
                rows: int, cols: int) -> npt.NDArray[np.int64]:
    """(K, 2) row, col of the polyline's samples that fall in the window, in order: its first vertex, then each
    segment's ceil(length / step_m) (at least 1) evenly spaced points up to its end vertex."""
    total = 1
    for s in range(1, pts.shape[0]):
        total += max(math.ceil(math.hypot(pts[s, 0] - pts[s - 1, 0], pts[s, 1] - pts[s - 1, 1]) / step_m), 1)
    out = np.empty((total, 2), dtype=np.int64)
    k_out = 0
    for s in range(pts.shape[0]):
        ax, ay = pts[max(s - 1, 0), 0], pts[max(s - 1, 0), 1]
        bx, by = pts[s, 0], pts[s, 1]
        n = 1 if s == 0 else max(math.ceil(math.hypot(bx - ax, by - ay) / step_m), 1)
        for k in range(1, n + 1):
            if s == 0:
                x, y = bx, by
            else:
                f = k / n
                x = ax + (bx - ax) * f
                y = ay + (by - ay) * f
            r = math.floor((y - origin_y_m) / res_m)
            c = math.floor((x - origin_x_m) / res_m)
            if 0 <= r < rows and 0 <= c < cols:
                out[k_out, 0], out[k_out, 1] = r, c
                k_out += 1
    return out[:k_out]


@numba.njit(cache=True, nogil=True)
def _path_min(dist_m: npt.NDArray[np.float32], pts: npt.NDArray[np.float64], step_m: float, origin_x_m: float,
              origin_y_m: float, res_m: float) -> float:
    """Least `dist_m` over the cells of the polyline's samples in the window (`_path_cells`; inf: none in it)."""
    rows, cols = dist_m.shape
    best = math.inf
    for rc in _path_cells(pts, step_m, origin_x_m, origin_y_m, res_m, rows, cols):
        best = min(best, float(dist_m[rc[0], rc[1]]))
    return best


@numba.njit(cache=True, nogil=True)
def _path_min_occupied(values: npt.NDArray[np.uint8], threshold: int, pts: npt.NDArray[np.float64], step_m: float,
                       origin_x_m: float, origin_y_m: float, res_m: float, range_cells: float) -> float:
    """`_path_min` over the distances `clipped_distance_cells` gives (times the resolution, in float32 as the
    grid keeps them), each found from the occupied cells (values >= threshold) within range of its cell."""
    rows, cols = values.shape
    reach = math.ceil(range_cells)
    far = np.float32(range_cells) * np.float32(res_m)
    best = math.inf
    last_r = last_c = -1
    for rc in _path_cells(pts, step_m, origin_x_m, origin_y_m, res_m, rows, cols):
        r, c = rc[0], rc[1]
        if r == last_r and c == last_c:
            continue  # the cell just looked at
        last_r, last_c = r, c
        d2 = -1
        for rr in range(max(r - reach, 0), min(r + reach, rows - 1) + 1):
            for cc in range(max(c - reach, 0), min(c + reach, cols - 1) + 1):
                if values[rr, cc] >= threshold:
                    e = (rr - r) * (rr - r) + (cc - c) * (cc - c)
                    if d2 < 0 or e < d2:
                        d2 = e
        v = far if d2 < 0 else np.float32(min(math.sqrt(d2), range_cells)) * np.float32(res_m)
        best = min(best, float(v))
    return best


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
