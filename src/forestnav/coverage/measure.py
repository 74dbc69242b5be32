"""Coverage measured on a driven path: the tool's footprint swept along it, against what should be worked.

Definitions (the run contract; the README's `forestnav run` section says the same):

- **Tool line.** A segment `tool_width_m` wide, across the heading, its centre `tool_offset_m` ahead of the
  reference point (`MachineGeometry`). It works whenever it moves: a step in which neither end of the line
  moves by MIN_STEP_M adds nothing (the machine stands; forestnav has no tool on/off signal, so a stop is
  simply a stretch in which the tool does not move).
- **Worked region.** The union, over the steps, of the quadrilateral the tool line sweeps from one pose to
  the next (a self-crossing one, when the line pivots about a point of itself, is its two triangles).
- **Target.** The work area for an area mission; for a waypoint mission, the tool-wide swath along each
  waypoint-to-waypoint line (start -> waypoint 1 -> waypoint 2 ...), flat caps.
- **Keep-outs.** Each obstacle buffered by `keep_out_band_m`: the machine's reference point keeps the
  planner's inflation radius (GridConfig: half_width_m + safety_margin_m) from an obstacle, and the tool
  reaches tool_width_m / 2 to the side of it, so a band of inflation radius - tool_width_m / 2 round the
  obstacle (0.9 m with the defaults) is out of the tool's reach while the machine keeps its clearance.
- **Coverable** = target minus keep-outs.
- `coverage_pct` = |worked ∩ coverable| / |coverable| x 100; `uncovered_m2` = |coverable - worked|;
  `worked_m2` = |worked ∩ target|; `overlap_pct` = |overlap ∩ target| / |worked ∩ target| x 100, where the
  overlap is what two or more distinct passes worked: a cell worked again once the tool has travelled more
  than `rework_after_m` (half the tool width) since it last worked that cell. The footprint moving forward
  works each cell in one pass, however many steps touch it.

Method: a raster of square cells (CELL_M, 5 cm) sampled at their centres, turned so that the target's
edges do not alias with its rows (`lattice_rotation_rad`); every quad and polygon is filled by scanlines
with the even-odd rule (Foley, van Dam et al., "Computer Graphics: Principles and
Practice", 3.6 polygon scan conversion) in a numba kernel, and the quad kernel counts passes per cell as it
fills. Written by hand because a vector union (shapely's unary_union of the per-step quads) is 40 to 90
times slower per run (benchmarks/coverage_measure.py) and gives no pass count. Only cells the boundary crosses
can be misclassified; random paths agree with shapely's exact union to within 0.2 %, the thesis's triangle
of swaths with its exact area to 0.01 % (tests/coverage/test_measure.py).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numba
import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from forestnav.config.mission import WorkArea
    from forestnav.config.profile import MachineGeometry
    from forestnav.mapping.config import GridConfig

FloatArray = npt.NDArray[np.float64]
Rings = tuple[FloatArray, ...]  # one polygon: its outer ring, then its holes; each an open (n, 2) ring of (x, y) m

CELL_M = 0.05  # raster cell side: 5 cm, a twenty-fourth of the 1.2 m tool
MAX_CELLS = 4_000_000  # a larger extent gets coarser cells (100 m x 100 m at 5 cm; 5 ha at 11 cm): 24 MB at most
MIN_STEP_M = 1e-4  # a step in which neither end of the tool line moves this much is the machine standing
COVERAGE_KEYS = ("coverage_pct", "uncovered_m2", "overlap_pct", "worked_m2")  # the run contract's, in order
MAX_PASSES = 65535  # a uint16 pass count saturates here


# --------------------------------------------------------------------------- kernels
@numba.njit(cache=True, nogil=True)
def _first_at(v: float, v0: float, h: float, samples: FloatArray) -> int:
    """The first row (column) whose sample (its centre) lies at or above (right of) v; 0 or len(samples) off
    the raster. The samples increase, one within each cell's side."""
    f = math.floor((v - v0) / h)
    if f < 0:
        return 0
    if f >= samples.size:
        return samples.size
    return f + 1 if samples[f] < v else f


