"""Coverage passes for an area: headland rings, swaths at an angle, cells, turns and transits (pure functions).

The stages are Fields2Cover's (Mier, Valente, de Bruin 2023, "Fields2Cover: An open-source coverage path
planning library for unmanned agricultural vehicles", IEEE RA-L 8(4)); the planning logic is ours:

1. **Work region** = area − keep-outs: the holes, keep-out polygons (not worked: cut out like holes) and big
   obstacles, buffered so that the machine's reference point keeps `obstacle_clearance_m` from them.
2. **Headland**: n rings; ring k is the tool's centre line (k + ½)·s inside the work region's edges
   (s = H / n ≤ tool width), so the rings cover the headland of width H. `headland_m=None` (auto): the
   smallest n for which every swath-end turn fits (`_auto_rings`).
3. **Swaths**: lines at the angle, spaced at most one tool width, clipped to the inner region (the work
   region shrunk by H); each end extended so that the tool-wide band reaches the inner edge.
4. **Angle auto**: brute force over 1° steps, refined at 0.1° and 0.01° (F2C's BruteForce steps at 1°),
   each angle costed from an exact scan-line count of the swaths in numpy (`swath_cost`): fewest swaths
   (turns), ties broken by the region's width across the swaths; or the shortest path.
5. **Cells**: swaths chained line to line while the chain neither splits nor merges (the boustrophedon
   cell decomposition of Choset & Pignon 1998), entered greedily (nearest entry first).
6. **Order in a cell**: boustrophedon (adjacent swaths in turn) or snake (every other swath out, the rest
   back, as F2C's SnakeOrder, so that each turn spans two swaths).
7. **Turns for a tracked machine**: pivot turns. The reference point drives a pass, pivots, drives a short
   leg to the next pass's start and pivots again. The tool is `tool_offset_m` ahead of the reference
   point, so the reference runs the tool's path shifted back along the heading; the next pass's start is
   trimmed just enough that the reference stays inside the area (its centre `tool_width_m / 2` in), the
   tool within `tool_overhang_m` of the area and each pivot's swept disc within the geofence. With
   `turn_radius_m > 0` (a machine that should not pivot): U turns, or loop (omega) turns when the passes
   are closer than two radii.
8. **Transits** between rings and cells: shortest paths inside the area (a visibility graph on the
   region's reflex vertices, Lozano-Pérez & Wesley 1979).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from itertools import pairwise
from typing import Any

import numpy as np
import numpy.typing as npt
import shapely
import shapely.ops
from shapely import affinity
from shapely.geometry import LineString, Point, Polygon
from shapely.geometry.polygon import orient

from forestnav.config.mission import WorkArea
from forestnav.control.common import MotionConfig
from forestnav.core.errors import ForestnavError

ORDERS = ("boustrophedon", "snake")
OBJECTIVES = ("turns", "length")
Pt = tuple[float, float]
FloatArray = npt.NDArray[np.float64]

EPS_M = 1e-3  # geometric slack: a point on a region's edge counts as inside
SAMPLE_M = 0.05  # spacing of the points checked along an extension or a turn
TRIM_STEP_M = 0.1  # a next pass's start moves forward by this much per try
MIN_PASS_M = 0.2  # a pass shorter than this is dropped (the headland rings cover such slivers)
ARC_STEP_RAD = math.radians(3.5)  # a loop turn's chords: below the navigator's 4 deg align tolerance
PIVOT_ARC_STEP_RAD = math.radians(10.0)  # the tool's arc in a pivot is checked at this spacing
MITRE_LIMIT = 3.0  # inward offsets keep sharp corners up to this ratio, then bevel


class PlanError(ForestnavError):
    """An area that cannot be planned with these options: the option (key) and what is wrong."""

    def __init__(self, key: str, problem: str) -> None:
        self.key = key
        self.problem = problem
        super().__init__(f"{key}: {problem}" if key else problem)


@dataclass(frozen=True)
class CoverageConfig:
    """How to cover an area; lengths in metres, the machine's shape from its profile."""

    tool_width_m: float
    tool_offset_m: float = 0.0  # tool's centre line ahead (+) of the reference point (MachineGeometry)
    headland_m: float | None = None  # None: auto, as wide as the turns need
    angle_deg: float | None = None  # swath direction, CCW from east; None: auto
    order: str = "boustrophedon"
    objective: str = "turns"  # angle auto: fewest turns, or the shortest path ("length")
    turn_radius_m: float = 0.0  # 0: pivot turns; > 0: U or loop turns of this radius
    machine_length_m: float = 2.0
    machine_width_m: float = 1.4
    geofence_margin_m: float = 1.0  # the geofence is the boundary grown by this (the body overhangs at the edge)
    tool_overhang_m: float = 0.25  # how far the tool's centre may reach beyond the area in a turn
    overlap_m: float = 0.1  # neighbouring passes overlap by this much, so tracking error leaves no strip between
    obstacle_clearance_m: float = 1.75  # a big obstacle: the reference point keeps this far (grid inflation + a cell)
    spin_clearance_m: float = 1.62  # a pivot needs this much room from its point to a tree's box (supervisor's spin)
    keep_out_band_m: float = 0.9  # coverable area: obstacles and trees grown by this are out of the tool's reach
    max_rings: int = 8  # auto headland: give up beyond this many rings
    motion: MotionConfig = field(default_factory=MotionConfig)  # for the time estimate and the pivot tolerance

    def __post_init__(self) -> None:
        for name in ("tool_width_m", "machine_length_m", "machine_width_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"{name} must be a positive number, got {v}")
        for name in ("geofence_margin_m", "tool_overhang_m", "obstacle_clearance_m", "keep_out_band_m",
                     "turn_radius_m", "spin_clearance_m"):  # fmt: skip
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be a number >= 0, got {v}")
        if not (math.isfinite(self.overlap_m) and 0.0 <= self.overlap_m < 0.5 * self.tool_width_m):
            raise ValueError(f"overlap_m must be in [0, tool_width_m / 2), got {self.overlap_m}")
        if not math.isfinite(self.tool_offset_m):
            raise ValueError(f"tool_offset_m must be finite, got {self.tool_offset_m}")
        if self.headland_m is not None and not (math.isfinite(self.headland_m) and self.headland_m >= 0.0):
            raise ValueError(f"headland_m must be a number >= 0 (or auto), got {self.headland_m}")
        if self.angle_deg is not None and not math.isfinite(self.angle_deg):
            raise ValueError(f"angle_deg must be a finite number (or auto), got {self.angle_deg}")
        if self.order not in ORDERS:
            raise ValueError(f"order must be one of {', '.join(ORDERS)}, got {self.order!r}")
        if self.objective not in OBJECTIVES:
            raise ValueError(f"objective must be one of {', '.join(OBJECTIVES)}, got {self.objective!r}")
        if self.max_rings < 1:
            raise ValueError(f"max_rings must be >= 1, got {self.max_rings}")

    @property
    def pivot_radius_m(self) -> float:
        """Radius of the disc the machine sweeps pivoting on its reference point: body corners or tool tips."""
        body = math.hypot(0.5 * self.machine_length_m, 0.5 * self.machine_width_m)
        return max(body, math.hypot(self.tool_offset_m, 0.5 * self.tool_width_m))


@dataclass(frozen=True)
class Leg:
    """A stretch of the reference point's path: a pass (`ring`, `swath`), a `turn` or a `transit`."""

    kind: str
    points: tuple[Pt, ...]


@dataclass(frozen=True)
class CoveragePlan:
    """The passes as a mission: waypoints (the reference point's path), its legs, the geofence and a summary."""

    waypoints: tuple[Pt, ...]
    legs: tuple[Leg, ...]
    geofence: tuple[Pt, ...]
    area: WorkArea  # what is to be worked: the area minus the keep-out polygons
    angle_deg: float
    headland_m: float
    summary: dict[str, Any]


# --------------------------------------------------------------------------------------------- entry point


def plan_coverage(
    area: WorkArea | Polygon,
    cfg: CoverageConfig,
    *,
    keep_out: Sequence[Any] = (),
    obstacles: Sequence[Any] = (),
    trees: Sequence[tuple[float, float, float]] = (),
    start_xy: Pt | None = None,
) -> CoveragePlan:
    """Plan the passes that cover `area` (module docstring).

    `keep_out`: polygons (shapely, or rings of (x, y)) not to be worked, cut out like holes. `obstacles`:
    shapely geometries of big physical obstacles, planned round at `obstacle_clearance_m`. `trees`:
    (x, y, radius) of small obstacles, left to avoidance while driving (they only shrink the coverable
    area). `start_xy`: where the machine starts (the plan then begins with a transit from there).
    """
    poly = area.polygon() if isinstance(area, WorkArea) else area
    if not (poly.is_valid and poly.area > 0.0):
        raise PlanError("area", "not a valid polygon with an area")
    kept = _keep_out_union(keep_out)
    worked_area = poly.difference(kept) if kept is not None else poly
    if worked_area.geom_type != "Polygon":
        parts = len(getattr(worked_area, "geoms", ()))
        raise PlanError("keep_out", f"the keep-outs split the area into {parts} parts: plan each part on its own")
    ctx = _Context(poly, worked_area, obstacles, cfg, trees)
    if cfg.headland_m is None:
        result = _auto_rings(ctx, start_xy)
    else:
        half_ov = 0.5 * cfg.overlap_m
        rings = max(0, math.ceil((cfg.headland_m - half_ov) / (cfg.tool_width_m - cfg.overlap_m) - 1e-9))
        result = _plan_with(ctx, rings, cfg.headland_m, start_xy)
        if result.infeasible_turns:
            raise PlanError(
                "headland_m", f"{cfg.headland_m:g} m leaves no room for {result.infeasible_turns} of the machine's"
                f" turns (its reference point goes {abs(cfg.tool_offset_m):g} m past a pass's end, and it sweeps a"
                f" {ctx.pivot_r:.2f} m circle pivoting): give a wider headland, or auto",
            )
    return _finish(ctx, result, trees, start_xy)


def to_mission(
    plan: CoveragePlan,
    *,
    name: str,
    datum: Pt,
    has_datum: bool,
    description: str = "",
    source: str = "<plan-area>",
) -> Any:
    """The plan as a MissionPlan: its waypoints, the geofence and the work area."""
    from forestnav.config.mission import MissionPlan

    return MissionPlan(
        name=name, waypoints=plan.waypoints, datum=datum, geofence=plan.geofence, description=description,
        source=source, has_datum=has_datum, area=plan.area,
    )  # fmt: skip


def config_for(profile: Any, tool_width_m: float | None = None, **options: Any) -> CoverageConfig:
    """A CoverageConfig for a machine profile: its footprint, tool (width unless given, and offset), the
    clearance its planner keeps from obstacles (grid inflation radius plus one cell) and its motion limits."""
    geo = profile.geometry
    grid = profile.grid_config()
    width = geo.tool_width_m if tool_width_m is None else tool_width_m
    inflation = grid.inflation_radius_m
    # the supervisor lets the machine turn in place only with its corners' circle plus spin_margin_m clear
    spin = math.hypot(0.5 * geo.length_m, 0.5 * geo.width_m) + profile.safety.spin_margin_m + 0.1
    return CoverageConfig(
        tool_width_m=width, tool_offset_m=geo.tool_offset_m, machine_length_m=geo.length_m,
        machine_width_m=geo.width_m, obstacle_clearance_m=inflation + grid.resolution_m, spin_clearance_m=spin,
        # forestnav.coverage.measure.keep_out_band_m's band (not imported: it would load numba for a plan)
        keep_out_band_m=max(0.0, inflation - 0.5 * width), motion=profile.motion,
        **{"overlap_m": min(0.1, 0.25 * width), **options},
    )  # fmt: skip


# --------------------------------------------------------------------------------------------- context


class _Context:
    """The regions every stage checks against, prepared once; the router is built on first use."""

    def __init__(
        self, poly: Polygon, worked_area: Polygon, obstacles: Sequence[Any], cfg: CoverageConfig,
        trees: Sequence[tuple[float, float, float]] = (),
    ) -> None:  # fmt: skip
        w = cfg.tool_width_m
        # small obstacles: a pivot keeps the supervisor's spin room from a tree's box (half-diagonal r sqrt 2),
        # and a turn's leg the planner's clearance, so that no avoidance manoeuvre is needed at a pass's end
        t = np.asarray(trees, dtype=np.float64).reshape(-1, 3)
        self.tree_xy = t[:, :2]
        self.tree_pivot_m = cfg.spin_clearance_m + math.sqrt(2.0) * t[:, 2]
        self.tree_leg_m = cfg.obstacle_clearance_m + t[:, 2]
        self.cfg = cfg
        self.w = w
        self.step = w - cfg.overlap_m  # spacing of neighbouring passes
        self.off = cfg.tool_offset_m
        self.poly = poly
        self.worked_area = worked_area  # the area minus the keep-out polygons
        blocked = [ob.buffer(max(0.0, cfg.obstacle_clearance_m - 0.5 * w), quad_segs=8) for ob in obstacles]
        work = worked_area.difference(shapely.union_all(blocked)) if blocked else worked_area
        self.work = _polygonal(work)
        self.obstacles = tuple(obstacles)
        self.keep_outs = len(worked_area.interiors) - len(poly.interiors)
        ref = _polygonal(self.work.buffer(-0.5 * w, join_style="mitre", mitre_limit=MITRE_LIMIT))
        if ref.is_empty:
            widest = 2.0 * shapely.maximum_inscribed_circle(self.work, 0.01).length if not self.work.is_empty else 0.0
            raise PlanError(
                "tool_width_m", f"{w:g} m is wider than the area (the widest circle that fits in it is {widest:.2f} m"
                " across): give a narrower tool, or a larger area",
            )
        self.ref = ref  # where the reference point may go: its tool's centre w/2 inside the edges
        self.ref_chk = ref.buffer(EPS_M)
        self.work_chk = self.work.buffer(EPS_M)
        self.tool_ok = self.work.buffer(max(cfg.tool_overhang_m, EPS_M))
        self.pivot_r = cfg.pivot_radius_m
        # the body and the tool overhang the edge at a ring pass or pivot: the geofence allows for it
        self.margin = max(cfg.geofence_margin_m, self.pivot_r - 0.5 * w + 0.1)
        self.fence = Polygon(poly.exterior.coords).buffer(self.margin, join_style="mitre", mitre_limit=MITRE_LIMIT)
        self.fence_edge = self.fence.exterior
        for g in (self.ref_chk, self.work_chk, self.tool_ok, self.fence, self.fence_edge):
            shapely.prepare(g)
        self.router = _Router(ref)


def _polygonal(geom: Any) -> Any:
    """Only the polygons of a geometry (a difference or buffer can leave lines and points)."""
    if geom.is_empty or geom.geom_type in ("Polygon", "MultiPolygon"):
        return geom
    parts = [g for g in getattr(geom, "geoms", ()) if g.geom_type in ("Polygon", "MultiPolygon") and g.area > 0]
    return shapely.union_all(parts) if parts else Polygon()


def _keep_out_union(keep_out: Sequence[Any]) -> Any:
    polys = [k if hasattr(k, "geom_type") else Polygon(k) for k in keep_out]
    return shapely.union_all(polys) if polys else None


def _parts(geom: Any) -> list[Polygon]:
    if geom.is_empty:
        return []
    if geom.geom_type == "Polygon":
        return [geom]
    return [g for g in geom.geoms if g.geom_type == "Polygon" and not g.is_empty]


# --------------------------------------------------------------------------------------------- passes


@dataclass(frozen=True)
class _Pass:
    """A straight pass of the tool: its centre from t0 to t1 along the unit heading u."""

    t0: FloatArray
    t1: FloatArray
    u: FloatArray
    kind: str
    cut_m: float = 0.0  # how much was cut off its start (or end) to keep the reference point in its region

    def ref(self, off: float) -> tuple[FloatArray, FloatArray]:
        """The reference point's segment for this pass (the tool `off` ahead of it)."""
        return self.t0 - off * self.u, self.t1 - off * self.u

    @property
    def length(self) -> float:
        return float(np.dot(self.t1 - self.t0, self.u))

    def trimmed(self, s: float) -> _Pass:
        return _Pass(self.t0 + s * self.u, self.t1, self.u, self.kind)


def _xy(p: Any) -> FloatArray:
    return np.asarray(p, dtype=np.float64)


def _inside(prepared: Any, pts: FloatArray) -> npt.NDArray[np.bool_]:
    return np.asarray(shapely.contains_xy(prepared, pts[:, 0], pts[:, 1]), dtype=bool)


def _feasible_run(ok: npt.NDArray[np.bool_], prefer: tuple[int, int]) -> tuple[int, int] | None:
    """The run [i, j] of True values overlapping `prefer` most (inclusive indices), or None."""
    best: tuple[int, int] | None = None
    best_overlap = -1
    i, n = 0, ok.size
    while i < n:
        if not ok[i]:
            i += 1
            continue
        j = i
        while j + 1 < n and ok[j + 1]:
            j += 1
        overlap = min(j, prefer[1]) - max(i, prefer[0])
        if overlap > best_overlap:
            best, best_overlap = (i, j), overlap
        i = j + 1
    return best


def _fit_pass(
    ctx: _Context, p0: FloatArray, p1: FloatArray, kind: str, ext0_m: float, ext1_m: float
) -> _Pass | None:
    """The longest stretch of the line p0 -> p1, extended by up to ext0_m before p0 and ext1_m past p1, on
    which the tool stays in the work region and the reference point in its region; None when no stretch of
    MIN_PASS_M fits."""
    d = p1 - p0
    length = float(np.hypot(*d))
    if length < 1e-9:
        return None
    u = d / length
    taus = np.arange(-ext0_m, length + ext1_m + 0.5 * SAMPLE_M, SAMPLE_M)
    tool = p0 + taus[:, None] * u
    ok = _inside(ctx.work_chk, tool) & _inside(ctx.ref_chk, tool - ctx.off * u)
    i0 = int(np.searchsorted(taus, 0.0))
    i1 = max(i0, int(np.searchsorted(taus, length)) - 1)
    run = _feasible_run(ok, (i0, i1))
    if run is None or taus[run[1]] - taus[run[0]] < MIN_PASS_M:
        return None
    return _Pass(p0 + taus[run[0]] * u, p0 + taus[run[1]] * u, u, kind)


def _fit_swath(ctx: _Context, t0: FloatArray, t1: FloatArray) -> _Pass | None:
    """A swath in one direction, its start (or, for a tool behind the reference, its end) cut back until the
    reference point's stretch beyond the tool lies in its region."""
    d = t1 - t0
    length = float(np.hypot(*d))
    if length < MIN_PASS_M:
        return None
    u = d / length
    span = abs(ctx.off) + ctx.w  # only this far from the pass's ends can the reference leave its region
    taus = np.arange(0.0, min(span, length) + 0.5 * SAMPLE_M, SAMPLE_M)
    if ctx.off >= 0.0:
        ok = _inside(ctx.ref_chk, t0 + taus[:, None] * u - ctx.off * u)
        bad = np.flatnonzero(~ok)
        s0 = float(taus[bad[-1] + 1]) if bad.size and bad[-1] + 1 < taus.size else (0.0 if not bad.size else math.inf)
        out = _Pass(t0 + s0 * u, t1, u, "swath", s0) if s0 < length - MIN_PASS_M else None
    else:
        ok = _inside(ctx.ref_chk, t1 - taus[:, None] * u - ctx.off * u)
        bad = np.flatnonzero(~ok)
        s1 = float(taus[bad[-1] + 1]) if bad.size and bad[-1] + 1 < taus.size else (0.0 if not bad.size else math.inf)
        out = _Pass(t0, t1 - s1 * u, u, "swath", s1) if s1 < length - MIN_PASS_M else None
    if out is None:
        return None
    r0, r1 = out.ref(ctx.off)
    if not ctx.ref_chk.covers(LineString([r0, r1])):
        return None
    clear = _clear_of_trees(ctx, out)
    return _Pass(clear.t0, clear.t1, clear.u, clear.kind, out.cut_m)  # a cut for a tree is not a lack of headland


# --------------------------------------------------------------------------------------------- headland


def _ring_offset(ctx: _Context, k: int, spacing: float) -> float:
    """How far inside the edges ring k's centre line runs: ring 0's tool edge on the edge (spacing = step)."""
    return (k + 0.5) * spacing + 0.5 * ctx.cfg.overlap_m


def _ring_loops(ctx: _Context, rings: int, spacing: float) -> list[tuple[int, bool, FloatArray]]:
    """The ring centre lines: (ring index, around the outer edge?, open (n, 2) vertex array, interior on the left)."""
    out = []
    for k in range(rings):
        g = ctx.work.buffer(-_ring_offset(ctx, k, spacing), join_style="mitre", mitre_limit=MITRE_LIMIT)
        for part in _parts(_polygonal(g)):
            part = orient(part.simplify(0.02), 1.0)
            for ring, outer in ((part.exterior, True), *((r, False) for r in part.interiors)):
                xy = np.asarray(ring.coords, dtype=np.float64)[:-1, :2]
                if len(xy) >= 3:
                    out.append((k, outer, xy))
    return out


def _loop_passes(ctx: _Context, xy: FloatArray, ext_m: float) -> list[_Pass]:
    """A ring's edges as passes, each extended past its corners so that the corners are worked too: at a
    convex corner of the region by up to ext_m (the tool as far as the boundary), at a reflex one by half a
    tool width (the wedge outside the bend)."""
    n = len(xy)
    prev, nxt = np.roll(xy, 1, axis=0), np.roll(xy, -1, axis=0)
    cross = (xy[:, 0] - prev[:, 0]) * (nxt[:, 1] - xy[:, 1]) - (xy[:, 1] - prev[:, 1]) * (nxt[:, 0] - xy[:, 0])
    ext = np.where(cross > 0.0, ext_m, 0.5 * ctx.w)  # interior on the left: a left turn is a convex corner
    out = []
    for i in range(n):
        j = (i + 1) % n
        p = _fit_pass(ctx, xy[i], xy[j], "ring", float(ext[i]), float(ext[j]))
        if p is not None:
            out.append(_clear_of_trees(ctx, p))
    return out


def _pivot_clear(ctx: _Context, pts: FloatArray) -> npt.NDArray[np.bool_]:
    """Which points leave a pivot room from every tree (the supervisor's spin check)."""
    if ctx.tree_xy.size == 0:
        return np.ones(len(pts), dtype=bool)
    d = np.hypot(pts[:, None, 0] - ctx.tree_xy[None, :, 0], pts[:, None, 1] - ctx.tree_xy[None, :, 1])
    return np.asarray((d >= ctx.tree_pivot_m[None, :]).all(axis=1), dtype=bool)


def _clear_of_trees(ctx: _Context, p: _Pass) -> _Pass:
    """The pass with each end moved until the machine can pivot there without a tree in the way (a pivot the
    supervisor refuses would hold the machine there for good): pushed out where the tool and the reference
    point stay in their regions, else pulled in; a pass's middle is left to avoidance while driving."""
    if ctx.tree_xy.size == 0:
        return p
    r0, r1 = p.ref(ctx.off)
    span = 0.5 * p.length
    reach = 2.0 * ctx.cfg.spin_clearance_m  # the farthest an end is pushed out
    moves = []
    for r, u in ((r0, p.u), (r1, -p.u)):
        inward = _first_clear(ctx, r, u, span)
        outward = _first_clear(ctx, r, -u, reach)
        if 0.0 < outward <= inward and math.isfinite(outward) and _extension_ok(ctx, r, -u, outward, p.u):
            moves.append(-outward)
        else:
            moves.append(inward if math.isfinite(inward) else 0.0)
    s0, s1 = moves
    if (s0 == 0.0 and s1 == 0.0) or p.length - s0 - s1 < MIN_PASS_M:
        return p
    return _Pass(p.t0 + s0 * p.u, p.t1 - s1 * p.u, p.u, p.kind, max(p.cut_m, s0, s1))


def _extension_ok(ctx: _Context, r: FloatArray, out: FloatArray, dist: float, u: FloatArray) -> bool:
    """Whether a pass (heading u) may go on `dist` past its end whose reference point is r, outward along
    `out`: the reference point in its region and the tool (`off` ahead along u) in the work region."""
    refs = r + np.arange(0.0, dist + 0.5 * SAMPLE_M, SAMPLE_M)[:, None] * out
    return bool(_inside(ctx.ref_chk, refs).all() and _inside(ctx.work_chk, refs + ctx.off * u).all())


def _first_clear(ctx: _Context, origin: FloatArray, u: FloatArray, span: float) -> float:
    """The least distance along u from origin (within span) at which a pivot has room from every tree; inf if
    none. Each tree rules out an interval of the line (where it is nearer than its pivot room): skip them."""
    rel = ctx.tree_xy - origin
    along = rel @ u
    perp = np.abs(rel[:, 0] * u[1] - rel[:, 1] * u[0])
    need = ctx.tree_pivot_m
    near = (perp < need) & (along + need > 0.0) & (along - need < span)
    if not near.any():
        return 0.0
    h = np.sqrt(need[near] ** 2 - perp[near] ** 2)
    spans = sorted(zip(along[near] - h, along[near] + h, strict=True))
    tau = 0.0
    moved = True
    while moved:
        moved = False
        for a, b in spans:
            if a <= tau < b:
                tau, moved = float(b) + 1e-6, True
    return tau if tau <= span else math.inf


def _near_trees(ctx: _Context, path: list[FloatArray]) -> bool:
    """Whether a polyline passes nearer a tree than the planner's clearance (numpy point-segment distances)."""
    t = ctx.tree_xy
    for a, b in pairwise(path):
        d = b - a
        dd = float(d @ d)
        f = np.clip(((t - a) @ d) / dd, 0.0, 1.0) if dd > 0.0 else np.zeros(len(t))
        dist = np.hypot(*(t - (a + f[:, None] * d)).T)
        if (dist < ctx.tree_leg_m).any():
            return True
    return False


# --------------------------------------------------------------------------------------------- swaths


def _edges(geom: Any) -> FloatArray:
    """Every edge of a polygonal geometry as rows (x0, y0, x1, y1), rings oriented with the interior on the left."""
    rows = []
    for part in _parts(geom):
        part = orient(part, 1.0)
        for ring in (part.exterior, *part.interiors):
            c = np.asarray(ring.coords, dtype=np.float64)[:, :2]
            rows.append(np.hstack((c[:-1], c[1:])))
    return np.vstack(rows) if rows else np.zeros((0, 4))


def _line_offsets(lo: float, hi: float, w: float) -> FloatArray:
    """Swath centre lines across [lo, hi], spaced at most w, the outer ones w/2 inside (one line if it is narrower)."""
    height = hi - lo
    n = max(1, math.ceil(height / w - 1e-9))
    if n == 1:
        return np.array([0.5 * (lo + hi)])
    return lo + 0.5 * w + np.arange(n) * (height - w) / (n - 1)


def swath_cost(edges: FloatArray, angle_rad: float, w: float) -> tuple[int, float, float, int]:
    """(swath count, total swath length m, width across the swaths m, cells) of a region at a swath angle.

    Exact for polygons with holes: each line y = c crosses the oriented edges; the crossings count the
    swaths (two per swath) and the signed sum of their x gives the length inside (x up minus x down). The
    cells are estimated from the swaths per line, as `_cells` chains them: a split adds two, a merge one."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    x0 = c * edges[:, 0] + s * edges[:, 1]
    y0 = -s * edges[:, 0] + c * edges[:, 1]
    x1 = c * edges[:, 2] + s * edges[:, 3]
    y1 = -s * edges[:, 2] + c * edges[:, 3]
    lo, hi = float(min(y0.min(), y1.min())), float(max(y0.max(), y1.max()))
    ys = _line_offsets(lo, hi, w)
    ya, yb = np.minimum(y0, y1)[:, None], np.maximum(y0, y1)[:, None]
    cross = (ya <= ys[None, :]) & (ys[None, :] < yb)
    dy = y1 - y0
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(cross, (ys[None, :] - y0[:, None]) / dy[:, None], 0.0)
    xc = x0[:, None] + t * (x1 - x0)[:, None]
    length = float(np.sum(np.where(cross, np.sign(dy)[:, None] * xc, 0.0)))
    per_line = np.count_nonzero(cross, axis=0) // 2
    d = np.diff(per_line)  # a split ends a cell and starts two; a merge ends two and starts one
    cells = int(per_line[0] + 2 * np.maximum(d, 0).sum() + np.maximum(-d, 0).sum()) if per_line.size else 0
    return int(per_line.sum()), length, hi - lo, cells


CELL_TURNS = 2.0  # angle auto: an extra cell (a transit between cells) costs about as much as two turns


def best_angle_deg(region: Any, w: float, objective: str = "turns") -> float:
    """The swath angle in [0, 180) deg with the fewest turns (swaths, plus CELL_TURNS per extra cell; ties:
    the narrowest width across the swaths) or the shortest path (swaths plus one spacing of turn each);
    1 deg steps, then 0.1 and 0.01 deg about the best. `w` is the spacing of the swaths."""
    edges = _edges(region)
    if edges.size == 0:
        return 0.0

    def cost(a_deg: float) -> tuple[float, float]:
        n, length, width, cells = swath_cost(edges, math.radians(a_deg), w)
        if objective == "turns":
            return n + CELL_TURNS * max(cells - 1, 0), width
        return length + n * w, 0.0

    grid = np.arange(0.0, 180.0, 1.0)
    best = min(grid, key=lambda a: cost(float(a)))
    for step in (0.1, 0.01):
        cands = best + np.arange(-10, 11) * step
        best = min(cands, key=lambda a: cost(float(a)))
    return float(best) % 180.0


def _swaths(ctx: _Context, inner: Any, angle_deg: float) -> list[list[tuple[FloatArray, FloatArray, float, float]]]:
    """The swaths per line, in line order: (tool start, tool end, x0, x1) along +angle, world frame; x0, x1 are
    the centre line's ends in the swath frame (for chaining cells)."""
    if inner.is_empty:
        return []
    w = ctx.w
    rot_inner = affinity.rotate(inner, -angle_deg, origin=(0.0, 0.0))
    rot_limit = affinity.rotate(ctx.ref, -angle_deg, origin=(0.0, 0.0))
    minx, miny, maxx, maxy = rot_inner.bounds
    ys = _line_offsets(miny, maxy, ctx.step)
    lx0, lx1 = minx - 1.0, maxx + 1.0
    lines = shapely.linestrings([[(lx0, y), (lx1, y)] for y in ys])
    cuts = shapely.intersection(lines, rot_inner)
    strips = shapely.intersection(shapely.box(lx0, ys - 0.5 * w, lx1, ys + 0.5 * w), rot_inner)
    limits = shapely.intersection(lines, rot_limit)
    c, s = math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))

    def world(x: float, y: float) -> FloatArray:
        return np.array([c * x - s * y, s * x + c * y])

    out = []
    for y, cut, strip, limit in zip(ys, cuts, strips, limits, strict=True):
        segs = [sg for sg in sorted(_x_spans(cut)) if sg[1] - sg[0] > 1e-6]
        comps = _parts(_polygonal(strip))
        lims = _x_spans(limit)
        # the centre segments whose tool bands share a piece of the inner region: a sliver of it narrower than
        # a swath joins them (a band through a hole's headland), and one swath then runs across
        groups: dict[int, list[tuple[float, float]]] = {}
        for x0, x1 in segs:
            mid = Point(0.5 * (x0 + x1), float(y))
            k = min(range(len(comps)), key=lambda i: comps[i].distance(mid)) if comps else -1
            groups.setdefault(k, []).append((x0, x1))
        row = []
        for k, members in groups.items():
            a, b = (comps[k].bounds[0], comps[k].bounds[2]) if k >= 0 else (members[0][0], members[-1][1])
            lo, hi = members[0][0], members[-1][1]
            whole = [sp for sp in lims if sp[0] - 1e-6 <= lo and hi <= sp[1] + 1e-6]
            spans = [(lo, hi, whole[0])] if whole else [
                (x0, x1, _span_containing(lims, 0.5 * (x0 + x1), (x0, x1))) for x0, x1 in members]  # fmt: skip
            for x0, x1, (la, lb) in spans:
                e0, e1 = min(x0, max(a, la)), max(x1, min(b, lb))
                if e1 - e0 >= MIN_PASS_M:
                    row.append((world(e0, float(y)), world(e1, float(y)), x0, x1))
        out.append(sorted(row, key=lambda r: r[2]))
    return out


