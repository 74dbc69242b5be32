"""Ground removal on flat ground and slopes: obstacle points kept, ground points dropped, heights recovered.

The scans come from `vlp16_scan`, a small ray caster (a plane and vertical cylinders and boxes, VLP-16 beam
pattern, range noise) that the other perception tests share.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pytest

from forestnav.perception.ground import ground_height, remove_ground, split_obstacles

VLP16_ELEVATIONS_RAD = np.radians(np.arange(-15.0, 16.0, 2.0))
VLP16_AZIMUTHS_RAD = np.radians(np.arange(1800) * 0.2)


@dataclass(frozen=True)
class Cyl:
    """A vertical cylinder standing on the ground (tree trunk radius, person ~0.25 m)."""

    x_m: float
    y_m: float
    radius_m: float
    height_m: float


@dataclass(frozen=True)
class Prism:
    """A vertical box standing on the ground."""

    x_m: float
    y_m: float
    length_m: float
    width_m: float
    yaw_rad: float
    height_m: float


def vlp16_scan(
    rng: np.random.Generator,
    objects: list[Cyl | Prism],
    *,
    sensor_height_m: float = 1.5,
    slope_rad: float = 0.0,
    slope_dir_rad: float = 0.0,
    noise_m: float = 0.015,
    max_range_m: float = 60.0,
) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.uint8], npt.NDArray[np.int64]]:
    """(xyz (N, 3) float32 in the levelled sensor frame, ring (N,), truth: -1 ground, k object k).

    The ground is the plane through the point `sensor_height_m` below the sensor, rising at `slope_rad`
    towards the heading `slope_dir_rad`; objects stand on it (their base at the ground under their centre)."""
    el, az = np.meshgrid(VLP16_ELEVATIONS_RAD, VLP16_AZIMUTHS_RAD, indexing="ij")
    ring = np.repeat(np.arange(16, dtype=np.uint8), az.shape[1])
    d = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1).reshape(-1, 3)
    gx, gy = math.tan(slope_rad) * math.cos(slope_dir_rad), math.tan(slope_rad) * math.sin(slope_dir_rad)
    z0 = -sensor_height_m

    def gz(x: npt.NDArray[np.float64] | float, y: npt.NDArray[np.float64] | float) -> npt.NDArray[np.float64]:
        return np.asarray(z0 + gx * np.asarray(x) + gy * np.asarray(y))

    best = np.full(d.shape[0], np.inf)
    label = np.full(d.shape[0], -3, dtype=np.int64)
    den = d[:, 2] - gx * d[:, 0] - gy * d[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        tg = z0 / den
    ok = (tg > 0) & np.isfinite(tg)
    best[ok] = tg[ok]
    label[ok] = -1
    a = d[:, 0] ** 2 + d[:, 1] ** 2
    for k, ob in enumerate(objects):
        base = float(gz(ob.x_m, ob.y_m))
        if isinstance(ob, Cyl):
            b = -2.0 * (d[:, 0] * ob.x_m + d[:, 1] * ob.y_m)
            c = ob.x_m**2 + ob.y_m**2 - ob.radius_m**2
            disc = b * b - 4.0 * a * c
            with np.errstate(invalid="ignore"):
                t = (-b - np.sqrt(disc)) / (2.0 * a)
            t[disc < 0] = np.inf
        else:
            cy_, sy_ = math.cos(ob.yaw_rad), math.sin(ob.yaw_rad)
            ox, oy = -ob.x_m, -ob.y_m  # ray origin (sensor) in the box frame
            lx, ly = cy_ * ox + sy_ * oy, -sy_ * ox + cy_ * oy
            ux = cy_ * d[:, 0] + sy_ * d[:, 1]
            uy = -sy_ * d[:, 0] + cy_ * d[:, 1]
            with np.errstate(divide="ignore", invalid="ignore"):
                t1x, t2x = (-0.5 * ob.length_m - lx) / ux, (0.5 * ob.length_m - lx) / ux
                t1y, t2y = (-0.5 * ob.width_m - ly) / uy, (0.5 * ob.width_m - ly) / uy
            tmin = np.maximum(np.minimum(t1x, t2x), np.minimum(t1y, t2y))
            tmax = np.minimum(np.maximum(t1x, t2x), np.maximum(t1y, t2y))
            t = np.where((tmin <= tmax) & (tmin > 0), tmin, np.inf)
        t = np.where(np.isfinite(t), t, 1e9)  # no crossing: far beyond any range
        z = t * d[:, 2]
        hit = (t < best) & (z >= gz(t * d[:, 0], t * d[:, 1])) & (z <= base + ob.height_m)
        best[hit] = t[hit]
        label[hit] = k
    keep = np.isfinite(best) & (best < max_range_m)
    rng_m = best[keep] + rng.normal(0.0, noise_m, int(keep.sum()))
    xyz = (d[keep] * rng_m[:, None]).astype(np.float32)
    return xyz, ring[keep], label[keep]


def _crop(xyz: npt.NDArray[np.float32], truth: npt.NDArray[np.int64], max_range_m: float = 30.0):  # type: ignore[no-untyped-def]
    r = np.hypot(xyz[:, 0], xyz[:, 1])
    keep = (r <= max_range_m) & (r >= 0.5)
    return xyz[keep].astype(np.float64), truth[keep]


def test_flat_ground_is_removed_and_its_height_recovered() -> None:
    rng = np.random.default_rng(1)
    xyz, _, truth = vlp16_scan(rng, [], sensor_height_m=1.5)
    pts, truth = _crop(xyz, truth)
    mask, g = remove_ground(pts)
    assert np.all(truth == -1)
    assert mask.mean() < 0.001  # fewer than 1 in 1000 ground points called obstacle
    assert np.abs(g + 1.5).max() < 0.05


@pytest.mark.parametrize("slope_deg", [0.0, 10.0, 20.0, 25.0])
def test_trunks_people_and_prisms_survive_on_slopes(slope_deg: float) -> None:
    rng = np.random.default_rng(int(slope_deg) + 7)
    objects: list[Cyl | Prism] = [
        Cyl(6.0, 2.0, 0.3, 8.0),
        Cyl(15.0, -1.0, 0.3, 8.0),  # rings ~0.52 m apart at this range
        Cyl(-8.0, 5.0, 0.15, 8.0),
        Cyl(4.0, -4.0, 0.25, 1.75),  # a person
        Cyl(-10.0, -6.0, 0.25, 1.75),
        Prism(8.0, -7.0, 1.0, 0.6, 0.4, 0.4),  # a low rock / log, 0.4 m tall
        Prism(-5.0, -9.0, 2.0, 1.0, -0.7, 1.5),
    ]
    checked = 0
    seen = 0
    for direction in (0.0, 2.2, 4.2):
        xyz, _, truth = vlp16_scan(rng, objects, slope_rad=math.radians(slope_deg), slope_dir_rad=direction)
        pts, tr = _crop(xyz, truth)
        mask, g = remove_ground(pts)
        ground = tr == -1
        # ground points wrongly kept: a few along trunk feet at most
        assert mask[ground].mean() < 0.003, (slope_deg, direction, mask[ground].mean())
        for k, ob in enumerate(objects):
            sel = tr == k
            base = -1.5 + math.tan(math.radians(slope_deg)) * (
                math.cos(direction) * ob.x_m + math.sin(direction) * ob.y_m)
            # skipped when no return is 0.3 m above its base (below the lowest beam near by, or uphill where the top
            # beam meets a trunk at its foot) or the ground about it is out of sight: downhill (its base 1 m or more
            # below the machine's), where the lower beams pass over the falling ground and its lowest return is
            # taken for the ground; a known limit of a single scan (the object is still kept above that return)
            ground_near = ground & (np.hypot(pts[:, 0] - ob.x_m, pts[:, 1] - ob.y_m) < 3.0)
            if (sel & (pts[:, 2] > base + 0.3)).sum() < 3 or ground_near.sum() < 10 or base < -2.5:
                continue
            seen += 1
            kept = int(mask[sel].sum())
            assert kept >= 3, (slope_deg, direction, k, kept, int(sel.sum()))
            # points well above the object's foot are all kept (its foot: its base, or its lowest point when the
            # ground about it is out of sight, as downhill where the lower rings pass over the falling ground)
            high = sel & (pts[:, 2] > max(base, float(pts[sel, 2].min())) + 0.35)
            assert mask[high].all(), (slope_deg, direction, k)
        # the ground height under obstacle points follows the slope (used for box heights) where the ground about
        # them is in sight
        for k, ob in enumerate(objects):
            near_ground = ground & (np.hypot(pts[:, 0] - ob.x_m, pts[:, 1] - ob.y_m) < 1.5)
            sel = (tr == k) & mask
            if near_ground.sum() < 10 or sel.sum() < 3:
                continue
            checked += 1
            under = -1.5 + math.tan(math.radians(slope_deg)) * (
                math.cos(direction) * pts[sel, 0] + math.sin(direction) * pts[sel, 1])
            assert abs(float(np.median(g[sel] - under))) < 0.15, (slope_deg, direction, k)
    assert seen >= 6, seen  # of the 21 object views (18 on flat ground, 7 at 25 deg)
    assert checked >= 6, checked


def test_ground_height_of_a_tilted_plane_has_the_plane_slope() -> None:
    rng = np.random.default_rng(3)
    xy = rng.uniform(-20.0, 20.0, (5000, 2))
    z = -1.0 + 0.3 * xy[:, 0] - 0.2 * xy[:, 1] + rng.normal(0.0, 0.01, 5000)
    g = ground_height(np.column_stack([xy, z]))
    assert np.abs(g - (-1.0 + 0.3 * xy[:, 0] - 0.2 * xy[:, 1])).max() < 0.06


def test_empty_cloud_gives_empty_arrays_and_a_bad_shape_is_a_value_error() -> None:
    mask, g = remove_ground(np.zeros((0, 3)))
    assert mask.shape == (0,) and g.shape == (0,)
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        ground_height(np.zeros((4, 2)))


def _ground_by_windows(xyz: npt.NDArray[np.float64], *, cell_m: float = 0.5, half_extent_m: float = 30.0,
                       fit_cells: int = 6) -> npt.NDArray[np.float64]:
    """The first implementation (each window summed cell by cell, ring by ring; the other parameters at their
    defaults) in plain Python: the oracle of the kernel's running sums and packed ring counts."""
    rise, seed_tol, cone, plane_tol, band, ridge = math.tan(math.radians(30.0)), 0.05, 2, 0.1, 0.75, 0.01
    nx = math.ceil(2.0 * half_extent_m / cell_m)
    cx_of = np.clip(((xyz[:, 0] + half_extent_m) // cell_m).astype(int), 0, nx - 1)
    cy_of = np.clip(((xyz[:, 1] + half_extent_m) // cell_m).astype(int), 0, nx - 1)
    cells = cy_of * nx + cx_of
    low: dict[int, int] = {}
    for i, c in enumerate(cells.tolist()):
        if c not in low or xyz[i, 2] < xyz[low[c], 2]:
            low[c] = i
    pt = {c: xyz[i] for c, i in low.items()}
    rng_of = {c: math.hypot(p[0], p[1]) for c, p in pt.items()}

    def around(c: int, rad: int) -> list[int]:  # the occupied cells of the square's rim, ring `rad`
        cx, cy = c % nx, c // nx
        out = []
        for dy in range(-rad, rad + 1):
            for dx in range(-rad, rad + 1):
                if max(abs(dx), abs(dy)) == rad and 0 <= cx + dx < nx and 0 <= cy + dy < nx:
                    m = (cy + dy) * nx + cx + dx
                    if m in pt:
                        out.append(m)
        return out

    seed = {}
    for c, p in pt.items():
        seed[c] = all(not (pt[m][2] + rise * math.hypot(p[0] - pt[m][0], p[1] - pt[m][1]) + seed_tol < p[2])
                      for r in range(1, cone + 1) for m in around(c, r))

    def fit(c: int, seeds: dict[int, bool], leave_out: bool, need: int, side: int) -> tuple[float, float, float, int]:
        xc = -half_extent_m + (c % nx + 0.5) * cell_m
        yc = -half_extent_m + (c // nx + 0.5) * cell_m
        rc = rng_of[c]
        used: list[npt.NDArray[np.float64]] = []
        near = far = 0
        for rad in range(fit_cells + 1):
            for m in around(c, rad):
                if not seeds[m] or (leave_out and m == c):
                    continue
                dr = rng_of[m] - rc
                near += dr < -band
                far += dr > band
                if leave_out and -band <= dr <= band:
                    continue
                used.append(pt[m] - (xc, yc, 0.0))
            if rad >= 1 and len(used) >= need and near >= side and far >= side:
                break
        if not used:
            return math.nan, 0.0, 0.0, 0
        u = np.array(used)
        m_ = u.mean(axis=0)
        d = u - m_
        cxx, cyy = d[:, 0] @ d[:, 0] + ridge * len(u), d[:, 1] @ d[:, 1] + ridge * len(u)
        cxy, cxz, cyz = d[:, 0] @ d[:, 1], d[:, 0] @ d[:, 2], d[:, 1] @ d[:, 2]
        det = cxx * cyy - cxy * cxy
        gb, gc = (cyy * cxz - cxy * cyz) / det, (cxx * cyz - cxy * cxz) / det
        g = math.hypot(gb, gc)
        if g > rise:
            gb, gc = gb * rise / g, gc * rise / g
        ok = near >= side and far >= side
        return m_[2] - gb * m_[0] - gc * m_[1], gb, gc, int(ok)

    kept = dict(seed)
    for c in pt:
        if seed[c]:
            a, b, gc, ok = fit(c, seed, True, 4, 2)
            xc, yc = -half_extent_m + (c % nx + 0.5) * cell_m, -half_extent_m + (c // nx + 0.5) * cell_m
            if ok and pt[c][2] - (a + b * (pt[c][0] - xc) + gc * (pt[c][1] - yc)) > plane_tol:
                kept[c] = False
    planes = {}
    for c in pt:
        a, b, gc, _ = fit(c, kept, False, 3, 1)
        planes[c] = (pt[c][2], 0.0, 0.0) if math.isnan(a) else (a, b, gc)
    xc_of = -half_extent_m + (cx_of + 0.5) * cell_m
    yc_of = -half_extent_m + (cy_of + 0.5) * cell_m
    abc = np.array([planes[c] for c in cells.tolist()])
    return abc[:, 0] + abc[:, 1] * (xyz[:, 0] - xc_of) + abc[:, 2] * (xyz[:, 1] - yc_of)


@pytest.mark.parametrize(("slope_deg", "fit_cells"), [(0.0, 6), (20.0, 6), (10.0, 9)])
def test_ground_heights_match_the_window_by_window_oracle(slope_deg: float, fit_cells: int) -> None:
    rng = np.random.default_rng(int(slope_deg) + fit_cells)
    objects: list[Cyl | Prism] = [Cyl(5.0, 2.0, 0.3, 8.0), Cyl(9.0, -3.0, 0.25, 1.75), Cyl(-6.0, 4.0, 0.4, 8.0),
                                  Prism(7.0, 6.0, 1.0, 0.6, 0.4, 0.4), Prism(-4.0, -7.0, 2.0, 1.0, -0.7, 1.5)]
    xyz, _, truth = vlp16_scan(rng, objects, slope_rad=math.radians(slope_deg), slope_dir_rad=0.7)
    pts, _ = _crop(xyz, truth, max_range_m=12.0)
    expected = _ground_by_windows(pts, half_extent_m=12.0, fit_cells=fit_cells)  # (fit_cells > 7: the kernel walks)
    got = ground_height(pts, half_extent_m=12.0, fit_cells=fit_cells)
    assert np.abs(got - expected).max() < 1e-9
    assert np.array_equal(pts[:, 2] - got > 0.15, pts[:, 2] - expected > 0.15)
    assert (pts[:, 2] - got > 0.15).sum() > 200  # the objects are there


def test_split_obstacles_is_remove_ground_with_the_height_band() -> None:
    rng = np.random.default_rng(11)
    xyz, _, truth = vlp16_scan(rng, [Cyl(6.0, 2.0, 0.3, 8.0), Prism(8.0, -7.0, 1.0, 0.6, 0.4, 0.4)])
    pts, _ = _crop(xyz, truth)
    mask, g = remove_ground(pts)
    keep = mask & (pts[:, 2] - g <= 3.0)
    obs, obs_g, n_ground = split_obstacles(pts, max_height_m=3.0)
    assert np.array_equal(obs, pts[keep]) and np.array_equal(obs_g, g[keep])
    assert n_ground == int((~mask).sum()) and 0 < len(obs) < int(mask.sum())  # the trunk reaches above 3 m
    e, eg, en = split_obstacles(np.zeros((0, 3)))
    assert e.shape == (0, 3) and eg.shape == (0,) and en == 0