@numba.njit(cache=True, nogil=True, inline="always")
def _sort_small(xs: FloatArray, i0: int, i1: int) -> None:
    """Insertion sort of xs[i0:i1] in place: a scanline crosses a few edges (np.sort would compile for long)."""
    for p in range(i0 + 1, i1):
        v = xs[p]
        j = p - 1
        while j >= i0 and xs[j] > v:
            xs[j + 1] = xs[j]
            j -= 1
        xs[j + 1] = v


@numba.njit(cache=True, nogil=True)
def _sweep(
    ax: FloatArray, ay: FloatArray, bx: FloatArray, by: FloatArray, x0: float, y0: float, h: float,
    sx: FloatArray, sy: FloatArray, rework_m: float, min_step_m: float, passes: npt.NDArray[np.uint16],
    last_s: npt.NDArray[np.float32],
) -> float:  # fmt: skip
    """Fill the quad the tool line (a, b) sweeps at each step into `passes`; return the tool's travel [m].

    The travel counts, per step, the farther of the two ends' moves. A cell whose last filling was more than
    `rework_m` of travel ago starts a new pass (passes += 1); `last_s` holds each cell's last filling.
    """
    rows = passes.shape[0]
    n = ax.size
    k = 0
    while k < n and not (np.isfinite(ax[k]) and np.isfinite(ay[k]) and np.isfinite(bx[k]) and np.isfinite(by[k])):
        k += 1
    if k >= n:
        return 0.0
    qx = np.empty(4)
    qy = np.empty(4)
    qr = np.empty(4, dtype=np.int64)
    xs = np.empty(4)
    qx[0], qy[0], qx[1], qy[1] = ax[k], ay[k], bx[k], by[k]
    s = 0.0
    for i in range(k + 1, n):
        if not (np.isfinite(ax[i]) and np.isfinite(ay[i]) and np.isfinite(bx[i]) and np.isfinite(by[i])):
            continue
        step = max(math.hypot(ax[i] - qx[0], ay[i] - qy[0]), math.hypot(bx[i] - qx[1], by[i] - qy[1]))
        if step < min_step_m:
            continue
        qx[2], qy[2], qx[3], qy[3] = bx[i], by[i], ax[i], ay[i]  # a_k, b_k, b_k+1, a_k+1: the swept quad
        lo = rows
        hi = 0
        for e in range(4):
            qr[e] = _first_at(qy[e], y0, h, sy)
            lo = min(lo, qr[e])
            hi = max(hi, qr[e])
        for r in range(lo, hi):
            yc = sy[r]
            m = 0
            for e in range(4):
                f = (e + 1) % 4
                if min(qr[e], qr[f]) <= r < max(qr[e], qr[f]):
                    xs[m] = qx[e] + (yc - qy[e]) * (qx[f] - qx[e]) / (qy[f] - qy[e])
                    m += 1
            _sort_small(xs, 0, m)
            for p in range(0, m - 1, 2):
                for c in range(_first_at(xs[p], x0, h, sx), _first_at(xs[p + 1], x0, h, sx)):
                    new_pass = passes[r, c] == 0 or s - last_s[r, c] > rework_m
                    if new_pass and passes[r, c] < MAX_PASSES:
                        passes[r, c] += 1
                    last_s[r, c] = s
        s += step
        qx[0], qy[0], qx[1], qy[1] = ax[i], ay[i], bx[i], by[i]
    return s