def _x_spans(geom: Any) -> list[tuple[float, float]]:
    if geom.is_empty:
        return []
    lines = [geom] if geom.geom_type == "LineString" else [g for g in getattr(geom, "geoms", ()) if
                                                           g.geom_type == "LineString"]  # fmt: skip
    return [(min(g.coords[0][0], g.coords[-1][0]), max(g.coords[0][0], g.coords[-1][0])) for g in lines]


def _span_containing(spans: list[tuple[float, float]], mid: float, default: tuple[float, float]) -> tuple[float, float]:
    best = default
    for a, b in spans:
        if a - 1e-6 <= mid <= b + 1e-6 and (b - a) >= (best[1] - best[0]) - 1e-9:
            best = (a, b)
    return best


def _cells(lines: list[list[tuple[FloatArray, FloatArray, float, float]]]) -> list[list[tuple[FloatArray, FloatArray]]]:
    """Chain the swaths of consecutive lines into cells: a chain goes on while its swath overlaps exactly one
    swath of the next line and that one overlaps only it (boustrophedon decomposition)."""

    def overlap(p: tuple[Any, ...], q: tuple[Any, ...]) -> bool:
        return min(p[3], q[3]) - max(p[2], q[2]) > 1e-6

    cells: list[list[tuple[FloatArray, FloatArray]]] = []
    open_cell: dict[int, int] = {}  # swath index on the previous line -> its cell
    prev: list[tuple[Any, ...]] = []
    for row in lines:
        nxt_open: dict[int, int] = {}
        down = [[i for i, p in enumerate(prev) if overlap(p, q)] for q in row]
        up = [[j for j, q in enumerate(row) if overlap(p, q)] for p in prev]
        for j, q in enumerate(row):
            i = down[j][0] if len(down[j]) == 1 else -1
            if i >= 0 and len(up[i]) == 1 and i in open_cell:
                cell = open_cell[i]
            else:
                cell = len(cells)
                cells.append([])
            cells[cell].append((q[0], q[1]))
            nxt_open[j] = cell
        open_cell, prev = nxt_open, row
    return cells


