"""Oriented boxes of point clusters: the minimum-area rectangle of each cluster's x, y points, and its height.

Source: convex hull by Andrew's monotone chain (Andrew 1979, "Another efficient algorithm for convex hulls in two
dimensions", IPL 9); the minimum-area enclosing rectangle has a side collinear with a hull edge (Freeman &
Shapira 1975, CACM 18), found with rotating calipers (Toussaint 1983, "Solving geometric problems with the
rotating calipers", IEEE MELECON).

Why by hand: shapely's `minimum_rotated_rectangle` works on one geometry per Python call (a scan has ~100
clusters); one numba kernel does every cluster of a scan in one call: a counting sort groups the points by cluster,
then one integer sort per cluster orders its points for the hull (coordinates rounded to the millimetre).

A box array is (K, 5) float64: x_m, y_m, length_m, width_m, yaw_rad in the frame of the points, with
length >= width, length along yaw, yaw in (-pi/2, pi/2].
"""

from __future__ import annotations

import math

import numba
import numpy as np
import numpy.typing as npt

from forestnav.core.types import ObstacleBox

HALF_PI = 0.5 * math.pi
_Q = 1 << 20  # millimetre offset of the sort keys: coordinates within +-1048 m


@numba.njit(cache=True, nogil=True)
def _cross(ox: float, oy: float, ax: float, ay: float, bx: float, by: float) -> float:
    return (ax - ox) * (by - oy) - (ay - oy) * (bx - ox)


@numba.njit(cache=True, nogil=True)
def _radix_sort(keys: npt.NDArray[np.int64]) -> npt.NDArray[np.int64]:
    """Non-negative int64 keys in ascending order: LSD radix sort, 11-bit digits (a few loops: it compiles in a
    fraction of the time numba takes for np.sort, and runs faster on a scan's ~10k keys)."""
    n = keys.shape[0]
    a = keys.copy()
    b = np.empty(n, dtype=np.int64)
    top = np.int64(0)
    for i in range(n):
        top = max(top, a[i])
    shift = 0
    while shift < 63 and (top >> shift) > 0:
        count = np.zeros(2049, dtype=np.int64)
        for i in range(n):
            count[((a[i] >> shift) & 2047) + 1] += 1
        for d in range(2048):
            count[d + 1] += count[d]
        for i in range(n):
            d = (a[i] >> shift) & 2047
            b[count[d]] = a[i]
            count[d] += 1
        a, b = b, a
        shift += 11
    return a


@numba.njit(cache=True, nogil=True)
def _hull_sorted(px: npt.NDArray[np.float64], py: npt.NDArray[np.float64]) -> npt.NDArray[np.int64]:
    """Indices of the convex hull of points already sorted by (x, y), counter-clockwise, without collinear or
    repeated points."""
    n = px.shape[0]
    hull = np.empty(2 * n + 1, dtype=np.int64)
    hx = np.empty(2 * n + 1)  # the hull's coordinates alongside: no double indirection in the inner test
    hy = np.empty(2 * n + 1)
    k = 0
    for i in range(n):
        x, y = px[i], py[i]
        while k >= 2 and _cross(hx[k - 2], hy[k - 2], hx[k - 1], hy[k - 1], x, y) <= 0:
            k -= 1
        hull[k] = i
        hx[k] = x
        hy[k] = y
        k += 1
    lower = k + 1
    for i in range(n - 2, -1, -1):
        x, y = px[i], py[i]
        while k >= lower and _cross(hx[k - 2], hy[k - 2], hx[k - 1], hy[k - 1], x, y) <= 0:
            k -= 1
        hull[k] = i
        hx[k] = x
        hy[k] = y
        k += 1
    if k > 1:
        k -= 1  # the last point repeats the first
    if k == 2 and px[hull[0]] == px[hull[1]] and py[hull[0]] == py[hull[1]]:
        k = 1
    return hull[:k].copy()