@numba.njit(cache=True, nogil=True)
def _fill_polygons(
    vx: FloatArray, vy: FloatArray, ring_end: npt.NDArray[np.int64], poly_end: npt.NDArray[np.int64],
    x0: float, y0: float, h: float, sx: FloatArray, sy: FloatArray, out: npt.NDArray[np.bool_],
) -> None:  # fmt: skip
    """Set the cells whose centres lie inside any of the polygons (each with its holes: even-odd).

    Vertices are concatenated rings: ring q ends (exclusive) at vertex ring_end[q]; polygon p ends at ring
    poly_end[p]. Rows come from each vertex's first row, so every row crosses a closed ring an even number
    of times whatever the rounding.
    """
    ring0 = 0
    v0 = 0
    for p in range(poly_end.size):
        ring1 = poly_end[p]
        v1 = ring_end[ring1 - 1] if ring1 > ring0 else v0
        if v1 - v0 >= 3:
            kr = np.empty(v1 - v0, dtype=np.int64)
            for i in range(v0, v1):
                kr[i - v0] = _first_at(vy[i], y0, h, sy)
            r0 = kr.min()
            r1 = kr.max()
            if r1 > r0:
                nr = r1 - r0
                count = np.zeros(nr + 1, dtype=np.int64)  # crossings per row, then their offsets in xs
                start = v0
                for q in range(ring0, ring1):
                    end = ring_end[q]
                    for i in range(start, end):
                        j = i + 1 if i + 1 < end else start
                        ki, kj = kr[i - v0], kr[j - v0]
                        for r in range(min(ki, kj), max(ki, kj)):
                            count[r - r0 + 1] += 1
                    start = end
                for r in range(nr):
                    count[r + 1] += count[r]
                xs = np.empty(count[nr])
                at = count[:nr].copy()
                start = v0
                for q in range(ring0, ring1):
                    end = ring_end[q]
                    for i in range(start, end):
                        j = i + 1 if i + 1 < end else start
                        ki, kj = kr[i - v0], kr[j - v0]
                        for r in range(min(ki, kj), max(ki, kj)):
                            xs[at[r - r0]] = vx[i] + (sy[r] - vy[i]) * (vx[j] - vx[i]) / (vy[j] - vy[i])
                            at[r - r0] += 1
                    start = end
                for r in range(nr):
                    _sort_small(xs, count[r], count[r + 1])
                    for t in range(count[r], count[r + 1] - 1, 2):
                        out[r + r0, _first_at(xs[t], x0, h, sx) : _first_at(xs[t + 1], x0, h, sx)] = True
        ring0 = ring1
        v0 = v1


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernels on tiny inputs; call once at start-up."""
    line = np.array([0.0, 1.0])
    measure_coverage(line, np.zeros(2), np.zeros(2), swath_rings([(0.0, 0.0), (1.0, 0.0)], 0.5),
                     tool_width_m=0.5)  # fmt: skip


# --------------------------------------------------------------------------- geometry
def tool_line(
    x_m: npt.ArrayLike, y_m: npt.ArrayLike, yaw_rad: npt.ArrayLike, tool_width_m: float, tool_offset_m: float = 0.0
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The tool line's ends at each pose, (ax, ay, bx, by) in the local frame: a on the right, b on the left."""
    x, y, yaw = (np.asarray(v, dtype=np.float64) for v in (x_m, y_m, yaw_rad))
    c, s = np.cos(yaw), np.sin(yaw)
    cx, cy = x + tool_offset_m * c, y + tool_offset_m * s
    half = 0.5 * tool_width_m
    return cx + half * s, cy - half * c, cx - half * s, cy + half * c


def swath_rings(points: Sequence[tuple[float, float]], width_m: float) -> list[Rings]:
    """The `width_m`-wide rectangle along each line between consecutive points (flat caps): a waypoint target."""
    out: list[Rings] = []
    half = 0.5 * width_m
    for (x0, y0), (x1, y1) in itertools.pairwise(points):
        length = math.hypot(x1 - x0, y1 - y0)
        if length <= 1e-9:
            continue  # a waypoint on the previous one: no line to work
        nx, ny = -(y1 - y0) / length * half, (x1 - x0) / length * half
        ring = np.array([[x0 - nx, y0 - ny], [x1 - nx, y1 - ny], [x1 + nx, y1 + ny], [x0 + nx, y0 + ny]])
        out.append((ring,))
    return out