def _sequence(m: int, order: str) -> list[int]:
    """The order of a cell's swaths: adjacent in turn, or snake (0, 2, 4, ..., then the odd ones back)."""
    if order == "boustrophedon" or m <= 2:
        return list(range(m))
    evens = list(range(0, m, 2))
    odds = [i for i in range(m - 1, 0, -1) if i % 2 == 1]
    return evens + odds


# --------------------------------------------------------------------------------------------- turns


def _unit(a: FloatArray, b: FloatArray) -> FloatArray | None:
    d = b - a
    n = float(np.hypot(*d))
    return d / n if n > 1e-9 else None


def _angle_diff(a: float, b: float) -> float:
    return math.remainder(a - b, 2.0 * math.pi)


def _turn_ok(ctx: _Context, pts: list[FloatArray], u_in: FloatArray, u_out: FloatArray, trees: bool = True) -> bool:
    """A turn (the reference point's polyline from a pass's end to the next pass's start) is drivable: it stays
    in the reference region, the tool within its overhang of the area, and each pivot's disc in the geofence."""
    path = [p for i, p in enumerate(pts) if i == 0 or float(np.hypot(*(p - pts[i - 1]))) > 1e-9]
    if len(path) >= 2 and not ctx.ref_chk.covers(LineString(path)):
        return False
    heads: list[FloatArray] = [u_in]
    tool_pts = []
    for a, b in pairwise(path):
        u = _unit(a, b)
        assert u is not None
        heads.append(u)
        n = max(2, math.ceil(float(np.hypot(*(b - a))) / SAMPLE_M) + 1)
        seg = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
        tool_pts.append(seg + ctx.off * u)
    heads.append(u_out)
    pivots = []
    tol = ctx.cfg.motion.align_tolerance_rad
    for i, p in enumerate(path):
        h_in, h_out = heads[i], heads[i + 1]
        a_in, a_out = math.atan2(h_in[1], h_in[0]), math.atan2(h_out[1], h_out[0])
        turn = _angle_diff(a_out, a_in)
        if abs(turn) <= tol:
            continue
        pivots.append(p)
        k = max(2, math.ceil(abs(turn) / PIVOT_ARC_STEP_RAD) + 1)
        ang = a_in + np.linspace(0.0, turn, k)
        tool_pts.append(p + ctx.off * np.column_stack((np.cos(ang), np.sin(ang))))
    if tool_pts and not _inside(ctx.tool_ok, np.vstack(tool_pts)).all():
        return False
    if pivots:
        piv = np.asarray(pivots)
        pts_geom = shapely.points(piv)
        if not (_inside(ctx.fence, piv).all() and (shapely.distance(pts_geom, ctx.fence_edge) >= ctx.pivot_r).all()):
            return False
        if trees and not _pivot_clear(ctx, piv[1:]).all():  # the first is the last pass's end, cleared already
            return False
    return not (trees and ctx.tree_xy.size and _near_trees(ctx, path))