@numba.njit(cache=True, nogil=True)
def _min_rect(hx: npt.NDArray[np.float64], hy: npt.NDArray[np.float64]) -> tuple[float, float, float, float, float]:
    """(cx, cy, length, width, yaw) of the minimum-area rectangle of a CCW convex polygon (>= 3 vertices),
    by rotating calipers: for each edge, the far points along it and across it advance monotonically."""
    h = hx.shape[0]
    best = np.inf
    out = (0.0, 0.0, 0.0, 0.0, 0.0)
    right = 0
    top = 0
    left = 0
    for i in range(h):
        j = (i + 1) % h
        ux = hx[j] - hx[i]
        uy = hy[j] - hy[i]
        norm = math.hypot(ux, uy)
        ux /= norm
        uy /= norm
        nx, ny = -uy, ux  # the inward normal of a CCW polygon
        if i == 0:
            for m in range(h):  # first edge: full scans give the starting caliper positions
                if ux * (hx[m] - hx[0]) + uy * (hy[m] - hy[0]) > ux * (hx[right] - hx[0]) + uy * (hy[right] - hy[0]):
                    right = m
                if nx * (hx[m] - hx[0]) + ny * (hy[m] - hy[0]) > nx * (hx[top] - hx[0]) + ny * (hy[top] - hy[0]):
                    top = m
                if ux * (hx[m] - hx[0]) + uy * (hy[m] - hy[0]) < ux * (hx[left] - hx[0]) + uy * (hy[left] - hy[0]):
                    left = m
        else:
            for _ in range(h):
                nxt = (right + 1) % h
                if ux * (hx[nxt] - hx[right]) + uy * (hy[nxt] - hy[right]) >= 0.0 and nxt != i:
                    right = nxt
                else:
                    break
            for _ in range(h):
                nxt = (top + 1) % h
                if nx * (hx[nxt] - hx[top]) + ny * (hy[nxt] - hy[top]) >= 0.0 and nxt != i:
                    top = nxt
                else:
                    break
            for _ in range(h):
                nxt = (left + 1) % h
                if ux * (hx[nxt] - hx[left]) + uy * (hy[nxt] - hy[left]) <= 0.0 and nxt != j:
                    left = nxt
                else:
                    break
        hi = ux * (hx[right] - hx[i]) + uy * (hy[right] - hy[i])
        lo = ux * (hx[left] - hx[i]) + uy * (hy[left] - hy[i])
        wd = nx * (hx[top] - hx[i]) + ny * (hy[top] - hy[i])
        area = (hi - lo) * wd
        if area < best:
            best = area
            mid = 0.5 * (hi + lo)
            out = (hx[i] + ux * mid + nx * 0.5 * wd, hy[i] + uy * mid + ny * 0.5 * wd, hi - lo, wd,
                   math.atan2(uy, ux))
    return out


@numba.njit(cache=True, nogil=True)
def _normalise(cx: float, cy: float, length: float, width: float, yaw: float,
               min_size_m: float) -> tuple[float, float, float, float, float]:
    if width > length:
        length, width = width, length
        yaw += HALF_PI
    yaw = math.atan2(math.sin(yaw), math.cos(yaw))
    if yaw > HALF_PI:
        yaw -= math.pi
    elif yaw <= -HALF_PI:
        yaw += math.pi
    return cx, cy, max(length, min_size_m), max(width, min_size_m), yaw


@numba.njit(cache=True, nogil=True)
def _rect_of(px: npt.NDArray[np.float64], py: npt.NDArray[np.float64],
             min_size_m: float) -> tuple[float, float, float, float, float]:
    """The rectangle of points sorted by (x, y)."""
    hull = _hull_sorted(px, py)
    h = hull.shape[0]
    if h == 1:
        return px[hull[0]], py[hull[0]], min_size_m, min_size_m, 0.0
    if h == 2:  # every point on one line: a segment
        x0, y0, x1, y1 = px[hull[0]], py[hull[0]], px[hull[1]], py[hull[1]]
        return _normalise(0.5 * (x0 + x1), 0.5 * (y0 + y1), math.hypot(x1 - x0, y1 - y0), 0.0,
                          math.atan2(y1 - y0, x1 - x0), min_size_m)
    cx, cy, length, width, yaw = _min_rect(px[hull], py[hull])
    return _normalise(cx, cy, length, width, yaw, min_size_m)