def area_rings(area: WorkArea) -> Rings:
    """A work area as raster rings: its boundary, then its holes."""
    return tuple(np.asarray(r, dtype=np.float64).reshape(-1, 2) for r in (area.boundary, *area.holes))


def geometry_rings(geom: Any) -> list[Rings]:
    """A shapely Polygon or MultiPolygon (or a collection of them) as raster rings; other parts are dropped."""
    if geom.is_empty:
        return []
    kind = geom.geom_type
    if kind == "Polygon":
        return [tuple(np.asarray(r.coords, dtype=np.float64)[:-1, :2] for r in (geom.exterior, *geom.interiors))]
    if kind in ("MultiPolygon", "GeometryCollection"):
        return [r for part in geom.geoms for r in geometry_rings(part)]
    return []


def keep_out_band_m(inflation_radius_m: float, tool_width_m: float) -> float:
    """The band round an obstacle the tool cannot reach while the machine keeps its clearance (module docstring)."""
    return max(0.0, inflation_radius_m - 0.5 * tool_width_m)


def keep_out_rings(obstacles: Sequence[Any], band_m: float) -> list[Rings]:
    """Each obstacle (a shapely geometry) buffered by band_m, as raster rings."""
    out: list[Rings] = []
    for ob in obstacles:
        out.extend(geometry_rings(ob.buffer(band_m, quad_segs=16) if band_m > 0.0 else ob))
    return out


def swept_region(
    x_m: npt.ArrayLike, y_m: npt.ArrayLike, yaw_rad: npt.ArrayLike, *, tool_width_m: float, tool_offset_m: float = 0.0
) -> Any:
    """The worked region as an exact shapely geometry: unary_union of the per-step quads (the raster's check)."""
    import shapely

    ax, ay, bx, by = tool_line(x_m, y_m, yaw_rad, tool_width_m, tool_offset_m)
    ok = np.isfinite(ax) & np.isfinite(ay) & np.isfinite(bx) & np.isfinite(by)
    ax, ay, bx, by = ax[ok], ay[ok], bx[ok], by[ok]
    keep = [0] if ax.size else []
    for i in range(1, ax.size):  # the kernel's rule: a step that moves neither end by MIN_STEP_M is dropped
        j = keep[-1]
        if max(math.hypot(ax[i] - ax[j], ay[i] - ay[j]), math.hypot(bx[i] - bx[j], by[i] - by[j])) >= MIN_STEP_M:
            keep.append(i)
    k = np.asarray(keep, dtype=np.int64)
    if k.size < 2:
        return shapely.Polygon()
    a, b = np.column_stack((ax[k], ay[k])), np.column_stack((bx[k], by[k]))
    quads = np.stack((a[:-1], b[:-1], b[1:], a[1:], a[:-1]), axis=1)
    polys = shapely.polygons(quads)
    bad = ~shapely.is_valid(polys)
    polys[bad] = shapely.make_valid(polys[bad])  # a self-crossing quad: its two triangles
    return shapely.unary_union(polys)


# --------------------------------------------------------------------------- measurement
@dataclass(frozen=True)
class CoverageMap:
    """The rasters behind the figures, in the raster's frame: the local frame rotated by rotation_rad
    (`lattice_rotation_rad`). Cell (r, c) is the square of side cell_m whose lower-left corner lies at
    (origin_x_m + c cell_m, origin_y_m + r cell_m) of that frame."""

    origin_x_m: float
    origin_y_m: float
    cell_m: float
    passes: npt.NDArray[np.uint16]  # distinct passes of the tool over each cell (0: never worked)
    target: npt.NDArray[np.bool_]
    coverable: npt.NDArray[np.bool_]  # target minus keep-outs
    rotation_rad: float = 0.0  # of the raster's rows from the local frame's x (east), CCW

    @property
    def worked(self) -> npt.NDArray[np.bool_]:
        return self.passes > 0

    @property
    def overlap(self) -> npt.NDArray[np.bool_]:
        return self.passes > 1

    @property
    def missed(self) -> npt.NDArray[np.bool_]:
        return self.coverable & (self.passes == 0)

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(x0, x1, y0, y1) m in the raster's frame, as matplotlib's imshow takes it (origin="lower"), to be
        drawn rotated by rotation_rad about the local frame's origin."""
        rows, cols = self.passes.shape
        x0, y0, h = self.origin_x_m, self.origin_y_m, self.cell_m
        return x0, x0 + cols * h, y0, y0 + rows * h

    def corners(self) -> FloatArray:
        """The raster's four corners in the local frame, (4, 2) m."""
        x0, x1, y0, y1 = self.extent
        return _rotated(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]), -self.rotation_rad)

    def cell_of(self, x_m: float, y_m: float) -> tuple[int, int]:
        """The (row, column) holding a point of the local frame (possibly off the raster)."""
        ((u, v),) = _rotated(np.array([[x_m, y_m]]), self.rotation_rad)
        return math.floor((v - self.origin_y_m) / self.cell_m), math.floor((u - self.origin_x_m) / self.cell_m)