def _arc(c: FloatArray, r: float, a0: float, a1: float) -> list[FloatArray]:
    """Points on the circle (c, r) from angle a0 to a1 (signed sweep a1 - a0), ARC_STEP_RAD apart, end included."""
    n = max(1, math.ceil(abs(a1 - a0) / ARC_STEP_RAD))
    return [c + r * np.array([math.cos(a), math.sin(a)]) for a in np.linspace(a0, a1, n + 1)[1:]]


def _loop_turn(r1: FloatArray, u: FloatArray, r0: FloatArray, radius: float) -> list[FloatArray] | None:
    """The points between a pass ending at r1 (heading u) and the next starting at r0 (heading -u): straight on
    to where the turn starts, then a U turn (a half circle with a straight between) if the passes are two radii
    apart or more, else a loop (omega) turn of three arcs; None if the next pass does not run back (-u)."""
    n = np.array([-u[1], u[0]])  # left of the pass
    d = r0 - r1
    along, side = float(np.dot(d, u)), float(np.dot(d, n))
    if abs(side) < 1e-6:
        return None
    sgn = 1.0 if side > 0 else -1.0
    nn = sgn * n  # toward the next pass
    base = r1 + max(0.0, along) * u  # turn where the farther of the two ends lies
    pts: list[FloatArray] = [base] if along > 1e-6 else []
    gap = abs(side)
    heading = math.atan2(u[1], u[0])
    if gap >= 2.0 * radius - 1e-9:
        c1 = base + radius * nn
        a_start = heading - sgn * 0.5 * math.pi
        pts += _arc(c1, radius, a_start, a_start + sgn * 0.5 * math.pi)
        c2 = base + (gap - radius) * nn
        pts.append(c2 + radius * u)  # the straight between the quarter circles
        pts += _arc(c2, radius, heading, heading + sgn * 0.5 * math.pi)
    else:
        c1 = base - radius * nn  # first arc away from the next pass
        c3 = base + (gap + radius) * nn
        h = math.sqrt(max(0.0, (2.0 * radius) ** 2 - (0.5 * gap + radius) ** 2))
        c2 = base + 0.5 * gap * nn + h * u
        a1 = heading + sgn * 0.5 * math.pi  # angle of base seen from c1
        t12 = math.atan2(*(c2 - c1)[::-1])  # c1 -> c2: the tangent point lies on this line
        pts += _arc(c1, radius, a1, a1 + _sweep(a1, t12, -sgn))
        a2 = math.atan2(*(c1 - c2)[::-1])
        t23 = math.atan2(*(c3 - c2)[::-1])
        pts += _arc(c2, radius, a2, a2 + _sweep(a2, t23, sgn))
        a3 = math.atan2(*(c2 - c3)[::-1])
        end = math.atan2(*(base + gap * nn - c3)[::-1])
        pts += _arc(c3, radius, a3, a3 + _sweep(a3, end, -sgn))
    if along < -1e-6:
        pts.append(r0)  # the next pass's line continues back to its start
    return pts


