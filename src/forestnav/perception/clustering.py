"""Euclidean clustering of non-ground LiDAR points with a tolerance that grows with range.

Source: the idea of Yan, Duckett & Bellotto (2020), "Online learning for 3D LiDAR-based human detection:
experimental analysis of point cloud clustering and classification methods" (Autonomous Robots 44), ROS
package `adaptive_clustering`: a spinning LiDAR's points thin out with range, so the joining distance must grow
with it or a far object falls apart ring by ring. Theirs uses nested range zones of fixed tolerance; here the
tolerance is continuous in the range r (metres, horizontal, from the sensor):
    tol_xy(r) = max(tol_xy_min_m, tol_xy_per_m * r),   tol_z(r) = max(tol_z_min_m, tol_z_per_m * r),
and two points join when their horizontal distance is within tol_xy and their height difference within tol_z,
both taken at the farther point's range. The vertical tolerance is the larger one because a VLP-16's rings are
2 deg apart (0.52 m at 15 m) while its columns are 0.2 deg apart.

Speed: points are first merged into voxels of `voxel_m` (a hash table; their centroids stand for them), voxels
are binned into a 2D hash of cells of side tol_xy_min_m, and a union-find joins voxels whose centroids meet the
test. Why by hand: scipy/sklearn offer one fixed radius (no range-dependent or anisotropic tolerance), and a k-d
tree pair query over every point is an order of magnitude slower (see benchmarks/perception.py).
Labels are deterministic: clusters are numbered in the order of their first point in the input.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
import numpy.typing as npt


@numba.njit(cache=True, nogil=True)
def _find(parent: npt.NDArray[np.int64], i: int) -> int:
    while parent[i] != i:
        parent[i] = parent[parent[i]]  # path halving
        i = parent[i]
    return i


@numba.njit(cache=True, nogil=True, inline="always")
def _floor_div(v: float, d: float) -> int:
    """int(v // d), without the cost of Python's float floor division unless the rounded quotient is an integer
    (only then may the exact quotient lie just below it)."""
    t = v / d
    q = math.floor(t)
    return int(v // d) if q == t else q


@numba.njit(cache=True, nogil=True)
def _cluster_kernel(
    xyz: npt.NDArray[np.float64],
    voxel_m: float,
    tol_xy_min_m: float,
    tol_xy_per_m: float,
    tol_z_min_m: float,
    tol_z_per_m: float,
    min_points: int,
    max_points: int,
    near_points_m: float,
) -> tuple[npt.NDArray[np.int32], int, int, int]:
    n = xyz.shape[0]
    labels = np.full(n, -1, dtype=np.int32)
    if n == 0:
        return labels, 0, 0, 0
    # --- voxels: integer keys into an open-addressing hash table; voxels numbered in order of first point
    # (loops rather than array reductions here and below: they compile several times faster)
    ix = np.empty(n, dtype=np.int64)
    iy = np.empty(n, dtype=np.int64)
    iz = np.empty(n, dtype=np.int64)
    x0 = y0 = z0 = np.int64(2**62)
    y1 = z1 = -x0
    for i in range(n):
        ix[i] = _floor_div(xyz[i, 0], voxel_m)
        iy[i] = _floor_div(xyz[i, 1], voxel_m)
        iz[i] = _floor_div(xyz[i, 2], voxel_m)
        x0 = min(x0, ix[i])
        y0 = min(y0, iy[i])
        z0 = min(z0, iz[i])
        y1 = max(y1, iy[i])
        z1 = max(z1, iz[i])
    ny = y1 - y0 + 1
    nz = z1 - z0 + 1
    bits = 1
    while (1 << bits) < 2 * n:
        bits += 1
    cap = 1 << bits
    slot_key = np.full(cap, -1, dtype=np.int64)
    slot_vox = np.empty(cap, dtype=np.int64)
    shift = np.uint64(64 - bits)
    golden = np.uint64(11400714819323198485)  # Fibonacci hashing: 2^64 / golden ratio
    vox_of = np.empty(n, dtype=np.int64)
    nv = 0
    for i in range(n):
        key = ((ix[i] - x0) * ny + (iy[i] - y0)) * nz + (iz[i] - z0)
        slot = np.int64((np.uint64(key) * golden) >> shift)
        while slot_key[slot] != -1 and slot_key[slot] != key:
            slot = (slot + 1) & (cap - 1)
        if slot_key[slot] == -1:
            slot_key[slot] = key
            slot_vox[slot] = nv
            nv += 1
        vox_of[i] = slot_vox[slot]
    cnt = np.zeros(nv, dtype=np.int64)
    cen = np.zeros((nv, 3))
    for i in range(n):
        v = vox_of[i]
        cnt[v] += 1
        cen[v, 0] += xyz[i, 0]
        cen[v, 1] += xyz[i, 1]
        cen[v, 2] += xyz[i, 2]
    txy = np.empty(nv)
    tz = np.empty(nv)
    for v in range(nv):
        cen[v, 0] /= cnt[v]
        cen[v, 1] /= cnt[v]
        cen[v, 2] /= cnt[v]
        r = math.hypot(cen[v, 0], cen[v, 1])
        txy[v] = max(tol_xy_min_m, tol_xy_per_m * r)
        tz[v] = max(tol_z_min_m, tol_z_per_m * r)
    # --- 2D cell hash of side tol_xy_min (dense over the voxels' bounding box), counting sort of voxels by cell;
    # a voxel searches as many cells about it as the largest tolerance of a voxel near it needs
    cxmin = cymin = np.inf
    cxmax = cymax = -np.inf
    for v in range(nv):
        cxmin = min(cxmin, cen[v, 0])
        cymin = min(cymin, cen[v, 1])
        cxmax = max(cxmax, cen[v, 0])
        cymax = max(cymax, cen[v, 1])
    h = max(tol_xy_min_m, max(cxmax - cxmin, cymax - cymin) / 1024.0)  # cap the dense hash at 1024 x 1024 cells
    gx = np.empty(nv, dtype=np.int64)
    gy = np.empty(nv, dtype=np.int64)
    ngx = ngy = 1
    for v in range(nv):
        gx[v] = int((cen[v, 0] - cxmin) / h)
        gy[v] = int((cen[v, 1] - cymin) / h)
        ngx = max(ngx, gx[v] + 1)
        ngy = max(ngy, gy[v] + 1)
    start = np.zeros(ngx * ngy + 1, dtype=np.int64)
    for v in range(nv):
        start[gy[v] * ngx + gx[v] + 1] += 1
    for c in range(ngx * ngy):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    members = np.empty(nv, dtype=np.int64)
    for v in range(nv):
        c = gy[v] * ngx + gx[v]
        members[fill[c]] = v
        fill[c] += 1
    # --- union-find over voxel pairs; the smaller index becomes the root
    parent = np.empty(nv, dtype=np.int64)
    for v in range(nv):
        parent[v] = v
    for v in range(nv):
        vx, vy, vz = cen[v, 0], cen[v, 1], cen[v, 2]
        # a partner lies within its tolerance, so at most ~tol farther: its tolerance is below tol_xy(r + 1 m)
        reach = max(tol_xy_min_m, tol_xy_per_m * (math.hypot(vx, vy) + 1.0))
        rad = int(-(-reach // h))  # ceil
        ra = _find(parent, v)  # v's root, kept up to date through its unions below
        for dy in range(-rad, rad + 1):
            yy = gy[v] + dy
            if yy < 0 or yy >= ngy:
                continue
            for dx in range(-rad, rad + 1):
                xx = gx[v] + dx
                if xx < 0 or xx >= ngx:
                    continue
                c = yy * ngx + xx
                for m in range(start[c + 1] - 1, start[c] - 1, -1):  # members ascend: stop at v
                    w = members[m]
                    if w <= v:
                        break
                    t = max(txy[v], txy[w])
                    ex = cen[w, 0] - vx
                    ey = cen[w, 1] - vy
                    if ex * ex + ey * ey > t * t:
                        continue
                    if abs(cen[w, 2] - vz) > max(tz[v], tz[w]):
                        continue
                    b = _find(parent, w)
                    if ra != b:
                        if ra < b:
                            parent[b] = ra
                        else:
                            parent[ra] = b
                            ra = b
    # --- cluster sizes in points, size filter (the least size grows near the sensor), labels in order of first point
    size = np.zeros(nv, dtype=np.int64)
    root = np.empty(nv, dtype=np.int64)
    rmin = np.full(nv, np.inf)
    for v in range(nv):
        root[v] = _find(parent, v)
        size[root[v]] += cnt[v]
        rmin[root[v]] = min(rmin[root[v]], math.hypot(cen[v, 0], cen[v, 1]))
    need = np.zeros(nv, dtype=np.int64)
    n_small = 0
    n_large = 0
    for v in range(nv):
        if root[v] == v:
            need[v] = max(min_points, int(-(-near_points_m // max(rmin[v], 1e-3))))  # ceil
            if size[v] < need[v]:
                n_small += 1
            elif size[v] > max_points:
                n_large += 1
    lab_of_root = np.full(nv, -2, dtype=np.int64)  # -2: not seen yet, -1: filtered out
    n_clusters = 0
    for i in range(n):
        rt = root[vox_of[i]]
        lr = lab_of_root[rt]
        if lr == -2:
            if need[rt] <= size[rt] <= max_points:
                lr = n_clusters
                n_clusters += 1
            else:
                lr = -1
            lab_of_root[rt] = lr
        labels[i] = lr
    return labels, n_clusters, n_small, n_large


@dataclass(frozen=True, slots=True)
class Clusters:
    """Result of `cluster_points`: a label per point (-1: in no kept cluster) and counts."""

    labels: npt.NDArray[np.int32]
    n_clusters: int
    n_too_small: int  # clusters dropped for having fewer than min_points points
    n_too_large: int  # clusters dropped for having more than max_points points


def cluster_points(
    xyz_m: npt.NDArray[np.float64],
    *,
    voxel_m: float = 0.15,
    tol_xy_min_m: float = 0.25,
    tol_xy_per_m: float = 0.015,
    tol_z_min_m: float = 0.5,
    tol_z_per_m: float = 0.12,
    min_points: int = 3,
    max_points: int = 20000,
    near_points_m: float = 0.0,
) -> Clusters:
    """Range-adaptive Euclidean clusters of (N, 3) points in the levelled sensor frame (see the module docstring).

    A cluster is kept when it has at most `max_points` points and at least max(min_points, near_points_m / r),
    r its nearest horizontal range: near the sensor even a sliver of an object returns a full column of rings,
    while airborne dust returns a few scattered points."""
    pts = np.ascontiguousarray(xyz_m, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"xyz_m must be (N, 3), got {pts.shape}")
    labels, k, small, large = _cluster_kernel(pts, float(voxel_m), float(tol_xy_min_m), float(tol_xy_per_m),
                                              float(tol_z_min_m), float(tol_z_per_m), int(min_points),
                                              int(max_points), float(near_points_m))
    return Clusters(labels, int(k), int(small), int(large))


def warm_up() -> None:
    """Compile (or load from numba's cache) the clustering kernel on a tiny cloud."""
    pts = np.array([[1.0, 0.0, 0.0], [1.05, 0.0, 0.2], [5.0, 5.0, 0.0], [5.1, 5.0, 0.1], [5.0, 5.1, 0.3]])
    cluster_points(pts, min_points=2)