@dataclass(frozen=True)
class Coverage:
    """A run's coverage (module docstring): the contract's four figures, the areas behind them and the map."""

    coverage_pct: float | None  # None: nothing coverable
    uncovered_m2: float
    overlap_pct: float | None  # None: nothing worked in the target
    worked_m2: float
    target_m2: float
    coverable_m2: float
    overlap_m2: float
    worked_total_m2: float  # worked anywhere, in the target or not
    tool_travel_m: float
    map: CoverageMap

    def keys(self) -> dict[str, float | None]:
        """The run summary's coverage keys, in the contract's order."""
        return {k: getattr(self, k) for k in COVERAGE_KEYS}


def _packed(polygons: Sequence[Rings]) -> tuple[FloatArray, FloatArray, npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    rings = [np.asarray(r, dtype=np.float64).reshape(-1, 2) for poly in polygons for r in poly]
    if not rings:
        z = np.zeros(0)
        return z, z, np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    v = np.concatenate(rings)
    ring_end = np.cumsum([len(r) for r in rings]).astype(np.int64)
    poly_end = np.cumsum([len(poly) for poly in polygons]).astype(np.int64)
    return np.ascontiguousarray(v[:, 0]), np.ascontiguousarray(v[:, 1]), ring_end, poly_end


GOLDEN_RAD = math.atan(0.5 * (math.sqrt(5.0) - 1.0))  # 31.7 deg: the slope 1/phi, worst approximated by fractions


def lattice_rotation_rad(polygons: Sequence[Rings], xy_path: FloatArray | None = None) -> float:
    """The raster's rotation from the local frame: the targets' main edge direction (length-weighted, modulo
    90 deg; else the path's) lies at GOLDEN_RAD to the raster's rows.

    Sampling at cell centres aliases with a straight edge of rational slope in the raster (an edge along the
    rows, or at 45 deg, keeps one phase along its whole length: up to half a cell per metre of edge, 4 % of a
    1.2 m swath, one way). At a slope of 1/phi, as at phi (the perpendicular edges) and phi^3 (the diagonals),
    the phase spreads as evenly as any slope allows (Weyl's equidistribution; the golden ratio's continued
    fraction is all ones), so the errors along an edge cancel.
    """
    cs = sn = 0.0
    for poly in polygons:
        for ring in poly:
            r = np.asarray(ring, dtype=np.float64).reshape(-1, 2)
            d = np.roll(r, -1, axis=0) - r
            length = np.hypot(d[:, 0], d[:, 1])
            ang = 4.0 * np.arctan2(d[:, 1], d[:, 0])
            cs += float((length * np.cos(ang)).sum())
            sn += float((length * np.sin(ang)).sum())
    if math.hypot(cs, sn) < 1e-9 and xy_path is not None and xy_path.shape[0] > 1:
        d = np.diff(xy_path[np.isfinite(xy_path).all(axis=1)], axis=0)
        ang = 4.0 * np.arctan2(d[:, 1], d[:, 0])
        length = np.hypot(d[:, 0], d[:, 1])
        cs, sn = float((length * np.cos(ang)).sum()), float((length * np.sin(ang)).sum())
    if math.hypot(cs, sn) < 1e-9:
        return 0.0
    return 0.25 * math.atan2(sn, cs) - GOLDEN_RAD


def _rotated(xy: FloatArray, theta_rad: float) -> FloatArray:
    """Points of the local frame in the raster's frame (rotated by -theta)."""
    c, s = math.cos(theta_rad), math.sin(theta_rad)
    return np.column_stack((c * xy[:, 0] + s * xy[:, 1], -s * xy[:, 0] + c * xy[:, 1]))


def centres(origin_m: float, n: int, cell_m: float) -> FloatArray:
    """Where each of n rows (columns) from origin_m is sampled: its centre."""
    return origin_m + (np.arange(n, dtype=np.float64) + 0.5) * cell_m


def rasterise(polygons: Sequence[Rings], origin_x_m: float, origin_y_m: float, cell_m: float,
              shape: tuple[int, int]) -> npt.NDArray[np.bool_]:  # fmt: skip
    """The cells whose centres lie inside any of the polygons (holes cut out); all in the raster's frame."""
    out = np.zeros(shape, dtype=bool)
    vx, vy, ring_end, poly_end = _packed(polygons)
    if vx.size:
        sx, sy = centres(origin_x_m, shape[1], cell_m), centres(origin_y_m, shape[0], cell_m)
        _fill_polygons(vx, vy, ring_end, poly_end, origin_x_m, origin_y_m, cell_m, sx, sy, out)
    return out


def _extent(lo: FloatArray, hi: FloatArray, h: float) -> tuple[float, float, int, int]:
    """Raster origin on a multiple of the cell side with a cell of margin, and the columns and rows that reach
    past `hi`."""
    x0, y0 = ((math.floor(float(v) / h) - 1) * h for v in lo)
    return x0, y0, math.ceil((float(hi[0]) - x0) / h) + 1, math.ceil((float(hi[1]) - y0) / h) + 1


def measure_coverage(
    x_m: npt.ArrayLike,
    y_m: npt.ArrayLike,
    yaw_rad: npt.ArrayLike,
    target: Sequence[Rings],
    keep_outs: Sequence[Rings] = (),
    *,
    tool_width_m: float,
    tool_offset_m: float = 0.0,
    cell_m: float = CELL_M,
    rework_after_m: float | None = None,
    max_cells: int = MAX_CELLS,
) -> Coverage:
    """Coverage of the target by the tool swept along the poses (x, y, yaw) of a path (module docstring).

    `target` and `keep_outs` are polygons as raster rings (swath_rings, area_rings, keep_out_rings); the
    raster spans both the target and the tool's sweep. `rework_after_m` (default half the tool width) is
    the tool travel after which working a cell again counts as another pass. Non-finite poses are skipped.
    """
    x, y, yaw = (np.ascontiguousarray(v, dtype=np.float64).ravel() for v in (x_m, y_m, yaw_rad))
    if not x.size == y.size == yaw.size:
        raise ValueError(f"x_m, y_m and yaw_rad must have one length, got {x.size}, {y.size}, {yaw.size}")
    if not (math.isfinite(tool_width_m) and tool_width_m > 0.0):
        raise ValueError(f"tool_width_m must be a positive number, got {tool_width_m}")
    if not math.isfinite(tool_offset_m):
        raise ValueError(f"tool_offset_m must be finite, got {tool_offset_m}")
    if not (math.isfinite(cell_m) and cell_m > 0.0):
        raise ValueError(f"cell_m must be a positive number, got {cell_m}")
    rework = 0.5 * tool_width_m if rework_after_m is None else rework_after_m
    if not rework >= 0.0:
        raise ValueError(f"rework_after_m must be >= 0, got {rework_after_m}")
    if max_cells < 1:
        raise ValueError(f"max_cells must be >= 1, got {max_cells}")
    ax, ay, bx, by = tool_line(x, y, yaw, tool_width_m, tool_offset_m)
    theta = lattice_rotation_rad(target, np.column_stack((x, y)))
    a_r, b_r = _rotated(np.column_stack((ax, ay)), theta), _rotated(np.column_stack((bx, by)), theta)
    target = [tuple(_rotated(np.asarray(r, dtype=np.float64).reshape(-1, 2), theta) for r in p) for p in target]
    keep_outs = [tuple(_rotated(np.asarray(r, dtype=np.float64).reshape(-1, 2), theta) for r in p) for p in keep_outs]
    xy = np.concatenate([r for poly in target for r in poly] + [a_r, b_r])
    xy = xy[np.isfinite(xy).all(axis=1)]
    if xy.shape[0] == 0:
        lo = hi = np.zeros(2)
    else:
        lo, hi = xy.min(axis=0), xy.max(axis=0)
    span = hi - lo
    h = max(cell_m, math.sqrt(float(span[0] * span[1]) / max_cells))
    x0, y0, cols, rows = _extent(lo, hi, h)
    while rows * cols > max_cells and rows * cols > 1:  # the margins of a thin extent: coarsen until it fits
        h *= 1.1
        x0, y0, cols, rows = _extent(lo, hi, h)
    shape = (rows, cols)
    passes = np.zeros(shape, dtype=np.uint16)
    last_s = np.zeros(shape, dtype=np.float32)
    sx, sy = centres(x0, cols, h), centres(y0, rows, h)
    travel = 0.0
    if x.size >= 2:
        rax, ray, rbx, rby = (np.ascontiguousarray(v) for v in (a_r[:, 0], a_r[:, 1], b_r[:, 0], b_r[:, 1]))
        travel = _sweep(rax, ray, rbx, rby, x0, y0, h, sx, sy, rework, MIN_STEP_M, passes, last_s)
    tgt = rasterise(target, x0, y0, h, shape)
    coverable = tgt & ~rasterise(keep_outs, x0, y0, h, shape) if keep_outs else tgt
    a = h * h
    worked = passes > 0
    n_coverable = int(np.count_nonzero(coverable))
    n_covered = int(np.count_nonzero(worked & coverable))
    n_worked_target = int(np.count_nonzero(worked & tgt))
    n_overlap = int(np.count_nonzero((passes > 1) & tgt))
    return Coverage(
        coverage_pct=100.0 * n_covered / n_coverable if n_coverable else None,
        uncovered_m2=(n_coverable - n_covered) * a,
        overlap_pct=100.0 * n_overlap / n_worked_target if n_worked_target else None,
        worked_m2=n_worked_target * a,
        target_m2=int(np.count_nonzero(tgt)) * a,
        coverable_m2=n_coverable * a,
        overlap_m2=n_overlap * a,
        worked_total_m2=int(np.count_nonzero(worked)) * a,
        tool_travel_m=float(travel),
        map=CoverageMap(x0, y0, h, passes, tgt, coverable, theta),
    )


def run_coverage(
    x_m: npt.ArrayLike,
    y_m: npt.ArrayLike,
    yaw_rad: npt.ArrayLike,
    *,
    area: WorkArea | None,
    line_xy: Sequence[tuple[float, float]],
    obstacles: Sequence[Any],
    geometry: MachineGeometry,
    grid: GridConfig,
    cell_m: float = CELL_M,
) -> Coverage:
    """A run's coverage by the contract's definition: the area (an area mission) or the swaths along
    `line_xy` (start, then the waypoints), minus the obstacles' keep-outs, worked by the machine's tool."""
    width = geometry.tool_width_m
    target = [area_rings(area)] if area is not None else swath_rings(line_xy, width)
    keep = keep_out_rings(obstacles, keep_out_band_m(grid.inflation_radius_m, width)) if obstacles else []
    return measure_coverage(x_m, y_m, yaw_rad, target, keep, tool_width_m=width, tool_offset_m=geometry.tool_offset_m,
                            cell_m=cell_m)  # fmt: skip
