"""Ground removal on sloped terrain, from one scan: the lowest point of each grid cell, tested for being ground,
and a local plane per cell through the ground seeds about it; a point well above its cell's plane is an obstacle.

Steps (cells of 0.5 m in x, y):
1. slope cone: a cell's lowest point is a ground seed unless a cell's lowest point within `cone_cells` lies lower
   than tan(max_slope) * distance below it (then it stands on an object: a trunk's foot, a rock's face);
2. leave-out plane: a seed more than `plane_tol_m` above the plane of the seeds nearer *and* farther than it (by
   `band_m` in range, which leaves out the face it may belong to) is dropped: a low rock that a single ring hits
   while the ground between two rings goes unseen;
3. per occupied cell, the plane through the seeds of the smallest window (up to `fit_cells`) that holds seeds on
   both sides in range, so slopes between rings are interpolated, and occluded cells (behind a trunk) borrow the
   ground of their neighbours.
Where the ground about an object is out of sight (downhill beyond the lowest beam) its lowest return is taken for
the ground: the object is kept above it.

Source: the lowest-point-per-cell grid with a neighbourhood is the "min-z grid" of Thrun et al. (2006),
"Stanley: The robot that won the DARPA Grand Challenge" (J. Field Robotics 23) and of the progressive
morphological filter of Zhang et al. (2003, IEEE TGRS 41); the slope cone is the slope-based filter of Vosselman
(2000), "Slope based filtering of laser altimetry data" (IAPRS 33); testing a point against the ground line
fitted on both sides of it follows Himmelsbach et al. (2010), "Fast segmentation of 3D point clouds for ground
vehicles" (IEEE IV). The local plane fits are ours.

Frames: every point is in the gravity-levelled sensor frame (x forward, y left, z up, metres), so "up" is
against gravity and slopes are the terrain's own.

Why by hand: no maintained Python library does slope-tolerant ground segmentation of a single scan at a few
milliseconds (PCL's progressive morphological filter is C++ and not on PyPI; open3d's plane RANSAC fits one plane).
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np
import numpy.typing as npt


@numba.njit(cache=True, nogil=True)
def _fit_plane(
    xyz: npt.NDArray[np.float64],
    low: npt.NDArray[np.int64],
    rlow: npt.NDArray[np.float64],
    seed: npt.NDArray[np.bool_],
    nx: int,
    cell: int,
    skip: int | np.int64,
    xc: float,
    yc: float,
    min_support: int | np.int64,
    max_radius: int,
    ridge_m2: float,
    max_grad: float,
    r_c: float,
    band_m: float,
    skip_band: bool | np.bool_,
    min_side: int | np.int64,
) -> tuple[float, float, float, int, int, int]:
    """Plane z = a + b (x - xc) + c (y - yc) through the seeds about `cell` (cell `skip` left out and, with
    `skip_band`, the seeds whose horizontal range is within `band_m` of `r_c`). The square window grows ring by
    ring until it holds `min_support` seeds of which `min_side` are nearer than r_c - band_m and `min_side`
    farther than r_c + band_m (a plane between two LiDAR rings, not extrapolated from one), or reaches
    `max_radius` cells. A small ridge on
    the slopes keeps collinear seeds (one ring's arc) from tilting the plane across the ring; a slope steeper than
    `max_grad` is capped. Returns (a, b, c, seeds used, nearer, farther); no seed: (nan, 0, 0, 0, 0, 0)."""
    cx, cy = cell % nx, cell // nx
    s1 = sx = sy = sz = sxx = sxy = syy = sxz = syz = 0.0
    near = 0
    far = 0
    for rad in range(0, max_radius + 1):
        for dy in range(-rad, rad + 1):
            yy = cy + dy
            if yy < 0 or yy >= nx:
                continue
            step = 1 if abs(dy) == rad else 2 * rad  # the square's rim only: the inside was summed before
            for dx in range(-rad, rad + 1, step):
                xx = cx + dx
                if xx < 0 or xx >= nx:
                    continue
                m = yy * nx + xx
                if not seed[m] or m == skip:
                    continue
                lj = low[m]
                dr = rlow[m] - r_c
                if dr < -band_m:
                    near += 1
                elif dr > band_m:
                    far += 1
                elif skip_band:
                    continue
                px = xyz[lj, 0] - xc
                py = xyz[lj, 1] - yc
                pz = xyz[lj, 2]
                s1 += 1.0
                sx += px
                sy += py
                sz += pz
                sxx += px * px
                sxy += px * py
                syy += py * py
                sxz += px * pz
                syz += py * pz
        if rad >= 1 and s1 >= min_support and near >= min_side and far >= min_side:
            break
    if s1 == 0.0:
        return math.nan, 0.0, 0.0, 0, 0, 0
    # centred normal equations: slopes from the seeds' spread, then the offset through their mean
    mx, my, mz = sx / s1, sy / s1, sz / s1
    cxx = sxx - s1 * mx * mx + ridge_m2 * s1
    cyy = syy - s1 * my * my + ridge_m2 * s1
    cxy = sxy - s1 * mx * my
    cxz = sxz - s1 * mx * mz
    cyz = syz - s1 * my * mz
    det = cxx * cyy - cxy * cxy
    gb = (cyy * cxz - cxy * cyz) / det
    gc = (cxx * cyz - cxy * cxz) / det
    g = math.hypot(gb, gc)
    if g > max_grad:
        gb *= max_grad / g
        gc *= max_grad / g
    return mz - gb * mx - gc * my, gb, gc, int(s1), near, far


@numba.njit(cache=True, nogil=True)
def _ground_kernel(
    xyz: npt.NDArray[np.float64],
    cell_m: float,
    half_extent_m: float,
    rise_per_m: float,
    seed_tol_m: float,
    cone_cells: int,
    fit_cells: int,
    plane_tol_m: float,
    band_m: float,
    ridge_m2: float,
) -> npt.NDArray[np.float64]:
    """Ground height under every point (metres, levelled frame); see the module docstring for the method."""
    n = xyz.shape[0]
    nx = int(-(-2.0 * half_extent_m // cell_m))  # ceil
    ncell = nx * nx
    cell_of = np.empty(n, dtype=np.int64)
    zmin = np.full(ncell, np.inf)
    low = np.full(ncell, -1, dtype=np.int64)
    for i in range(n):
        cx = min(max(int((xyz[i, 0] + half_extent_m) // cell_m), 0), nx - 1)
        cy = min(max(int((xyz[i, 1] + half_extent_m) // cell_m), 0), nx - 1)
        c = cy * nx + cx
        cell_of[i] = c
        if xyz[i, 2] < zmin[c]:
            zmin[c] = xyz[i, 2]
            low[c] = i
    n_occ = 0
    for c in range(ncell):
        if low[c] >= 0:
            n_occ += 1
    occ = np.empty(n_occ, dtype=np.int64)
    k = 0
    for c in range(ncell):
        if low[c] >= 0:
            occ[k] = c
            k += 1

    # 1. slope cone: a cell's lowest point is a ground seed unless a nearby cell's lowest point lies lower than
    # the steepest allowed slope permits (then this one is on an object: a trunk's foot, a rock's face).
    seed = np.zeros(ncell, dtype=np.bool_)
    for j in range(n_occ):
        c = int(occ[j])
        cx, cy = c % nx, c // nx
        li = low[c]
        lx, ly, lz = xyz[li, 0], xyz[li, 1], xyz[li, 2]
        ok = True
        for dy in range(-cone_cells, cone_cells + 1):
            yy = cy + dy
            if yy < 0 or yy >= nx:
                continue
            for dx in range(-cone_cells, cone_cells + 1):
                xx = cx + dx
                if xx < 0 or xx >= nx or (dx == 0 and dy == 0):
                    continue
                m = yy * nx + xx
                lj = low[m]
                if lj < 0:
                    continue
                d = math.hypot(lx - xyz[lj, 0], ly - xyz[lj, 1])
                if zmin[m] + rise_per_m * d + seed_tol_m < lz:
                    ok = False
                    break
            if not ok:
                break
        seed[c] = ok

    rlow = np.zeros(ncell)  # horizontal range of each cell's lowest point
    for j in range(n_occ):
        c = int(occ[j])
        rlow[c] = math.hypot(xyz[low[c], 0], xyz[low[c], 1])

    # 2. leave-out test: a seed standing above the plane of the seeds nearer and farther than it (not those at
    # its own range, which may be the same object's face) is an object seen without the ground at its foot: a
    # low rock hit by one ring while the ground between two rings is unseen.
    demote = np.zeros(ncell, dtype=np.bool_)
    for j in range(n_occ):
        c = int(occ[j])
        if not seed[c]:
            continue
        cx, cy = c % nx, c // nx
        xc = -half_extent_m + (cx + 0.5) * cell_m
        yc = -half_extent_m + (cy + 0.5) * cell_m
        li = low[c]
        rc = math.hypot(xyz[li, 0], xyz[li, 1])
        a, b, gc, used, near, far = _fit_plane(xyz, low, rlow, seed, nx, c, c, xc, yc, np.int64(4), fit_cells,
                                               ridge_m2, rise_per_m, rc, band_m, np.bool_(True), np.int64(2))
        if near >= 2 and far >= 2 and xyz[li, 2] - (a + b * (xyz[li, 0] - xc) + gc * (xyz[li, 1] - yc)) > plane_tol_m:
            demote[c] = True
    for j in range(n_occ):
        c = int(occ[j])
        if demote[c]:
            seed[c] = False

    # 3. a plane per occupied cell through the seeds about it (its own included)
    pa = np.zeros(ncell)
    pb = np.zeros(ncell)
    pc = np.zeros(ncell)
    for j in range(n_occ):
        c = int(occ[j])
        cx, cy = c % nx, c // nx
        xc = -half_extent_m + (cx + 0.5) * cell_m
        yc = -half_extent_m + (cy + 0.5) * cell_m
        li = low[c]
        rc = math.hypot(xyz[li, 0], xyz[li, 1])
        # (typed arguments, not literals: numba would compile _fit_plane once per literal)
        a, b, gc, used, near, far = _fit_plane(xyz, low, rlow, seed, nx, c, np.int64(-1), xc, yc, np.int64(3),
                                               fit_cells, ridge_m2, rise_per_m, rc, band_m, np.bool_(False),
                                               np.int64(1))
        if used == 0:  # no seed within reach: the cell's own lowest point, flat
            a, b, gc = zmin[c], 0.0, 0.0
        pa[c] = a
        pb[c] = b
        pc[c] = gc

    ground = np.empty(n)
    for i in range(n):
        c = cell_of[i]
        cx, cy = c % nx, c // nx
        xc = -half_extent_m + (cx + 0.5) * cell_m
        yc = -half_extent_m + (cy + 0.5) * cell_m
        ground[i] = pa[c] + pb[c] * (xyz[i, 0] - xc) + pc[c] * (xyz[i, 1] - yc)
    return ground


def ground_height(
    xyz_m: npt.NDArray[np.float64],
    *,
    cell_m: float = 0.5,
    half_extent_m: float = 30.0,
    max_slope_rad: float = math.radians(30.0),
    seed_tol_m: float = 0.05,
    cone_cells: int = 2,
    fit_cells: int = 6,
    plane_tol_m: float = 0.1,
    band_m: float = 0.75,
    ridge_m2: float = 0.01,
) -> npt.NDArray[np.float64]:
    """Local ground height (metres, levelled frame) under each of the (N, 3) points.

    Cells of `cell_m` cover the square of half side `half_extent_m` about the sensor (points outside are
    binned into the border cells). `max_slope_rad` is the steepest terrain expected (the seed cone, with slack
    `seed_tol_m`, over `cone_cells` cells about each cell; and the plane's cap); planes are fitted to the seeds
    within at most `fit_cells` cells; a seed more than `plane_tol_m` above the plane of the seeds more than `band_m`
    nearer or farther than it is dropped.
    """
    pts = np.ascontiguousarray(xyz_m, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"xyz_m must be (N, 3), got {pts.shape}")
    if pts.shape[0] == 0:
        return np.zeros(0)
    rise = math.tan(max_slope_rad)
    return _ground_kernel(pts, float(cell_m), float(half_extent_m), rise, float(seed_tol_m), int(cone_cells),
                          int(fit_cells), float(plane_tol_m), float(band_m), float(ridge_m2))


def remove_ground(
    xyz_m: npt.NDArray[np.float64], *, threshold_m: float = 0.15, **ground: Any
) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.float64]]:
    """(non-ground mask, ground height per point): a point is non-ground when it lies more than `threshold_m`
    above the local ground plane; `ground` are `ground_height`'s keyword parameters."""
    g = ground_height(xyz_m, **ground)
    pts = np.asarray(xyz_m)
    return (pts[:, 2] - g > threshold_m) if len(g) else np.zeros(0, dtype=bool), g


def warm_up() -> None:
    """Compile (or load from numba's cache) the ground kernel on a tiny cloud."""
    pts = np.array([[1.0, 0.0, -1.0], [1.2, 0.3, -1.0], [1.6, 0.1, -0.9], [1.4, 0.2, 0.5]])
    remove_ground(pts, half_extent_m=4.0)