@numba.njit(cache=True, nogil=True)
def _boxes_kernel(
    xyz: npt.NDArray[np.float64],
    ground_z: npt.NDArray[np.float64],
    labels: npt.NDArray[np.int32],
    n_clusters: int,
    min_size_m: float,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    n = xyz.shape[0]
    # The points grouped by cluster (a counting sort by label), then each cluster sorted by (x, y) for the hull
    # with one integer sort on x, y in millimetres packed into one key (the hull runs on those coordinates).
    start = np.zeros(n_clusters + 1, dtype=np.int64)
    boxes = np.zeros((n_clusters, 5))
    heights = np.zeros(n_clusters)
    top = np.full(n_clusters, -np.inf)
    bottom = np.full(n_clusters, np.inf)
    gsum = np.zeros(n_clusters)
    for i in range(n):
        lab = labels[i]
        if lab >= 0:
            start[lab + 1] += 1
            top[lab] = max(top[lab], xyz[i, 2])
            bottom[lab] = min(bottom[lab], xyz[i, 2])
            gsum[lab] += ground_z[i]
    for k in range(n_clusters):
        start[k + 1] += start[k]
    m = start[n_clusters]
    fill = start[:-1].copy()
    gx = np.empty(m, dtype=np.int64)
    gy = np.empty(m, dtype=np.int64)
    for i in range(n):
        lab = labels[i]
        if lab >= 0:
            t = fill[lab]
            gx[t] = min(max(round(xyz[i, 0] * 1000.0), -_Q), _Q - 1) + _Q
            gy[t] = min(max(round(xyz[i, 1] * 1000.0), -_Q), _Q - 1) + _Q
            fill[lab] = t + 1
    px = np.empty(m)
    py = np.empty(m)
    for k in range(n_clusters):
        s0, s1 = start[k], start[k + 1]
        if s1 == s0:
            continue
        x0 = y0 = np.int64(2 * _Q)
        y1 = np.int64(0)
        for t in range(s0, s1):
            x0 = min(x0, gx[t])
            y0 = min(y0, gy[t])
            y1 = max(y1, gy[t])
        by = 0
        while (np.int64(1) << by) <= y1 - y0:
            by += 1
        keys = np.empty(s1 - s0, dtype=np.int64)
        for t in range(s0, s1):
            keys[t - s0] = ((gx[t] - x0) << by) | (gy[t] - y0)
        keys = _radix_sort(keys)
        ymask = (np.int64(1) << by) - 1
        for t in range(s1 - s0):
            px[s0 + t] = ((keys[t] >> by) + x0 - _Q) * 0.001
            py[s0 + t] = ((keys[t] & ymask) + y0 - _Q) * 0.001
        cx, cy, length, width, yaw = _rect_of(px[s0:s1], py[s0:s1], min_size_m)
        boxes[k, 0] = cx
        boxes[k, 1] = cy
        boxes[k, 2] = length
        boxes[k, 3] = width
        boxes[k, 4] = yaw
        heights[k] = top[k] - gsum[k] / (s1 - s0)
    extents = np.zeros(n_clusters)
    for k in range(n_clusters):
        if start[k + 1] > start[k]:
            extents[k] = top[k] - bottom[k]
    return boxes, heights, extents


def cluster_boxes(
    xyz_m: npt.NDArray[np.float64],
    ground_z_m: npt.NDArray[np.float64],
    labels: npt.NDArray[np.int32],
    n_clusters: int,
    *,
    min_size_m: float = 0.1,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """(boxes (K, 5), heights (K,), extents (K,)): for each cluster k of `labels` (-1: none), its minimum-area
    rectangle in x, y (sides at least `min_size_m`), its height (the top point minus the mean ground height under
    its points, `ground_z_m`, one per point) and its vertical extent (top point minus lowest point)."""
    pts = np.ascontiguousarray(xyz_m, dtype=np.float64)
    g = np.ascontiguousarray(ground_z_m, dtype=np.float64)
    lab = np.ascontiguousarray(labels, dtype=np.int32)
    if pts.ndim != 2 or pts.shape[1] != 3 or g.shape != (pts.shape[0],) or lab.shape != (pts.shape[0],):
        raise ValueError(f"need xyz (N, 3), ground (N,), labels (N,); got {pts.shape}, {g.shape}, {lab.shape}")
    if len(lab) and int(lab.max()) >= n_clusters:
        raise ValueError(f"labels go up to {int(lab.max())} but n_clusters is {n_clusters}")
    return _boxes_kernel(pts, g, lab, int(n_clusters), float(min_size_m))


def min_area_rect(xy_m: npt.NDArray[np.float64], *, min_size_m: float = 0.0) -> tuple[float, float, float, float,
                                                                                       float]:
    """(cx, cy, length, width, yaw) of the minimum-area rectangle of (N, 2) points (N >= 1)."""
    pts = np.asarray(xy_m, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] == 0:
        raise ValueError(f"xy_m must be (N, 2) with N >= 1, got {pts.shape}")
    order = np.lexsort((pts[:, 1], pts[:, 0]))
    r = _rect_of(np.ascontiguousarray(pts[order, 0]), np.ascontiguousarray(pts[order, 1]), float(min_size_m))
    return float(r[0]), float(r[1]), float(r[2]), float(r[3]), float(r[4])


def to_obstacle_boxes(boxes: npt.NDArray[np.float64]) -> tuple[ObstacleBox, ...]:
    """A (K, 5) box array as ObstacleBox values."""
    return tuple(ObstacleBox(float(b[0]), float(b[1]), float(b[2]), float(b[3]), float(b[4])) for b in boxes)


def warm_up() -> None:
    """Compile (or load from numba's cache) the box kernels on a tiny cloud."""
    pts = np.array([[1.0, 0.0, 0.0], [1.5, 0.2, 1.0], [1.2, 0.6, 0.5], [3.0, 3.0, 0.2], [3.0, 3.5, 0.2]])
    cluster_boxes(pts, np.zeros(5), np.array([0, 0, 0, 1, 1], dtype=np.int32), 2)
    min_area_rect(pts[:3, :2])
