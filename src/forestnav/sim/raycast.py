"""Ray-casting the simulated world: the scene packed into flat arrays and the numba kernels that cast rays
into it, for the simulated LiDAR (`forestnav.sim.lidar`) and depth camera (`forestnav.sim.camera`).

The scene, all in the local ENU frame (metres):
- the ground: the plane z = z0 + gx*x + gy*y (the plant sets the plane under the machine each scan);
- trees (circle obstacles): vertical cylinders (cx, cy, r) of the obstacle's height;
- boxes and polygons: vertical prisms over the shapely polygon's exterior ring, with walls and a flat top;
- people: upright cylinders of radius 0.25 m and height 1.75 m, passed per call as (M, 2) positions.
An obstacle stands on the ground: its top is the ground height at its centre plus its height. Its base is
sunk to the lowest ground under its bounding circle (zc - r_bound*|grad|), not at zc, so no ray passes
under it on a slope; a sunk part is never seen, since from an origin above the plane every point below
it lies behind the ground hit.

A ray's range is its first crossing of a surface (ground, a wall, a top) at t > 0 and t <= max range,
else +inf (from inside a shape, that is its wall or top from within). Labels: -1 ground, k >= 0 the index
of the static obstacle hit (its place in `world.obstacles`), `PERSON_LABEL_BASE + j` person j, -3 nothing
(`NO_HIT_LABEL`); the kernels read these constants at compile time.

Kernels (numba, `cache=True, nogil=True`; `warm_up()` compiles or loads them once at start-up):
- `cast_scan`: a spinning LiDAR's rays (columns x rings from one origin). Per shape only the columns whose
  azimuth can reach it are tested, found in the sensor frame, where a ray's azimuth is its column's: the
  shape lies in the capsule of its bounding radius r about its vertical axis; the axis, projected on the
  sensor's xy plane, spans an azimuth interval, widened by asin(r / d) with d the projected axis's least
  distance from the origin. A level sensor sees a vertical axis as a point (the interval is then the
  circle's +-asin(r / d)); a tilted one as a segment. With d <= r (the sensor inside a bounding radius,
  or looking down the axis) every column is tested. Shapes are cast nearest first, and a ray already
  stopped nearer than a shape's bounding circle skips it (the ground stops the low beams in a few metres).
- `cast_rays`: any rays from one origin (a camera crop: a few thousand), brute force over the obstacles
  within range of the origin, nearest first with the same skip.
`cast_rays_numpy` is the same cast written in plain vectorised numpy (rays x obstacles): the tests' oracle
and the benchmark's peer (benchmarks/sim_sensors.py). Source of the intersection tests: the standard
ray/quadric and ray/segment solutions (e.g. Pharr, Jakob & Humphreys, "Physically Based Rendering",
3rd ed., ch. 3) and the crossing-number point-in-polygon test (Shimrat, CACM 1962, algorithm 112).
Written by hand: no maintained library ray-casts analytic cylinders and prisms against a plane from numba.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numba
import numpy as np
import numpy.typing as npt

from forestnav.sim.world import Obstacle

F64 = npt.NDArray[np.float64]
I32 = npt.NDArray[np.int32]
I64 = npt.NDArray[np.int64]

PERSON_RADIUS_M = 0.25
PERSON_HEIGHT_M = 1.75
GROUND_LABEL = -1
DUST_LABEL = -2  # used by the LiDAR model for an early return off airborne dust
NO_HIT_LABEL = -3
PERSON_LABEL_BASE = 1000  # person j is labelled 1000 + j, so a scene holds at most 1000 static obstacles


class HasObstacles(Protocol):
    """A `World` or a scenario's `WorldConfig`: anything that lists the static obstacles."""

    @property
    def obstacles(self) -> Sequence[Obstacle]: ...