def _sweep(a0: float, a1: float, direction: float) -> float:
    """The angle from a0 to a1 turning in `direction` (+1 CCW, -1 CW), in (0, 2 pi]."""
    d = (a1 - a0) % (2.0 * math.pi) if direction > 0 else (a0 - a1) % (2.0 * math.pi)
    d = d if d > 1e-9 else 2.0 * math.pi
    return direction * d


def _connect(ctx: _Context, a: _Pass, b: _Pass, max_trim_m: float) -> tuple[list[FloatArray], _Pass] | None:
    """The turn from pass a's end into pass b, b's start moved forward (by at most max_trim_m) just enough for
    the turn to be drivable: (the points between, b as trimmed), or None when no such start allows it."""
    r1 = a.ref(ctx.off)[1]
    radius = ctx.cfg.turn_radius_m
    max_trim = min(b.length - MIN_PASS_M, max_trim_m)
    # clear of the trees if a start allows it; else the turn as the area allows, left to avoidance
    for trees in (True, False) if ctx.tree_xy.size else (False,):
        s = 0.0
        while s <= max_trim:
            bt = b.trimmed(s) if s > 0.0 else b
            r0 = bt.ref(ctx.off)[0]
            mids: list[FloatArray] | None = []
            if radius > 0.0 and float(np.dot(a.u, b.u)) < -0.99:
                mids = _loop_turn(r1, a.u, r0, radius)
            if mids is not None and _turn_ok(ctx, [r1, *mids, r0], a.u, b.u, trees):
                return mids, bt
            s += TRIM_STEP_M
    return None


