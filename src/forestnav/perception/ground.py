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

Speed (~0.6 ms for a VLP-16 scan of ~14k points, benchmarks/perception.py): the occupied cells are listed in
row-major order, so a window's cells in one grid row are one run of the list; the side tests of steps 2 and 3
count every ring of a window in one vectorised pass (and skip windows whose block bounds show no seed on either
side), and the plane sums of step 3 are differences of running sums over the list, one per window row.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np
import numpy.typing as npt

LANE_BITS = 8  # per-ring seed counts packed into one int64, 8 bits a ring: rings 0..7 (a ring holds <= 56 cells)
MAX_LANE_RING = 64 // LANE_BITS - 1
BLOCK = 4  # side (cells) of the blocks whose least and greatest seed range bound a window's from outside


@numba.njit(cache=True, nogil=True, inline="always")
def _cell_index(v: float, cell_m: float, inv_cell: float, nx: int) -> int:
    """floor(v / cell_m) clamped to 0..nx-1, equal to Python's `v // cell_m` (which floors the exact quotient);
    `inv_cell` is 1 / cell_m when that is a power of two (the product is then the exact quotient), else 0."""
    t = v * inv_cell if inv_cell > 0.0 else v / cell_m
    q = math.floor(t)
    if q == t:  # the rounded quotient landed on an integer: the exact one may lie just below it
        q = int(v // cell_m)
    return min(max(q, 0), nx - 1)


@numba.njit(cache=True, nogil=True)
def _plane(s1: float, sx: float, sy: float, sz: float, sxx: float, sxy: float, syy: float, sxz: float, syz: float,
           ridge_m2: float, max_grad: float) -> tuple[float, float, float]:
    """Plane z = a + b x + c y from the seeds' moments (s1 > 0) in a frame about the cell centre: centred normal
    equations, the slopes from the seeds' spread with a small ridge (collinear seeds, one ring's arc, would tilt the
    plane across the ring), a slope steeper than `max_grad` capped, then the offset through their mean."""
    mx, my, mz = sx / s1, sy / s1, sz / s1
    cxx = sxx - s1 * mx * mx + ridge_m2 * s1
    cyy = syy - s1 * my * my + ridge_m2 * s1
    cxy = sxy - s1 * mx * my
    cxz = sxz - s1 * mx * mz
    cyz = syz - s1 * my * mz
    det = cxx * cyy - cxy * cxy
    gb = (cyy * cxz - cxy * cyz) / det
    gc = (cxx * cyz - cxy * cxz) / det
    if gb * gb + gc * gc > 0.999 * max_grad * max_grad:  # (hypot only near the cap: most planes are far below)
        g = math.hypot(gb, gc)
        if g > max_grad:
            gb *= max_grad / g
            gc *= max_grad / g
    return mz - gb * mx - gc * my, gb, gc


@numba.njit(cache=True, nogil=True)
def _side_rings(dense: npt.NDArray[np.float64], width: int, lanes: npt.NDArray[np.int64],
                block_lo: npt.NDArray[np.float64], block_hi: npt.NDArray[np.float64], bw: int,
                rs: npt.NDArray[np.float64], ocx: npt.NDArray[np.int32], rank: npt.NDArray[np.int32], nx: int,
                cx: int, cy: int, reach: int, rc: float, band_m: float) -> tuple[int, int, int]:
    """About cell (cx, cy), with the seeds' ranges `rs` (NaN: not a seed), the smallest square ring (Chebyshev
    radius in cells, up to `reach`) holding a seed nearer than rc - band_m, the smallest holding one farther than
    rc + band_m, and the smallest r >= 1 whose square of radius r holds two of each; reach + 1: none.

    Nothing is counted when the least and greatest seed range about the cell's BLOCK x BLOCK block (`block_lo`,
    `block_hi`, rows of `bw`, over every window of its cells) show no seed nearer nor farther: most cells at long
    range, one LiDAR ring within reach. With reach <= MAX_LANE_RING one pass over the padded dense grid of the
    ranges (`dense`, rows of `width`) counts the seeds of every ring at once in 8-bit lanes (`lanes[a, t]`: the
    lane of column t of the window row a rows from the centre); the loop over a row's cells vectorises. Beyond,
    the occupied cells of the window (runs of the row-major occupied list, `rank`) are walked one by one."""
    big = reach + 1
    blk = (cy // BLOCK) * bw + cx // BLOCK  # (the blocks tile the padded grid: the window starts at cx, cy)
    if not block_lo[blk] - rc < -band_m and not block_hi[blk] - rc > band_m:
        return big, big, big
    if reach <= MAX_LANE_RING:
        na = 0
        fa = 0
        w = 2 * reach + 1
        for dy in range(-reach, reach + 1):
            base = (cy + reach + dy) * width + cx
            row = dense[base:base + w]  # a view: indices from 0 let the loop vectorise
            lane = lanes[abs(dy)]
            for t in range(w):
                dr = row[t] - rc
                na += lane[t] & -np.int64(dr < -band_m)
                fa += lane[t] & -np.int64(dr > band_m)
        n1 = f1 = both = big
        nc = fc = 0
        for r in range(reach + 1):
            nc += (na >> (LANE_BITS * r)) & 255
            fc += (fa >> (LANE_BITS * r)) & 255
            if nc >= 1 and n1 == big:
                n1 = r
            if fc >= 1 and f1 == big:
                f1 = r
            if r >= 1 and nc >= 2 and fc >= 2:
                both = r
                break
        return n1, f1, both
    n1 = n2 = f1 = f2 = big  # the two smallest rings holding a nearer, a farther seed
    x0 = max(cx - reach, 0)
    x1 = min(cx + reach, nx - 1)
    for yy in range(max(cy - reach, 0), min(cy + reach, nx - 1) + 1):
        ady = abs(yy - cy)
        for m in range(rank[yy * nx + x0], rank[yy * nx + x1 + 1]):
            dr = rs[m] - rc
            ring = max(abs(ocx[m] - cx), ady)
            rn = ring if dr < -band_m else big
            rf = ring if dr > band_m else big
            n2 = min(n2, max(n1, rn))
            n1 = min(n1, rn)
            f2 = min(f2, max(f1, rf))
            f1 = min(f1, rf)
    return n1, f1, max(n2, f2, 1)


@numba.njit(cache=True, nogil=True)
def _window_sums(cum: npt.NDArray[np.float64], rank: npt.NDArray[np.int32], nx: int, cx: int, cy: int,
                 rad: int) -> tuple[float, float, float, float, float, float, float, float, float]:
    """The 9 seed moments (1, x, y, z, xx, xy, yy, xz, yz) summed over the square of radius `rad` about (cx, cy):
    one difference of the running sums `cum` (over the row-major occupied cells) per row of the square (in nine
    scalars: an array would make each row wait on the last one's stores)."""
    s0 = s1 = s2 = s3 = s4 = s5 = s6 = s7 = s8 = 0.0
    x0 = max(cx - rad, 0)
    x1 = min(cx + rad, nx - 1)
    for yy in range(max(cy - rad, 0), min(cy + rad, nx - 1) + 1):
        e0 = rank[yy * nx + x0]
        e1 = rank[yy * nx + x1 + 1]
        s0 += cum[e1, 0] - cum[e0, 0]
        s1 += cum[e1, 1] - cum[e0, 1]
        s2 += cum[e1, 2] - cum[e0, 2]
        s3 += cum[e1, 3] - cum[e0, 3]
        s4 += cum[e1, 4] - cum[e0, 4]
        s5 += cum[e1, 5] - cum[e0, 5]
        s6 += cum[e1, 6] - cum[e0, 6]
        s7 += cum[e1, 7] - cum[e0, 7]
        s8 += cum[e1, 8] - cum[e0, 8]
    return s0, s1, s2, s3, s4, s5, s6, s7, s8


Planes = tuple[npt.NDArray[np.int32], npt.NDArray[np.int32], npt.NDArray[np.float64], npt.NDArray[np.float64],
               npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]


@numba.njit(cache=True, nogil=True)
def _ground_planes(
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
) -> Planes:
    """The ground plane of every occupied cell (see the module docstring for the method): (cell of each point,
    rank, a, b, c, cell centre x, y), the plane of the cell of point i being z = a + b (x - xc) + c (y - yc) at
    index rank[cell[i]] of the last five.

    The occupied cells are listed in row-major order, so the cells of one grid row within a window are a run of
    that list (`rank[c]`: how many occupied cells come before cell c); the side tests count over a dense padded
    grid of the seeds' ranges, and the planes of step 3 sum running moments row by row."""
    n = xyz.shape[0]
    nx = int(-(-2.0 * half_extent_m // cell_m))  # ceil
    ncell = nx * nx
    inv = 1.0 / cell_m
    frac, _ = math.frexp(cell_m)
    inv_cell = inv if frac == 0.5 else 0.0  # a power of two: multiplying by 1 / cell_m divides exactly
    cell_of = np.empty(n, dtype=np.int32)
    zmin = np.full(ncell, np.inf)
    for i in range(n):
        c = (_cell_index(xyz[i, 1] + half_extent_m, cell_m, inv_cell, nx) * nx
             + _cell_index(xyz[i, 0] + half_extent_m, cell_m, inv_cell, nx))
        cell_of[i] = c
        z = xyz[i, 2]
        zo = zmin[c]
        zmin[c] = z if z < zo else zo  # (no index here: a second pass finds it without mispredicted branches)
    low = np.full(ncell, -1, dtype=np.int32)  # each cell's lowest point: the first with the least z
    for i in range(n):
        c = cell_of[i]
        if xyz[i, 2] == zmin[c] and low[c] < 0:
            low[c] = i
    rank = np.empty(ncell + 1, dtype=np.int32)
    k = 0
    for c in range(ncell):
        rank[c] = k
        k += low[c] >= 0
    rank[ncell] = k
    n_occ = k
    lx = np.empty(n_occ)  # the occupied cells' lowest points, their horizontal ranges, cells and cell centres
    ly = np.empty(n_occ)
    lz = np.empty(n_occ)
    rr = np.empty(n_occ)
    ocx = np.empty(n_occ, dtype=np.int32)
    ocy = np.empty(n_occ, dtype=np.int32)
    xcen = np.empty(n_occ)
    ycen = np.empty(n_occ)
    k = 0
    for c in range(ncell):
        li = low[c]
        if li >= 0:
            lx[k] = xyz[li, 0]
            ly[k] = xyz[li, 1]
            lz[k] = zmin[c]
            rr[k] = math.hypot(xyz[li, 0], xyz[li, 1])
            ocx[k] = c % nx
            ocy[k] = c // nx
            xcen[k] = -half_extent_m + (ocx[k] + 0.5) * cell_m
            ycen[k] = -half_extent_m + (ocy[k] + 0.5) * cell_m
            k += 1

    # 1. slope cone: a cell's lowest point is a ground seed unless a nearby cell's lowest point lies lower than
    # the steepest allowed slope permits (then this one is on an object: a trunk's foot, a rock's face).
    rs = np.empty(n_occ)  # the seeds' ranges; NaN for the other cells (never nearer, never farther)
    for j in range(n_occ):
        cx, cy = ocx[j], ocy[j]
        zj = lz[j]
        ok = True
        x0 = max(cx - cone_cells, 0)
        x1 = min(cx + cone_cells, nx - 1)
        for yy in range(max(cy - cone_cells, 0), min(cy + cone_cells, nx - 1) + 1):
            for m in range(rank[yy * nx + x0], rank[yy * nx + x1 + 1]):
                zm = lz[m]
                if m == j or zm + seed_tol_m >= zj:  # rise * d >= 0: this one cannot lie low enough
                    continue
                d = math.hypot(lx[j] - lx[m], ly[j] - ly[m])
                if zm + rise_per_m * d + seed_tol_m < zj:
                    ok = False
                    break
            if not ok:
                break
        rs[j] = rr[j] if ok else np.nan

    reach = fit_cells
    width = nx + 2 * reach
    dense = np.full(width * width, np.nan)  # the seeds' ranges on the grid padded by `reach` on every side
    for j in range(n_occ):
        dense[(ocy[j] + reach) * width + ocx[j] + reach] = rs[j]
    # least and greatest seed range per BLOCK x BLOCK block of the padded grid, then over the blocks that the
    # windows of a block's cells reach (padded columns 4 bx .. 4 bx + 3 + 2 reach, likewise rows)
    bw = width // BLOCK + 1
    span = (BLOCK - 1 + 2 * reach) // BLOCK + 1
    own_lo = np.full(bw * bw, np.inf)
    own_hi = np.full(bw * bw, -np.inf)
    for j in range(n_occ):
        if not math.isnan(rs[j]):
            blk = ((ocy[j] + reach) // BLOCK) * bw + (ocx[j] + reach) // BLOCK
            own_lo[blk] = min(own_lo[blk], rs[j])
            own_hi[blk] = max(own_hi[blk], rs[j])
    row_lo = np.full(bw * bw, np.inf)
    row_hi = np.full(bw * bw, -np.inf)
    for by in range(bw):
        for bx in range(bw):
            for q in range(bx, min(bx + span, bw)):
                row_lo[by * bw + bx] = min(row_lo[by * bw + bx], own_lo[by * bw + q])
                row_hi[by * bw + bx] = max(row_hi[by * bw + bx], own_hi[by * bw + q])
    block_lo = np.full(bw * bw, np.inf)
    block_hi = np.full(bw * bw, -np.inf)
    for by in range(bw):
        for bx in range(bw):
            for q in range(by, min(by + span, bw)):
                block_lo[by * bw + bx] = min(block_lo[by * bw + bx], row_lo[q * bw + bx])
                block_hi[by * bw + bx] = max(block_hi[by * bw + bx], row_hi[q * bw + bx])
    lanes = np.zeros((reach + 1, 2 * reach + 1), dtype=np.int64)
    if reach <= MAX_LANE_RING:
        for ay in range(reach + 1):
            for t in range(2 * reach + 1):
                lanes[ay, t] = np.int64(1) << (LANE_BITS * max(abs(t - reach), ay))

    # 2. leave-out test: a seed standing above the plane of the seeds nearer and farther than it (not those at
    # its own range, which may be the same object's face) is an object seen without the ground at its foot: a
    # low rock hit by one ring while the ground between two rings is unseen. The plane is fitted to the smallest
    # square (radius >= 1) holding two seeds nearer and two farther; none within reach: the seed stays. The
    # rings found here serve step 3 too, unless a seed within reach is dropped.
    near_ring = np.empty(n_occ, dtype=np.int32)
    far_ring = np.empty(n_occ, dtype=np.int32)
    dropped = np.zeros(n_occ, dtype=np.bool_)
    n_dropped = 0
    for j in range(n_occ):
        cx, cy = ocx[j], ocy[j]
        rc = rr[j]
        n1, f1, rad = _side_rings(dense, width, lanes, block_lo, block_hi, bw, rs, ocx, rank, nx, cx, cy, reach, rc,
                                   band_m)
        near_ring[j] = n1
        far_ring[j] = f1
        if rad > reach or math.isnan(rs[j]):
            continue
        xc, yc = xcen[j], ycen[j]
        s1 = sx = sy = sz = sxx = sxy = syy = sxz = syz = 0.0
        x0 = max(cx - rad, 0)
        x1 = min(cx + rad, nx - 1)
        for yy in range(max(cy - rad, 0), min(cy + rad, nx - 1) + 1):
            for m in range(rank[yy * nx + x0], rank[yy * nx + x1 + 1]):
                dr = rs[m] - rc
                wt = 1.0 if (dr < -band_m or dr > band_m) else 0.0  # nearer or farther seeds only
                px = lx[m] - xc
                py = ly[m] - yc
                pz = lz[m]
                wx = wt * px
                wy = wt * py
                s1 += wt
                sx += wx
                sy += wy
                sz += wt * pz
                sxx += wx * px
                sxy += wx * py
                syy += wy * py
                sxz += wx * pz
                syz += wy * pz
        a, b, gc = _plane(s1, sx, sy, sz, sxx, sxy, syy, sxz, syz, ridge_m2, rise_per_m)
        if lz[j] - (a + b * (lx[j] - xc) + gc * (ly[j] - yc)) > plane_tol_m:
            dropped[j] = True
            n_dropped += 1
    stale = np.zeros(n_occ, dtype=np.bool_)  # cells with a dropped seed within reach: their rings are redone
    if n_dropped:
        for j in range(n_occ):
            if dropped[j]:
                rs[j] = np.nan
                dense[(ocy[j] + reach) * width + ocx[j] + reach] = np.nan
                x0 = max(ocx[j] - reach, 0)
                x1 = min(ocx[j] + reach, nx - 1)
                for yy in range(max(ocy[j] - reach, 0), min(ocy[j] + reach, nx - 1) + 1):
                    for m in range(rank[yy * nx + x0], rank[yy * nx + x1 + 1]):
                        stale[m] = True

    # 3. a plane per occupied cell through the seeds of the smallest square (radius >= 1) holding 3 seeds, one
    # nearer and one farther; else the whole reach. The seeds' moments are running sums over the occupied list
    # (in the levelled sensor frame), so a square's sums take one difference per row.
    cum = np.empty((n_occ + 1, 9))
    for q in range(9):
        cum[0, q] = 0.0
    for m in range(n_occ):
        wt = 0.0 if math.isnan(rs[m]) else 1.0
        x, y, z = lx[m], ly[m], lz[m]
        wx, wy = wt * x, wt * y
        cum[m + 1, 0] = cum[m, 0] + wt
        cum[m + 1, 1] = cum[m, 1] + wx
        cum[m + 1, 2] = cum[m, 2] + wy
        cum[m + 1, 3] = cum[m, 3] + wt * z
        cum[m + 1, 4] = cum[m, 4] + wx * x
        cum[m + 1, 5] = cum[m, 5] + wx * y
        cum[m + 1, 6] = cum[m, 6] + wy * y
        cum[m + 1, 7] = cum[m, 7] + wx * z
        cum[m + 1, 8] = cum[m, 8] + wy * z
    pa = np.empty(n_occ)
    pb = np.empty(n_occ)
    pc = np.empty(n_occ)
    for j in range(n_occ):
        cx, cy = ocx[j], ocy[j]
        if stale[j]:
            rn, rf, _ = _side_rings(dense, width, lanes, block_lo, block_hi, bw, rs, ocx, rank, nx, cx, cy, reach,
                                       rr[j], band_m)
        else:
            rn, rf = near_ring[j], far_ring[j]
        rad = min(max(rn, rf, 1), reach)
        while True:  # the square must hold 3 seeds too
            w0, w1, w2, w3, w4, w5, w6, w7, w8 = _window_sums(cum, rank, nx, cx, cy, rad)
            if w0 >= 3.0 or rad == reach:
                break
            rad += 1
        if w0 == 0.0:  # no seed within reach: the cell's own lowest point, flat
            pa[j], pb[j], pc[j] = lz[j], 0.0, 0.0
            continue
        xc, yc = xcen[j], ycen[j]
        # moments about the cell centre
        a, b, gc = _plane(w0, w1 - w0 * xc, w2 - w0 * yc, w3, w4 - 2.0 * xc * w1 + w0 * xc * xc,
                          w5 - xc * w2 - yc * w1 + w0 * xc * yc, w6 - 2.0 * yc * w2 + w0 * yc * yc,
                          w7 - xc * w3, w8 - yc * w3, ridge_m2, rise_per_m)
        pa[j], pb[j], pc[j] = a, b, gc

    return cell_of, rank, pa, pb, pc, xcen, ycen


@numba.njit(cache=True, nogil=True)
def _ground_kernel(xyz: npt.NDArray[np.float64], cell_m: float, half_extent_m: float, rise_per_m: float,
                   seed_tol_m: float, cone_cells: int, fit_cells: int, plane_tol_m: float, band_m: float,
                   ridge_m2: float, threshold_m: float, max_height_m: float
                   ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64], int]:
    """(ground height under every point; the points more than threshold_m and at most max_height_m above it, in
    input order, and the ground under each; how many points are ground: at most threshold_m above it). One
    kernel for `ground_height` (threshold_m = inf) and `split_obstacles`: the planes compile once."""
    cell_of, rank, pa, pb, pc, xcen, ycen = _ground_planes(xyz, cell_m, half_extent_m, rise_per_m, seed_tol_m,
                                                           cone_cells, fit_cells, plane_tol_m, band_m, ridge_m2)
    n = xyz.shape[0]
    g = np.empty(n)
    m = 0
    n_ground = 0
    for i in range(n):
        j = rank[cell_of[i]]
        g[i] = pa[j] + pb[j] * (xyz[i, 0] - xcen[j]) + pc[j] * (xyz[i, 1] - ycen[j])
        above = xyz[i, 2] - g[i]
        if not above > threshold_m:
            n_ground += 1
        elif above <= max_height_m:
            m += 1
    out = np.empty((m, 3))  # (sized exactly: a scan's obstacle points are a few in ten)
    out_g = np.empty(m)
    if m:
        k = 0
        for i in range(n):
            above = xyz[i, 2] - g[i]
            if above > threshold_m and above <= max_height_m:
                out[k, 0] = xyz[i, 0]
                out[k, 1] = xyz[i, 1]
                out[k, 2] = xyz[i, 2]
                out_g[k] = g[i]
                k += 1
    return g, out, out_g, n_ground


def ground_height(xyz_m: npt.NDArray[np.float64], **ground: Any) -> npt.NDArray[np.float64]:
    """Local ground height (metres, levelled frame) under each of the (N, 3) points.

    Cells of `cell_m` cover the square of half side `half_extent_m` about the sensor (points outside are
    binned into the border cells). `max_slope_rad` is the steepest terrain expected (the seed cone, with slack
    `seed_tol_m`, over `cone_cells` cells about each cell; and the plane's cap); planes are fitted to the seeds
    within at most `fit_cells` cells; a seed more than `plane_tol_m` above the plane of the seeds more than `band_m`
    nearer or farther than it is dropped.
    """
    args = _kernel_args(**ground)  # an unknown parameter is refused on an empty cloud too
    pts = np.ascontiguousarray(xyz_m, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"xyz_m must be (N, 3), got {pts.shape}")
    if pts.shape[0] == 0:
        return np.zeros(0)
    return _ground_kernel(pts, *args, math.inf, math.inf)[0]


def _kernel_args(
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
) -> tuple[float, float, float, float, int, int, float, float, float]:
    """The ground parameters (`ground_height`'s docstring; these defaults) as the kernel takes them."""
    return (float(cell_m), float(half_extent_m), math.tan(max_slope_rad), float(seed_tol_m), int(cone_cells),
            int(fit_cells), float(plane_tol_m), float(band_m), float(ridge_m2))


def remove_ground(
    xyz_m: npt.NDArray[np.float64], *, threshold_m: float = 0.15, **ground: Any
) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.float64]]:
    """(non-ground mask, ground height per point): a point is non-ground when it lies more than `threshold_m`
    above the local ground plane; `ground` are `ground_height`'s keyword parameters."""
    g = ground_height(xyz_m, **ground)
    pts = np.asarray(xyz_m)
    return (pts[:, 2] - g > threshold_m) if len(g) else np.zeros(0, dtype=bool), g


def split_obstacles(
    xyz_m: npt.NDArray[np.float64], *, threshold_m: float = 0.15, max_height_m: float = math.inf, **ground: Any
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], int]:
    """(obstacle points (K, 3), the ground height under each (K,), number of ground points) of (N, 3) points in
    one call: an obstacle point lies more than `threshold_m` and at most `max_height_m` above the local ground
    (`ground_height`'s parameters), a ground point at most `threshold_m` above it; points higher than
    `max_height_m` are neither (canopy). The same as `remove_ground` and masking, without the intermediate arrays.
    """
    args = _kernel_args(**ground)
    pts = np.ascontiguousarray(xyz_m, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"xyz_m must be (N, 3), got {pts.shape}")
    if pts.shape[0] == 0:
        return np.zeros((0, 3)), np.zeros(0), 0
    _, obs, g, n_ground = _ground_kernel(pts, *args, float(threshold_m), float(max_height_m))
    return obs, g, int(n_ground)


def warm_up() -> None:
    """Compile (or load from numba's cache) the ground kernel on a tiny cloud."""
    pts = np.array([[1.0, 0.0, -1.0], [1.2, 0.3, -1.0], [1.6, 0.1, -0.9], [1.4, 0.2, 0.5]])
    remove_ground(pts, half_extent_m=4.0)
    split_obstacles(pts, half_extent_m=4.0, max_height_m=3.0)