@dataclass(frozen=True, eq=False)
class Scene:
    """The static obstacles as flat float64 arrays, and the ground plane (z0, gx, gy).

    cylinders (Nc, 4): cx, cy, r, height; prisms (Np, 4): cx, cy, bounding radius, height, with their
    walls in edges (Ne, 4): x0, y0, x1, y1, prism p owning edges[edge_start[p]:edge_start[p + 1]];
    the labels are the obstacles' indices in the world's list.
    """

    cylinders: F64
    cylinder_labels: I64
    prisms: F64
    prism_labels: I64
    edges: F64
    edge_start: I64
    ground: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        nc, np_ = len(self.cylinders), len(self.prisms)
        checks = (
            (self.cylinders.shape == (nc, 4), "cylinders must be (N, 4)"),
            (self.cylinder_labels.shape == (nc,), "cylinder_labels must have one label per cylinder"),
            (self.prisms.shape == (np_, 4), "prisms must be (N, 4)"),
            (self.prism_labels.shape == (np_,), "prism_labels must have one label per prism"),
            (self.edges.ndim == 2 and self.edges.shape[1] == 4, "edges must be (N, 4)"),
            (self.edge_start.shape == (np_ + 1,), "edge_start must have one entry per prism plus one"),
        )
        for ok, msg in checks:
            if not ok:
                raise ValueError(f"scene: {msg}")
        for name in ("cylinders", "prisms", "edges"):
            arr = getattr(self, name)
            if arr.dtype != np.float64 or not arr.flags.c_contiguous:
                raise ValueError(f"scene: {name} must be C-contiguous float64")
            if not np.isfinite(arr).all():
                raise ValueError(f"scene: {name} holds a non-finite value")
        for name in ("cylinder_labels", "prism_labels", "edge_start"):
            if getattr(self, name).dtype != np.int64:
                raise ValueError(f"scene: {name} must be int64")
        if np_ and (self.edge_start[0] != 0 or self.edge_start[-1] != len(self.edges)
                    or (np.diff(self.edge_start) < 3).any()):
            raise ValueError("scene: edge_start must run from 0 to len(edges) with at least 3 edges per prism")
        if (self.cylinders[:, 2] <= 0.0).any() or (self.cylinders[:, 3] <= 0.0).any():
            raise ValueError("scene: every cylinder needs a positive radius and height")
        if (self.prisms[:, 2] <= 0.0).any() or (self.prisms[:, 3] <= 0.0).any():
            raise ValueError("scene: every prism needs a positive bounding radius and height")
        if len(self.ground) != 3 or not all(math.isfinite(g) for g in self.ground):
            raise ValueError(f"scene: ground must be three finite numbers (z0, gx, gy), got {self.ground}")
        labels = np.concatenate([self.cylinder_labels, self.prism_labels])
        if len(labels) and (labels.min() < 0 or labels.max() >= PERSON_LABEL_BASE):
            raise ValueError(f"scene: obstacle labels must lie in 0..{PERSON_LABEL_BASE - 1} (people follow them)")

    @classmethod
    def from_world(cls, world: HasObstacles, ground: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> Scene:
        """Pack a world's static obstacles: circles as cylinders, boxes and polygons as prisms."""
        obstacles = list(world.obstacles)
        if len(obstacles) > PERSON_LABEL_BASE:
            raise ValueError(f"scene: at most {PERSON_LABEL_BASE} static obstacles, got {len(obstacles)}")
        cyl: list[tuple[float, float, float, float]] = []
        cyl_lab: list[int] = []
        prisms: list[tuple[float, float, float, float]] = []
        prism_lab: list[int] = []
        edges: list[npt.NDArray[np.float64]] = []
        starts = [0]
        for k, ob in enumerate(obstacles):
            if not ob.height_m > 0.0:
                raise ValueError(f"scene: obstacle {k} has height_m {ob.height_m}; it must be positive")
            if ob.kind == "circle":
                cyl.append((ob.cx_m, ob.cy_m, ob.bound_radius_m, ob.height_m))
                cyl_lab.append(k)
            elif ob.kind in ("box", "polygon"):
                ring = np.asarray(ob.geometry.exterior.coords, dtype=np.float64)[:, :2]
                if len(ring) < 4:
                    raise ValueError(f"scene: obstacle {k} ({ob.kind}) has fewer than 3 corners")
                edges.append(np.hstack([ring[:-1], ring[1:]]))  # the ring is closed: point i to point i + 1
                starts.append(starts[-1] + len(ring) - 1)
                prisms.append((ob.cx_m, ob.cy_m, ob.bound_radius_m, ob.height_m))
                prism_lab.append(k)
            else:
                raise ValueError(f"scene: obstacle {k} has unknown kind {ob.kind!r} (circle, box or polygon)")
        return cls(
            cylinders=np.array(cyl, dtype=np.float64).reshape(-1, 4),
            cylinder_labels=np.array(cyl_lab, dtype=np.int64),
            prisms=np.array(prisms, dtype=np.float64).reshape(-1, 4),
            prism_labels=np.array(prism_lab, dtype=np.int64),
            edges=np.ascontiguousarray(np.concatenate(edges) if edges else np.zeros((0, 4))),
            edge_start=np.array(starts, dtype=np.int64),
            ground=(float(ground[0]), float(ground[1]), float(ground[2])),
        )

    def with_ground(self, z0_m: float, gx: float, gy: float) -> Scene:
        """The same obstacles on the plane z = z0 + gx*x + gy*y (no array is copied)."""
        ground = (float(z0_m), float(gx), float(gy))
        if not all(math.isfinite(g) for g in ground):
            raise ValueError(f"scene: ground must be three finite numbers (z0, gx, gy), got {ground}")
        new = object.__new__(Scene)  # skips the array checks of __post_init__: the arrays are already valid
        for f in dataclasses.fields(Scene):
            object.__setattr__(new, f.name, getattr(self, f.name))
        object.__setattr__(new, "ground", ground)
        return new


@dataclass(frozen=True, eq=False)
class ScanPattern:
    """A spinning LiDAR's rays in the sensor frame, ray i = column i // rings, ring i % rings (column-major);
    column c at azimuth c * 2 pi / columns CCW from x, ring r at elevation asin(sin_el[r]).

    Kept as per-column and per-ring sines and cosines (29 kB, not a 0.7 MB ray table) so a scan stays in cache.
    """

    cos_az: F64
    sin_az: F64
    cos_el: F64
    sin_el: F64

    @property
    def rings(self) -> int:
        return len(self.cos_el)

    @property
    def columns(self) -> int:
        return len(self.cos_az)

    @property
    def size(self) -> int:
        return self.rings * self.columns

    @property
    def dirs(self) -> F64:
        """The unit rays (columns * rings, 3) in the sensor frame, as the kernels compute them."""
        d = np.empty((self.columns, self.rings, 3))
        d[:, :, 0] = self.cos_az[:, None] * self.cos_el[None, :]
        d[:, :, 1] = self.sin_az[:, None] * self.cos_el[None, :]
        d[:, :, 2] = self.sin_el[None, :]
        return d.reshape(-1, 3)


def scan_pattern(elevations_rad: Sequence[float], columns: int) -> ScanPattern:
    """The rays of a LiDAR with the given ring elevations (lowest first) and columns per turn."""
    el = np.asarray(elevations_rad, dtype=np.float64)
    if el.ndim != 1 or len(el) == 0 or columns < 1:
        raise ValueError("scan pattern: needs at least one ring elevation and one column")
    if not (np.abs(el) < 0.5 * math.pi).all():
        raise ValueError("scan pattern: ring elevations must lie strictly between -90 and 90 deg")
    az = np.arange(columns, dtype=np.float64) * (2.0 * math.pi / columns)
    return ScanPattern(np.cos(az), np.sin(az), np.cos(el), np.sin(el))


# --------------------------------------------------------------------------- numba core
@numba.njit(cache=True, nogil=True)
def _cylinder_t(ox: float, oy: float, oz: float, dx: float, dy: float, dz: float, cx: float, cy: float,
                r: float, zb: float, zt: float) -> float:
    """First crossing t > 0 of a ray with a vertical cylinder's wall (zb..zt) or top disc, else inf."""
    px = ox - cx
    py = oy - cy
    a = dx * dx + dy * dy
    best = math.inf
    if a > 0.0:
        b = px * dx + py * dy
        disc = b * b - a * (px * px + py * py - r * r)
        if disc < 0.0:
            return math.inf  # the ray's line misses the infinite cylinder, hence the top disc too
        sq = math.sqrt(disc)
        t1 = (-b - sq) / a
        if t1 > 0.0:
            z = oz + t1 * dz
            if zb <= z <= zt:
                return t1  # entering the wall: nothing of this cylinder comes earlier
        t2 = (-b + sq) / a
        if t2 > 0.0:
            z = oz + t2 * dz
            if zb <= z <= zt:
                best = t2
    if dz != 0.0:
        t = (zt - oz) / dz
        if 0.0 < t < best:
            x = px + t * dx
            y = py + t * dy
            if x * x + y * y <= r * r:
                best = t
    return best


@numba.njit(cache=True, nogil=True, inline="always")  # inlined: a call passing an array costs refcounting
def _prism_t(ox: float, oy: float, oz: float, dx: float, dy: float, dz: float, edges: F64, e0: int, e1: int,
             cx: float, cy: float, rb: float, zb: float, zt: float) -> float:
    """First crossing t > 0 of a ray with a vertical prism's walls (zb..zt) or flat top, else inf."""
    best = math.inf
    for e in range(e0, e1):
        x0 = edges[e, 0]
        y0 = edges[e, 1]
        ex = edges[e, 2] - x0
        ey = edges[e, 3] - y0
        den = dx * ey - dy * ex
        wx = x0 - ox
        wy = y0 - oy
        tn = wx * ey - wy * ex  # t = tn / den along the ray, s = sn / den along the edge
        sn = wx * dy - wy * dx
        # t > 0 and 0 <= s <= 1 from the signs: one division, only for a crossing
        if (tn > 0.0 and 0.0 <= sn <= den) if den > 0.0 else (den < 0.0 and tn < 0.0 and den <= sn <= 0.0):
            t = tn / den
            if t < best:
                z = oz + t * dz
                if zb <= z <= zt:
                    best = t
    if dz != 0.0:
        t = (zt - oz) / dz
        if 0.0 < t < best:
            x = ox + t * dx
            y = oy + t * dy
            qx = x - cx
            qy = y - cy
            if qx * qx + qy * qy <= rb * rb:
                inside = False
                for e in range(e0, e1):
                    x0 = edges[e, 0]
                    y0 = edges[e, 1]
                    x1 = edges[e, 2]
                    y1 = edges[e, 3]
                    if (y0 > y) != (y1 > y):
                        xi = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
                        if x < xi:
                            inside = not inside
                if inside:
                    best = t
    return best


@numba.njit(cache=True, nogil=True)
def _objects(z0: float, gx: float, gy: float, cyl: F64, cyl_lab: I64, prisms: F64, prism_lab: I64,
             edge_start: I64, people: F64) -> tuple[F64, I64, I64]:
    """One row per shape in cast order (cylinders, people, prisms): cx, cy, r, z_bottom, z_top (sunk base,
    see the module docstring); its label; its edge range (e0, e1), e0 == e1 for a cylinder."""
    nc, nm, npr = cyl.shape[0], people.shape[0], prisms.shape[0]
    grad = math.sqrt(gx * gx + gy * gy)
    obj = np.empty((nc + nm + npr, 5))
    lab = np.empty(nc + nm + npr, dtype=np.int64)
    erange = np.zeros((nc + nm + npr, 2), dtype=np.int64)
    for k in range(nc + nm + npr):
        if k < nc:
            cx, cy, r, h, label = cyl[k, 0], cyl[k, 1], cyl[k, 2], cyl[k, 3], cyl_lab[k]
        elif k < nc + nm:
            j = k - nc
            cx, cy, r, h = people[j, 0], people[j, 1], PERSON_RADIUS_M, PERSON_HEIGHT_M
            label = PERSON_LABEL_BASE + j
        else:
            p = k - nc - nm
            cx, cy, r, h, label = prisms[p, 0], prisms[p, 1], prisms[p, 2], prisms[p, 3], prism_lab[p]
            erange[k, 0] = edge_start[p]
            erange[k, 1] = edge_start[p + 1]
        zc = z0 + gx * cx + gy * cy
        obj[k, 0] = cx
        obj[k, 1] = cy
        obj[k, 2] = r
        obj[k, 3] = zc - r * grad
        obj[k, 4] = zc + h
        lab[k] = label
    return obj, lab, erange


@numba.njit(cache=True, nogil=True)
def _nearest_first(obj: F64, ox: float, oy: float) -> tuple[F64, I64]:
    """Per shape a lower bound of the range of any hit on it (horizontal distance to its bounding circle,
    less 1 nm for rounding), and the shapes ordered by it: a ray already stopped nearer skips a shape."""
    near = np.empty(obj.shape[0])
    for k in range(obj.shape[0]):
        hx, hy = obj[k, 0] - ox, obj[k, 1] - oy
        near[k] = math.sqrt(hx * hx + hy * hy) - obj[k, 2] - 1e-9
    return near, _argsort(near)


_SHELL_GAPS = (1750, 701, 301, 132, 57, 23, 10, 4, 1)  # Ciura's; a scene holds at most ~1000 shapes + people


@numba.njit(cache=True, nogil=True)
def _argsort(key: F64) -> I64:
    """Indices that sort `key`: a shell sort with Ciura's gaps (Ciura 2001, "Best increments for the average
    case of Shellsort"); numba's np.argsort costs seconds of compilation for a few hundred keys."""
    n = key.shape[0]
    idx = np.arange(n)
    for gap in _SHELL_GAPS:
        for i in range(gap, n):
            v = idx[i]
            j = i
            while j >= gap and key[idx[j - gap]] > key[v]:
                idx[j] = idx[j - gap]
                j -= gap
            idx[j] = v
    return idx


@numba.njit(cache=True, nogil=True)
def _ground_t(num: float, gx: float, gy: float, dx: float, dy: float, dz: float, max_range: float) -> float:
    """Range to the plane z = z0 + gx*x + gy*y (num = z0 + gx*ox + gy*oy - oz), inf beyond max range."""
    den = dz - gx * dx - gy * dy
    if den != 0.0:
        t = num / den
        if 0.0 < t <= max_range:
            return t
    return math.inf


@numba.njit(cache=True, nogil=True)
def _scan_dir(cos_az: F64, sin_az: F64, cos_el: F64, sin_el: F64, rot: F64, c: int, r: int) -> tuple[
        float, float, float]:
    """The local-frame direction of column c, ring r: rot @ (cos az cos el, sin az cos el, sin el)."""
    a = cos_az[c] * cos_el[r]
    b = sin_az[c] * cos_el[r]
    s = sin_el[r]
    return (rot[0, 0] * a + rot[0, 1] * b + rot[0, 2] * s, rot[1, 0] * a + rot[1, 1] * b + rot[1, 2] * s,
            rot[2, 0] * a + rot[2, 1] * b + rot[2, 2] * s)


@numba.njit(cache=True, nogil=True)
def _column_spans(obj: F64, k: int, ox: float, oy: float, oz: float, rot: F64, ncols: int,
                  max_range: float) -> tuple[int, int, int, int]:
    """Column spans [a0, a1) and [b0, b1) of a scan whose rays can reach shape k.

    The shape lies within the capsule of radius r about its vertical axis (zb..zt). In the sensor frame a
    ray's azimuth is its column's; a ray meets the capsule only if its azimuth is within asin(r / d) of the
    azimuth of a point of the axis projected on the sensor's xy plane, d the projected axis's distance
    from the origin (all columns if d <= r).
    """
    ax, ay, r = obj[k, 0] - ox, obj[k, 1] - oy, obj[k, 2]
    if math.sqrt(ax * ax + ay * ay) - r > max_range:
        return 0, 0, 0, 0
    zb, zt = obj[k, 3] - oz, obj[k, 4] - oz
    hx = rot[0, 0] * ax + rot[1, 0] * ay  # the axis's ends in the sensor frame: rot^T (p - origin), x and y
    hy = rot[0, 1] * ax + rot[1, 1] * ay
    p0x, p0y = hx + rot[2, 0] * zb, hy + rot[2, 1] * zb
    p1x, p1y = hx + rot[2, 0] * zt, hy + rot[2, 1] * zt
    ex, ey = p1x - p0x, p1y - p0y
    ee = ex * ex + ey * ey
    s = 0.0
    if ee > 0.0:
        s = min(1.0, max(0.0, -(p0x * ex + p0y * ey) / ee))
    qx, qy = p0x + s * ex, p0y + s * ey
    d = math.sqrt(qx * qx + qy * qy)
    if d <= r:
        return 0, ncols, 0, 0
    a0 = math.atan2(p0y, p0x)
    span = math.atan2(p1y, p1x) - a0
    if span > math.pi:
        span -= 2.0 * math.pi
    elif span < -math.pi:
        span += 2.0 * math.pi
    pad = math.asin(r / d)
    step = 2.0 * math.pi / ncols
    lo = math.floor((a0 + min(0.0, span) - pad) / step)  # floor/ceil: the columns on the bounds are in
    hi = math.ceil((a0 + max(0.0, span) + pad) / step)
    if hi - lo + 1 >= ncols:
        return 0, ncols, 0, 0
    lo_m = lo % ncols
    hi_m = lo_m + (hi - lo)
    if hi_m < ncols:
        return lo_m, hi_m + 1, 0, 0
    return lo_m, ncols, 0, hi_m - ncols + 1


@numba.njit(cache=True, nogil=True)
def _cast_scan_kernel(cos_az: F64, sin_az: F64, cos_el: F64, sin_el: F64, rot: F64, ox: float, oy: float,
                      oz: float, z0: float, gx: float, gy: float, cyl: F64, cyl_lab: I64, prisms: F64,
                      prism_lab: I64, edges: F64, edge_start: I64, people: F64, max_range: float, out_range: F64,
                      out_label: I32) -> None:
    ncols, rings = cos_az.shape[0], cos_el.shape[0]
    num = z0 + gx * ox + gy * oy - oz
    for c in range(ncols):
        for r in range(rings):
            dx, dy, dz = _scan_dir(cos_az, sin_az, cos_el, sin_el, rot, c, r)
            t = _ground_t(num, gx, gy, dx, dy, dz, max_range)
            out_range[c * rings + r] = t
            out_label[c * rings + r] = GROUND_LABEL if t < math.inf else NO_HIT_LABEL
    obj, lab, erange = _objects(z0, gx, gy, cyl, cyl_lab, prisms, prism_lab, edge_start, people)
    near, order = _nearest_first(obj, ox, oy)
    for k in order:
        if near[k] > max_range:
            break  # this one and all after it are out of range
        a0, a1, b0, b1 = _column_spans(obj, k, ox, oy, oz, rot, ncols, max_range)
        cx, cy, rb, zb, zt, label = obj[k, 0], obj[k, 1], obj[k, 2], obj[k, 3], obj[k, 4], lab[k]
        e0, e1, nk = erange[k, 0], erange[k, 1], near[k]
        for part in range(2):
            c_lo, c_hi = (a0, a1) if part == 0 else (b0, b1)
            for c in range(c_lo, c_hi):
                for r in range(rings):
                    i = c * rings + r
                    if out_range[i] <= nk:
                        continue  # stopped nearer (the ground, a shape in front): cannot reach this one
                    dx, dy, dz = _scan_dir(cos_az, sin_az, cos_el, sin_el, rot, c, r)
                    if e1 > e0:
                        t = _prism_t(ox, oy, oz, dx, dy, dz, edges, e0, e1, cx, cy, rb, zb, zt)
                    else:
                        t = _cylinder_t(ox, oy, oz, dx, dy, dz, cx, cy, rb, zb, zt)
                    if t < out_range[i] and t <= max_range:
                        out_range[i] = t
                        out_label[i] = label


@numba.njit(cache=True, nogil=True)
def _scan_dirs_kernel(cos_az: F64, sin_az: F64, cos_el: F64, sin_el: F64, rot: F64, out: F64) -> None:
    rings = cos_el.shape[0]
    for c in range(cos_az.shape[0]):
        for r in range(rings):
            dx, dy, dz = _scan_dir(cos_az, sin_az, cos_el, sin_el, rot, c, r)
            out[c * rings + r, 0] = dx
            out[c * rings + r, 1] = dy
            out[c * rings + r, 2] = dz


@numba.njit(cache=True, nogil=True)
def _cast_rays_kernel(dirs: F64, ox: float, oy: float, oz: float, z0: float, gx: float, gy: float, cyl: F64,
                      cyl_lab: I64, prisms: F64, prism_lab: I64, edges: F64, edge_start: I64, people: F64,
                      max_range: float, out_range: F64, out_label: I32) -> None:
    num = z0 + gx * ox + gy * oy - oz
    n = dirs.shape[0]
    for i in range(n):
        t = _ground_t(num, gx, gy, dirs[i, 0], dirs[i, 1], dirs[i, 2], max_range)
        out_range[i] = t
        out_label[i] = GROUND_LABEL if t < math.inf else NO_HIT_LABEL
    obj, lab, erange = _objects(z0, gx, gy, cyl, cyl_lab, prisms, prism_lab, edge_start, people)
    near, order = _nearest_first(obj, ox, oy)
    for k in order:
        if near[k] > max_range:
            break  # this one and all after it are out of range
        cx, cy, rb, zb, zt, label = obj[k, 0], obj[k, 1], obj[k, 2], obj[k, 3], obj[k, 4], lab[k]
        e0, e1, nk = erange[k, 0], erange[k, 1], near[k]
        for i in range(n):
            if out_range[i] <= nk:
                continue  # stopped nearer: cannot reach this one
            if e1 > e0:
                t = _prism_t(ox, oy, oz, dirs[i, 0], dirs[i, 1], dirs[i, 2], edges, e0, e1, cx, cy, rb, zb, zt)
            else:
                t = _cylinder_t(ox, oy, oz, dirs[i, 0], dirs[i, 1], dirs[i, 2], cx, cy, rb, zb, zt)
            if t < out_range[i] and t <= max_range:
                out_range[i] = t
                out_label[i] = label


@numba.njit(cache=True, nogil=True)
def select_returns(ranges: F64, labels: I32, dust_idx: I64, dust_r: F64, drop_idx: I64, min_range: float,
                   max_range: float) -> int:
    """In place: dust (an earlier return replaces the ray's), dropouts, and rays outside min..max range
    labelled NO_HIT. Returns the number of returns left."""
    for j in range(dust_idx.shape[0]):
        i = dust_idx[j]
        if dust_r[j] < ranges[i]:
            ranges[i] = dust_r[j]
            labels[i] = DUST_LABEL
    for j in range(drop_idx.shape[0]):
        labels[drop_idx[j]] = NO_HIT_LABEL
    count = 0
    for i in range(ranges.shape[0]):
        if labels[i] != NO_HIT_LABEL:
            if min_range <= ranges[i] <= max_range:
                count += 1
            else:
                labels[i] = NO_HIT_LABEL
    return count


@numba.njit(cache=True, nogil=True)
def emit_points(ranges: F64, labels: I32, count: int, cos_az: F64, sin_az: F64, cos_el: F64, sin_el: F64,
                noise: npt.NDArray[np.float32], sigma: float) -> tuple[npt.NDArray[np.float32],
                                                                      npt.NDArray[np.uint8], I32]:
    """Sensor-frame points (float32) of the `count` returns left by `select_returns`, in ray order, at
    range + sigma * noise, with their rings and labels."""
    rings = cos_el.shape[0]
    xyz = np.empty((count, 3), dtype=np.float32)
    ring = np.empty(count, dtype=np.uint8)
    lab = np.empty(count, dtype=np.int32)
    j = 0
    for c in range(cos_az.shape[0]):
        for r in range(rings):
            i = c * rings + r
            if labels[i] != NO_HIT_LABEL:
                t = ranges[i] + sigma * noise[j]
                xyz[j, 0] = t * (cos_az[c] * cos_el[r])
                xyz[j, 1] = t * (sin_az[c] * cos_el[r])
                xyz[j, 2] = t * sin_el[r]
                ring[j] = r
                lab[j] = labels[i]
                j += 1
    return xyz, ring, lab


# --------------------------------------------------------------------------- the calls
def _people_array(people_xy: npt.ArrayLike) -> F64:
    p = np.ascontiguousarray(people_xy, dtype=np.float64)
    if p.size == 0:
        return np.zeros((0, 2))
    if p.ndim != 2 or p.shape[1] != 2 or not np.isfinite(p).all():
        raise ValueError(f"people_xy must be finite (M, 2) positions, got shape {p.shape}")
    return p


def _origin(origin_xyz: npt.ArrayLike) -> tuple[float, float, float]:
    o = np.asarray(origin_xyz, dtype=np.float64)
    if o.shape != (3,) or not np.isfinite(o).all():
        raise ValueError(f"origin must be a finite (3,) point, got {o!r}")
    return float(o[0]), float(o[1]), float(o[2])


def _rotation(rot: npt.ArrayLike) -> F64:
    r = np.ascontiguousarray(rot, dtype=np.float64)
    if r.shape != (3, 3) or not np.isfinite(r).all():
        raise ValueError(f"rot must be a finite (3, 3) rotation, got shape {r.shape}")
    if np.abs(r.T @ r - np.eye(3)).max() > 1e-6:
        raise ValueError("rot must be a rotation matrix (orthonormal)")
    return r


def _check_range(max_range_m: float) -> float:
    if not (math.isfinite(max_range_m) and max_range_m > 0.0):
        raise ValueError(f"max_range_m must be finite and positive, got {max_range_m}")
    return float(max_range_m)


def cast_rays_labelled(scene: Scene, origin_xyz: npt.ArrayLike, dirs: npt.ArrayLike, people_xy: npt.ArrayLike,
                       max_range_m: float) -> tuple[F64, I32]:
    """Ranges (K,) (+inf: no hit within max range) and labels (K,) of unit rays `dirs` (K, 3) from one origin."""
    ox, oy, oz = _origin(origin_xyz)
    d = np.ascontiguousarray(dirs, dtype=np.float64)
    if d.ndim != 2 or d.shape[1] != 3:
        raise ValueError(f"dirs must be (K, 3), got shape {d.shape}")
    ranges = np.empty(len(d))
    labels = np.empty(len(d), dtype=np.int32)
    z0, gx, gy = scene.ground
    _cast_rays_kernel(d, ox, oy, oz, z0, gx, gy, scene.cylinders, scene.cylinder_labels, scene.prisms,
                      scene.prism_labels, scene.edges, scene.edge_start, _people_array(people_xy),
                      _check_range(max_range_m), ranges, labels)
    return ranges, labels


def cast_rays(scene: Scene, origin_xyz: npt.ArrayLike, dirs: npt.ArrayLike, people_xy: npt.ArrayLike,
              max_range_m: float) -> F64:
    """Ranges (K,) along unit rays `dirs` (K, 3, local frame) from `origin_xyz`; +inf where nothing is hit."""
    return cast_rays_labelled(scene, origin_xyz, dirs, people_xy, max_range_m)[0]


def cast_scan(scene: Scene, origin_xyz: npt.ArrayLike, rot: npt.ArrayLike, pattern: ScanPattern,
              people_xy: npt.ArrayLike, max_range_m: float, out: tuple[F64, I32] | None = None) -> tuple[F64, I32]:
    """A spinning LiDAR's scan from `origin_xyz` with world-from-sensor rotation `rot` (3, 3): ranges (n,)
    and labels (n,) in the pattern's ray order; `out` reuses two such buffers instead of allocating them."""
    ox, oy, oz = _origin(origin_xyz)
    r = _rotation(rot)
    if out is None:
        out = (np.empty(pattern.size), np.empty(pattern.size, dtype=np.int32))
    ranges, labels = out
    z0, gx, gy = scene.ground
    _cast_scan_kernel(pattern.cos_az, pattern.sin_az, pattern.cos_el, pattern.sin_el, r, ox, oy, oz, z0, gx, gy,
                      scene.cylinders, scene.cylinder_labels, scene.prisms, scene.prism_labels, scene.edges,
                      scene.edge_start, _people_array(people_xy),
                      _check_range(max_range_m), ranges, labels)
    return ranges, labels


def scan_world_dirs(pattern: ScanPattern, rot: npt.ArrayLike) -> F64:
    """The local-frame rays (n, 3) of a scan, exactly as `cast_scan` computes them (for oracles and the camera)."""
    out = np.empty((pattern.size, 3))
    _scan_dirs_kernel(pattern.cos_az, pattern.sin_az, pattern.cos_el, pattern.sin_el, _rotation(rot), out)
    return out


# --------------------------------------------------------------------------- the numpy oracle / peer
def cast_rays_numpy(scene: Scene, origin_xyz: npt.ArrayLike, dirs: F64, people_xy: npt.ArrayLike,
                    max_range_m: float) -> tuple[F64, I32]:
    """The same cast as `cast_rays_labelled` in plain numpy, vectorised over rays x obstacles (no culling)."""
    ox, oy, oz = _origin(origin_xyz)
    d = np.asarray(dirs, dtype=np.float64).reshape(-1, 3)
    people = _people_array(people_xy)
    max_range = _check_range(max_range_m)
    z0, gx, gy = scene.ground
    grad = math.sqrt(gx * gx + gy * gy)
    dx, dy, dz = d[:, 0:1], d[:, 1:2], d[:, 2:3]  # (K, 1): broadcast against obstacles
    inf = np.inf
    with np.errstate(divide="ignore", invalid="ignore"):
        num = z0 + gx * ox + gy * oy - oz
        den = d[:, 2] - gx * d[:, 0] - gy * d[:, 1]
        tg = np.where(den != 0.0, num / den, inf)
        tg = np.where((tg > 0.0) & (tg <= max_range), tg, inf)

        # cylinders: the static ones, then the people
        pc = np.concatenate([scene.cylinders, np.column_stack([people, np.full((len(people), 2), 0.0)])])
        pc[len(scene.cylinders):, 2] = PERSON_RADIUS_M
        pc[len(scene.cylinders):, 3] = PERSON_HEIGHT_M
        cx, cy, r = pc[:, 0], pc[:, 1], pc[:, 2]
        zc = z0 + gx * cx + gy * cy
        zb, zt = zc - r * grad, zc + pc[:, 3]
        px, py = ox - cx, oy - cy
        a = dx * dx + dy * dy
        b = px * dx + py * dy
        disc = b * b - a * (px * px + py * py - r * r)
        sq = np.sqrt(np.maximum(disc, 0.0))
        wall = (a > 0.0) & (disc >= 0.0)
        t1 = (-b - sq) / a
        z1 = oz + t1 * dz
        ok1 = wall & (t1 > 0.0) & (zb <= z1) & (z1 <= zt)
        t2 = (-b + sq) / a
        z2 = oz + t2 * dz
        best2 = np.where(wall & (t2 > 0.0) & (zb <= z2) & (z2 <= zt), t2, inf)
        tc = (zt - oz) / dz
        xc, yc = px + tc * dx, py + tc * dy
        capok = ((a == 0.0) | (disc >= 0.0)) & (dz != 0.0) & (tc > 0.0) & (tc < best2) & (xc * xc + yc * yc <= r * r)
        tcyl = np.where(ok1, t1, np.where(capok, tc, best2))

        # prisms: walls over every edge, reduced per prism, then the tops
        pr = scene.prisms
        owner = np.repeat(np.arange(len(pr)), np.diff(scene.edge_start))
        e = scene.edges
        x0, y0 = e[:, 0], e[:, 1]
        ex, ey = e[:, 2] - x0, e[:, 3] - y0
        den = dx * ey - dy * ex
        wx, wy = x0 - ox, y0 - oy
        tn = wx * ey - wy * ex
        sn = wx * dy - wy * dx
        cross = np.where(den > 0.0, (tn > 0.0) & (sn >= 0.0) & (sn <= den),
                         (den < 0.0) & (tn < 0.0) & (den <= sn) & (sn <= 0.0))
        te = tn / den
        ze = oz + te * dz
        zcp = z0 + gx * pr[:, 0] + gy * pr[:, 1]
        zbp, ztp = zcp - pr[:, 2] * grad, zcp + pr[:, 3]
        oke = cross & (zbp[owner] <= ze) & (ze <= ztp[owner])
        te = np.where(oke, te, inf)
        twall = np.minimum.reduceat(te, scene.edge_start[:-1], axis=1) if len(pr) else np.zeros((len(d), 0))
        tt = (ztp - oz) / dz
        xt, yt = ox + tt * dx, oy + tt * dy
        qx, qy = xt - pr[:, 0], yt - pr[:, 1]
        yte, xte = yt[:, owner], xt[:, owner]
        x1, y1 = e[:, 2], e[:, 3]
        crosses = ((y0 > yte) != (y1 > yte)) & (xte < x0 + (yte - y0) * (x1 - x0) / (y1 - y0))
        inside = (np.add.reduceat(crosses, scene.edge_start[:-1], axis=1) % 2 == 1) if len(pr) else twall > 0
        topok = (dz != 0.0) & (tt > 0.0) & (tt < twall) & (qx * qx + qy * qy <= pr[:, 2] ** 2) & inside
        tpr = np.where(topok, tt, twall)

    labels_all = np.concatenate([[GROUND_LABEL], scene.cylinder_labels,
                                 PERSON_LABEL_BASE + np.arange(len(people)), scene.prism_labels])
    t_all = np.column_stack([tg, tcyl, tpr])
    t_all = np.where(t_all <= max_range, t_all, inf)
    k = np.argmin(t_all, axis=1)
    ranges = t_all[np.arange(len(d)), k]
    labels = np.where(np.isfinite(ranges), labels_all[k], NO_HIT_LABEL).astype(np.int32)
    return ranges, labels


def warm_up() -> None:
    """Compile (or load from numba's cache) every ray-cast kernel on a tiny scene; call once at start-up."""
    from forestnav.sim.world import box, circle

    class _Tiny:
        obstacles = (circle(3.0, 0.0, 0.3), box(0.0, 4.0, 1.0, 1.0, 0.0))

    scene = Scene.from_world(_Tiny(), (0.0, 0.01, 0.0))
    pattern = scan_pattern([-0.1, 0.1], 8)
    people = np.array([[0.0, -3.0]])
    origin = np.array([0.0, 0.0, 1.5])
    ranges, labels = cast_scan(scene, origin, np.eye(3), pattern, people, 20.0)
    cast_rays_labelled(scene, origin, scan_world_dirs(pattern, np.eye(3)), people, 20.0)
    count = select_returns(ranges, labels, np.array([0], dtype=np.int64), np.array([1.0]),
                           np.array([1], dtype=np.int64), 0.5, 20.0)
    emit_points(ranges, labels, count, pattern.cos_az, pattern.sin_az, pattern.cos_el, pattern.sin_el,
                np.zeros(count, dtype=np.float32), 0.01)