# --------------------------------------------------------------------------------------------- transits


def _round_trees(ctx: _Context, path: list[FloatArray]) -> list[FloatArray]:
    """A transit's path bent round the trees it would pass nearer than the planner's clearance, so that the
    planner sees straight lines (a long detour through a wood is where it is likeliest to get stuck): each
    such stretch re-routed in the region minus an octagon round each of those trees."""
    if ctx.tree_xy.size == 0:
        return path
    out = [path[0]]
    grow = 1.0 / math.cos(math.pi / 8.0)  # an octagon's edges as far out as its circle
    for a, b in pairwise(path):
        if not _near_trees(ctx, [a, b]):
            out.append(b)
            continue
        d = b - a
        f = np.clip(((ctx.tree_xy - a) @ d) / max(float(d @ d), 1e-12), 0.0, 1.0)
        dist = np.hypot(*(ctx.tree_xy - (a + f[:, None] * d)).T)
        ends = np.minimum(np.hypot(*(ctx.tree_xy - a).T), np.hypot(*(ctx.tree_xy - b).T))
        near = (dist < ctx.tree_leg_m + 2.0) & (ends > ctx.tree_leg_m * grow + 0.05)  # an end in one: leave it
        discs = [Point(*t).buffer(r * grow, quad_segs=2) for t, r in zip(ctx.tree_xy[near], ctx.tree_leg_m[near],
                                                                         strict=True)]  # fmt: skip
        region = ctx.ref.difference(shapely.union_all(discs)) if discs else ctx.ref
        local = _Router(region).route(a, b) if not region.is_empty else None
        out.extend(local[1:] if local is not None else [b])
    return out


class _Router:
    """Shortest paths inside a region: a visibility graph on its reflex vertices (Lozano-Pérez & Wesley 1979),
    built on the first transit that cannot go straight."""

    def __init__(self, region: Any) -> None:
        self.region = region
        self.check = region.buffer(EPS_M)
        shapely.prepare(self.check)
        self.nodes: FloatArray | None = None
        self.dist: FloatArray | None = None

    def _visible(self, a: FloatArray, b: FloatArray) -> npt.NDArray[np.bool_]:
        lines = shapely.linestrings(np.stack((a, b), axis=1))
        return np.asarray(shapely.covers(self.check, lines), dtype=bool)

    def _build(self) -> None:
        nodes: list[FloatArray] = []
        for part in _parts(self.region):  # its own vertices: a simplified chord would cut into a keep-out
            part = orient(part, 1.0)
            for ring in (part.exterior, *part.interiors):
                c = np.asarray(ring.coords, dtype=np.float64)[:-1, :2]
                prev, nxt = np.roll(c, 1, axis=0), np.roll(c, -1, axis=0)
                cross = (c[:, 0] - prev[:, 0]) * (nxt[:, 1] - c[:, 1]) - (c[:, 1] - prev[:, 1]) * (nxt[:, 0] - c[:, 0])
                nodes.extend(c[cross < 0.0])  # a right turn with the interior on the left: a reflex vertex
        self.nodes = np.asarray(nodes, dtype=np.float64).reshape(-1, 2)
        n = len(self.nodes)
        self.dist = np.full((n, n), np.inf)
        if n >= 2:
            i, j = np.triu_indices(n, 1)
            vis = self._visible(self.nodes[i], self.nodes[j])
            d = np.hypot(*(self.nodes[i] - self.nodes[j]).T)
            self.dist[i[vis], j[vis]] = d[vis]
            self.dist[j[vis], i[vis]] = d[vis]

    def route(self, a: FloatArray, b: FloatArray) -> list[FloatArray] | None:
        """The points from a to b (both included) along the shortest path inside the region, or None."""
        if float(np.hypot(*(b - a))) < 1e-9 or self.check.covers(LineString([a, b])):
            return [a, b]
        if self.nodes is None:
            self._build()
        assert self.nodes is not None and self.dist is not None
        n = len(self.nodes)
        if n == 0:
            return None
        da = np.where(self._visible(np.repeat(a[None], n, 0), self.nodes), np.hypot(*(self.nodes - a).T), np.inf)
        db = np.where(self._visible(self.nodes, np.repeat(b[None], n, 0)), np.hypot(*(self.nodes - b).T), np.inf)
        # Dijkstra over the nodes from a (dense: the graph has tens of nodes)
        best = da.copy()
        prev = np.full(n, -1)
        done = np.zeros(n, dtype=bool)
        while True:
            cand = np.where(done, np.inf, best)
            k = int(np.argmin(cand))
            if not math.isfinite(cand[k]):
                break
            done[k] = True
            alt = best[k] + self.dist[k]
            better = (alt < best) & ~done
            best[better] = alt[better]
            prev[better] = k
        total = best + db
        k = int(np.argmin(total))
        if not math.isfinite(total[k]):
            return None
        chain = []
        while k >= 0:
            chain.append(self.nodes[k])
            k = int(prev[k])
        return [a, *reversed(chain), b]


# --------------------------------------------------------------------------------------------- assembly


@dataclass
class _Result:
    """A plan before its summary: the legs, what was counted on the way, and the numbers of its shape."""

    legs: list[Leg]
    rings: int
    headland_m: float
    angle_deg: float
    swaths: int
    cells: int
    ring_passes: int
    turns: int = 0
    transits: int = 0
    infeasible_turns: int = 0  # swath-end turns that could not be made within the headland (auto: widen it)
    corner_transits: int = 0  # ring corners done by a transit instead of a pivot turn


def _auto_rings(ctx: _Context, start_xy: Pt | None) -> _Result:
    """The fewest headland rings for which every swath-end turn fits (as many passes as the turns need),
    starting from what the reference point's overshoot alone requires."""
    w, cfg = ctx.w, ctx.cfg
    need_m = max(abs(ctx.off) + 0.5 * w + _turn_reach_m(ctx), ctx.pivot_r + abs(ctx.off) - ctx.margin)
    half_ov = 0.5 * cfg.overlap_m
    first = max(1, math.ceil((need_m - half_ov) / ctx.step - 1e-9))
    for rings in range(first, cfg.max_rings + 1):
        try:
            return _plan_with(ctx, rings, rings * ctx.step + half_ov, start_xy, strict=rings < cfg.max_rings)
        except _NoRoom:
            continue
    raise PlanError(
        "headland_m", f"even {cfg.max_rings} headland rings leave no room for the machine's turns: the area is too"
        " narrow for them",
    )


class _NoRoom(Exception):
    """A swath-end turn does not fit the headland being tried (auto headland: try one more ring)."""


def _turn_reach_m(ctx: _Context) -> float:
    """How far past the later of two pass ends a swath-end turn reaches: 0 for a pivot turn; the radius for a
    U turn; the loop's far side for an omega turn (passes closer than two radii)."""
    r = ctx.cfg.turn_radius_m
    if r <= 0.0:
        return 0.0
    gap = ctx.step * (2.0 if ctx.cfg.order == "snake" else 1.0)
    if gap >= 2.0 * r:
        return r
    return math.sqrt(max(0.0, (2.0 * r) ** 2 - (0.5 * gap + r) ** 2)) + r


def _plan_with(ctx: _Context, rings: int, headland_m: float, start_xy: Pt | None, *, strict: bool = False) -> _Result:
    """A plan with this headland; `strict`: raise _NoRoom at the first swath-end turn that does not fit."""
    cfg, w = ctx.cfg, ctx.w
    spacing = max(headland_m - 0.5 * cfg.overlap_m, 0.0) / rings if rings > 0 else ctx.step
    loops = _ring_loops(ctx, rings, spacing) if rings > 0 else []
    inner = _polygonal(ctx.work.buffer(-headland_m, join_style="mitre", mitre_limit=MITRE_LIMIT)) if rings else ctx.work
    if cfg.angle_deg is not None:
        angle = cfg.angle_deg % 180.0
    else:
        angle = best_angle_deg(inner if not inner.is_empty else ctx.work, ctx.step, cfg.objective)
    lines = _swaths(ctx, inner, angle)
    cells = [c for c in _cells(lines) if c]
    result = _Result([], rings, headland_m, angle, sum(len(r) for r in lines), len(cells), len(loops))
    b = _Builder(ctx, result, None if start_xy is None else _xy(start_xy), strict)
    # the outer rings first, outermost in, so that every later turn is made on worked ground; then the rings
    # round the holes and the cells, each the nearest to where the machine is
    outer = sorted((lp for lp in loops if lp[1]), key=lambda lp: lp[0])
    def ext(k: int) -> float:  # far enough for the tool to reach the boundary at a right-angle corner
        return _ring_offset(ctx, k, spacing) + 0.5 * w

    for lp in outer:
        b.loop(_loop_passes(ctx, lp[2], ext(lp[0])))
    # the rings round the holes and the cells in one tour: a hole's rings come when the machine is near it
    hole_rings = [ps for ps in (_loop_passes(ctx, lp[2], ext(lp[0])) for lp in loops if not lp[1]) if ps]
    items: list[tuple[str, list[list[_Pass]]]] = [("ring", [ps[k:] + ps[:k] for k in range(len(ps))])
                                                  for ps in hole_rings]  # fmt: skip
    items += [("cell", o) for o in (_cell_options(ctx, c) for c in cells) if o]
    for kind, passes in _order_cells([o for _, o in items], b.pos, ctx.off, [k for k, _ in items]):
        if kind == "ring":
            b.loop(passes, rotate=False)
        else:
            b.cell(passes)
    return result


def _cell_options(ctx: _Context, cell: list[tuple[FloatArray, FloatArray]]) -> list[list[_Pass]]:
    """The ways through a cell: from its first or its last swath, starting either way along it."""
    m = len(cell)
    seq = _sequence(m, ctx.cfg.order)
    out = []
    for rev in (False, True):
        idx = [m - 1 - i for i in seq] if rev else seq
        for d0 in (1, -1):
            passes = []
            for k, i in enumerate(idx):
                t0, t1 = cell[i]
                fwd = (d0 if k % 2 == 0 else -d0) > 0
                p = _fit_swath(ctx, t0, t1) if fwd else _fit_swath(ctx, t1, t0)
                if p is not None:
                    passes.append(p)
            if passes:
                out.append(passes)
    return out


FULL_ORDER_CELLS = 40  # up to this many cells, every first cell is tried; beyond, only the nearest


def _order_cells(
    options: list[list[list[_Pass]]], start: FloatArray | None, off: float, kinds: list[str]
) -> list[tuple[str, list[_Pass]]]:
    """The items (cells and hole rings) in order, each the way through it, for a short total of (straight-line)
    transits: from each possible first item and way in, the nearest next item each time; the best tour."""
    if not options:
        return []
    n = len(options)
    ways = max(len(o) for o in options)
    entry = np.full((n, ways, 2), np.nan)
    exit_ = np.full((n, ways, 2), np.nan)
    for c, opts in enumerate(options):
        for k, passes in enumerate(opts):
            entry[c, k] = passes[0].ref(off)[0]
            exit_[c, k] = passes[-1].ref(off)[1]

    def tour(c0: int, k0: int) -> tuple[float, list[tuple[int, int]]]:
        total = 0.0 if start is None else float(np.hypot(*(entry[c0, k0] - start)))
        seq = [(c0, k0)]
        left = np.ones(n, dtype=bool)
        left[c0] = False
        cur = exit_[c0, k0]
        while left.any():
            d = np.hypot(entry[..., 0] - cur[0], entry[..., 1] - cur[1])
            d[~left] = np.inf
            d = np.where(np.isnan(d), np.inf, d)
            c, k = np.unravel_index(int(np.argmin(d)), d.shape)
            total += float(d[c, k])
            seq.append((int(c), int(k)))
            left[c] = False
            cur = exit_[c, k]
        return total, seq

    firsts = [(c, k) for c in range(n) for k in range(len(options[c]))]
    if n > FULL_ORDER_CELLS and start is not None:
        firsts = [min(firsts, key=lambda ck: float(np.hypot(*(entry[ck] - start))))]
    elif n > FULL_ORDER_CELLS:
        firsts = firsts[:1]
    best = min((tour(c, k) for c, k in firsts), key=lambda t: t[0])
    return [(kinds[c], options[c][k]) for c, k in best[1]]


class _Builder:
    """Appends passes, turns and transits to a result, tracking where the reference point is."""

    def __init__(self, ctx: _Context, result: _Result, start: FloatArray | None, strict: bool = False) -> None:
        self.ctx = ctx
        self.strict = strict
        self.r = result
        self.pos = start
        self.last: _Pass | None = None

    def _transit(self, to: FloatArray) -> None:
        if self.pos is None:
            self.pos = to
            return
        if float(np.hypot(*(to - self.pos))) < 1e-6:
            return
        lead: list[FloatArray] = []
        if not self.ctx.ref_chk.contains(Point(self.pos)):  # a start off the area: first to its nearest point
            near = shapely.ops.nearest_points(self.ctx.ref, Point(self.pos))[0]
            lead = [self.pos]
            self.pos = np.array([near.x, near.y])
        path = self.ctx.router.route(self.pos, to)
        if path is not None:
            path = _round_trees(self.ctx, path)
        if path is not None and lead:
            path = lead + path
        if path is None:
            raise PlanError(
                "area", f"no path inside the area joins ({self.pos[0]:.1f}, {self.pos[1]:.1f}) to ({to[0]:.1f},"
                f" {to[1]:.1f}) m: the keep-outs or obstacles cut it in parts",
            )
        self.r.legs.append(Leg("transit", tuple(_pt(p) for p in path)))
        self.r.transits += 1
        self.pos = to

    def _pass(self, p: _Pass) -> None:
        r0, r1 = p.ref(self.ctx.off)
        self.r.legs.append(Leg(p.kind, (_pt(r0), _pt(r1))))
        self.pos, self.last = r1, p

    def _follow(self, p: _Pass, *, in_cell: bool) -> None:
        """Pass p after the previous pass: a turn into it if one is drivable, else a transit."""
        prev = self.last
        assert prev is not None
        # a swath's start moves by at most a tool width (a slanted cell edge); a ring corner's as far as it must
        ctx = self.ctx
        trim = ctx.w if in_cell else abs(ctx.off) + 2.0 * ctx.w + 2.0 * ctx.cfg.turn_radius_m
        conn = _connect(ctx, prev, p, trim)
        if conn is None:
            if in_cell and self.strict:
                raise _NoRoom
            if in_cell:
                self.r.infeasible_turns += 1
            else:
                self.r.corner_transits += 1
            self._transit(p.ref(self.ctx.off)[0])
            self._pass(p)
            return
        mids, pt = conn
        r1 = prev.ref(self.ctx.off)[1]
        r0 = pt.ref(self.ctx.off)[0]
        self.r.legs.append(Leg("turn", tuple(_pt(q) for q in (r1, *mids, r0))))
        self.r.turns += 1
        self._pass(pt)

    def loop(self, passes: list[_Pass], rotate: bool = True) -> None:
        """A ring: its edges from the one whose start is nearest (or, rotate False, the first), each corner a
        turn where one is drivable."""
        if not passes:
            return
        k = 0
        pos = self.pos
        if pos is not None and rotate:
            k = min(range(len(passes)), key=lambda i: float(np.hypot(*(passes[i].ref(self.ctx.off)[0] - pos))))
        order = passes[k:] + passes[:k]
        self._transit(order[0].ref(self.ctx.off)[0])
        self._pass(order[0])
        for p in order[1:]:
            self._follow(p, in_cell=False)

    def cell(self, passes: list[_Pass]) -> None:
        if not passes:
            return
        short = sum(1 for p in passes if p.cut_m > self.ctx.w)  # the headland leaves the reference no room
        if short and self.strict:
            raise _NoRoom
        self.r.infeasible_turns += short
        self._transit(passes[0].ref(self.ctx.off)[0])
        self._pass(passes[0])
        for p in passes[1:]:
            self._follow(p, in_cell=True)


def _pt(p: FloatArray) -> Pt:
    return float(p[0]), float(p[1])


# --------------------------------------------------------------------------------------------- summary


def _finish(ctx: _Context, result: _Result, trees: Sequence[tuple[float, float, float]],
            start_xy: Pt | None) -> CoveragePlan:  # fmt: skip
    cfg, w = ctx.cfg, ctx.w
    waypoints: list[Pt] = []
    for leg in result.legs:
        for p in leg.points:
            if waypoints and math.hypot(p[0] - waypoints[-1][0], p[1] - waypoints[-1][1]) < 1e-3:
                continue
            waypoints.append(p)
    if start_xy is not None and waypoints and math.hypot(waypoints[0][0] - start_xy[0],
                                                         waypoints[0][1] - start_xy[1]) < 1e-3:  # fmt: skip
        waypoints.pop(0)  # the mission's first line starts where the machine is
    if not waypoints:
        raise PlanError("area", "nothing to drive: no pass fits in the area")
    path = ([start_xy] if start_xy is not None else []) + waypoints
    total = sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in pairwise(path))
    work_len = sum(math.hypot(lg.points[1][0] - lg.points[0][0], lg.points[1][1] - lg.points[0][1])
                   for lg in result.legs if lg.kind in ("ring", "swath"))  # fmt: skip
    pivots, pivot_rad = _pivots(path, cfg.motion.align_tolerance_rad)
    bands = _tool_bands(path, ctx.off, w)
    coverable = _coverable(ctx, trees)
    covered = shapely.intersection(bands, coverable).area if not coverable.is_empty else 0.0
    predicted = 100.0 * covered / coverable.area if coverable.area > 0 else 0.0
    area_out = WorkArea(
        boundary=tuple((float(x), float(y)) for x, y in ctx.worked_area.exterior.coords[:-1]),
        holes=tuple(tuple((float(x), float(y)) for x, y in r.coords[:-1]) for r in ctx.worked_area.interiors),
    )
    fence = ctx.fence.simplify(0.01)
    geofence = tuple((float(x), float(y)) for x, y in orient(fence, 1.0).exterior.coords[:-1])
    summary: dict[str, Any] = {
        "area_m2": round(ctx.worked_area.area, 2),
        "coverable_m2": round(coverable.area, 2),
        "swaths": result.swaths,
        "cells": result.cells,
        "headland_rings": result.rings,
        "ring_passes": result.ring_passes,
        "headland_m": round(result.headland_m, 3),
        "angle_deg": round(result.angle_deg, 2),
        "order": cfg.order,
        "tool_width_m": w,
        "tool_offset_m": ctx.off,
        "total_length_m": round(total, 2),
        "work_length_m": round(work_len, 2),
        "turn_count": result.turns,
        "transits": result.transits,
        "corner_transits": result.corner_transits,
        "pivots": pivots,
        "waypoints": len(waypoints),
        "predicted_coverage_pct": round(predicted, 2),
        "estimated_time_s": round(_time_s(path, pivot_rad, cfg.motion), 1),
        "trees": len(trees),
        "keep_outs": ctx.keep_outs,
        "obstacles": len(ctx.obstacles),
        "geofence_margin_m": round(ctx.margin, 3),
    }
    return CoveragePlan(tuple(waypoints), tuple(result.legs), geofence, area_out, result.angle_deg,
                        result.headland_m, summary)  # fmt: skip


def _pivots(path: Sequence[Pt], tol_rad: float) -> tuple[int, float]:
    """How many times the navigator turns in place (heading changes above its align tolerance) and by how much."""
    heads = [math.atan2(b[1] - a[1], b[0] - a[0]) for a, b in pairwise(path)
             if math.hypot(b[0] - a[0], b[1] - a[1]) > 1e-9]  # fmt: skip
    turns = [abs(_angle_diff(h1, h0)) for h0, h1 in pairwise(heads)]
    big = [t for t in turns if t > tol_rad]
    return len(big), float(sum(big))


def _tool_bands(path: Sequence[Pt], off: float, w: float) -> Any:
    """The tool-wide band the tool sweeps along each straight of the reference point's path (flat ends)."""
    segs = []
    for a, b in pairwise(path):
        d = math.hypot(b[0] - a[0], b[1] - a[1])
        if d < 1e-9:
            continue
        ux, uy = (b[0] - a[0]) / d, (b[1] - a[1]) / d
        segs.append([(a[0] + off * ux, a[1] + off * uy), (b[0] + off * ux, b[1] + off * uy)])
    if not segs:
        return Polygon()
    return shapely.union_all(shapely.buffer(shapely.linestrings(segs), 0.5 * w, cap_style="flat"))


def _coverable(ctx: _Context, trees: Sequence[tuple[float, float, float]]) -> Any:
    """What should be worked: the area minus keep-outs and each obstacle and tree grown by keep_out_band_m
    (forestnav.coverage.measure's definition, so that the prediction compares with the run's figure)."""
    band = ctx.cfg.keep_out_band_m
    outs = [Point(x, y).buffer(r + band, quad_segs=8) for x, y, r in trees]
    outs += [ob.buffer(band, quad_segs=8) if band > 0 else ob for ob in ctx.obstacles]
    return ctx.worked_area.difference(shapely.union_all(outs)) if outs else ctx.worked_area


def _time_s(path: Sequence[Pt], pivot_rad: float, motion: MotionConfig) -> float:
    """A rough duration: each straight with the navigator's speed profile (ramps at both ends), each pivot at
    the align rate plus a second and a half to settle."""
    total = 0.0
    for a, b in pairwise(path):
        length = math.hypot(b[0] - a[0], b[1] - a[1])
        if length < 1e-9:
            continue
        x = np.linspace(0.0, length, 41)
        cruise = motion.cruise_speed_mps
        up = motion.start_speed_mps + (cruise - motion.start_speed_mps) * x / max(motion.ramp_up_m, 1e-6)
        down = motion.end_speed_mps + (cruise - motion.end_speed_mps) * (length - x) / max(motion.ramp_down_m, 1e-6)
        v = np.minimum(np.minimum(up, down), motion.cruise_speed_mps)
        total += float(np.trapezoid(1.0 / np.maximum(v, 0.05), x))
    rate = max(motion.align_max_yaw_rate_radps, 1e-3)
    pivots, _ = _pivots(path, motion.align_tolerance_rad)
    return total + pivot_rad / rate + 1.5 * pivots
