"""LiDAR perception benchmark: simulated VLP-16 clouds to obstacle boxes, forestnav against fixed-radius peers.

    .venv/bin/python benchmarks/perception.py [--scans N] [--seed N] [--slopes 0,10,20,25] [--eps 0.5]
                                              [--trees N] [--dense-trees N] [--dust P] [--no-peers]

Worlds (seeded): trees (radius 0.15-0.5 m, 8 m tall), boxes (0.6-2.5 m long, 0.5-1.5 m tall) and people
walking back and forth, on a ground plane sloping at 0/10/20/25 deg (rising towards 60 deg off the drive
direction, so the scans look up, down and across the slope), with airborne dust about the machine (0.2 % of the
rays return early, 1-4 m out). The machine drives a straight line through a clear corridor at 1 m/s, tilted with
the slope; the simulated VLP-16 (`forestnav.sim.lidar`) gives one cloud per 0.1 s from the profile's LiDAR mount.
An extra dense, flat forest (500 trees) gives clouds nearer the VLP-16's full 28,800 points.

Methods, on the same clouds, all after the same levelling, self-crop and ground removal (`forestnav.perception`;
its time is in every method's figure) and with the same box fitting:
- forestnav: range-adaptive voxel union-find clustering (`forestnav.perception.clustering`), then `BoxTracker`;
- kdtree: scipy `cKDTree.query_pairs(eps)` + `scipy.sparse.csgraph.connected_components` (fixed 3D eps);
- dbscan: sklearn `DBSCAN(eps, min_samples=1)` (the same fixed-eps single linkage);
- open3d `cluster_dbscan` when `import open3d` works (it is not a dependency).
The peers' boxes go through the same tracker (same settings, same instant flag) for their after-tracking figures.

Reported per method: ms per scan from cloud to boxes (p50, p99) and the ratio to forestnav's, the clustering and
box step alone, and forestnav's whole `CloudPipeline.process` (with tracking); points per scan; recall of
obstacles with radius >= 0.3 m within 15 m of the sensor (found: a box centre within max(0.5 m, radius + 0.3 m)
of the obstacle's centre) over the obstacles in sight (>= 5 returns 0.3 m above the ground: no method can find
the others) and over all of them; false boxes per scan (a box whose centre is within that distance of no
obstacle or person) before and after tracking; mean box-centre error of found obstacles (the boxes cover the
visible faces, so a trunk's box centre sits ~r/2 in front of its axis). The first `confirm_window` scans of each
drive are left out of the after-tracking figures (no track can be confirmed yet).

Timing uses time.perf_counter around each method's call on the same cloud, after an untimed warm-up, in one
process; the machine is shared, so compare ratios rather than absolute figures across runs.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree
from sklearn.cluster import DBSCAN

from forestnav.config.profile import Mounts
from forestnav.core.types import PointCloud, Pose2D
from forestnav.perception import boxes as box_mod
from forestnav.perception import clustering
from forestnav.perception import ground as ground_mod
from forestnav.perception.lidar import CloudConfig, CloudPipeline, level_and_crop
from forestnav.perception.lidar import warm_up as perception_warm_up
from forestnav.perception.tracking import BoxTracker
from forestnav.sim import raycast
from forestnav.sim.lidar import PERSON_LABEL_BASE, Vlp16Config, Vlp16Model, sensor_pose
from forestnav.sim.raycast import Scene
from forestnav.sim.world import Obstacle, Person, World, box, circle

F64 = npt.NDArray[np.float64]
RECALL_RADIUS_M = 0.3
RECALL_RANGE_M = 15.0
PERSON_RADIUS_M = 0.25
SPEED_MPS = 1.0
RATE_HZ = 10.0
SLOPE_HEADING_RAD = math.radians(60.0)  # the ground rises towards this heading (the drive heads east, 0)


# --------------------------------------------------------------------------- worlds and drives
def build_world(rng: np.random.Generator, n_trees: int = 45, n_boxes: int = 6, n_people: int = 4) -> World:
    """Trees, boxes and walking people about a clear corridor |y| < 2.5 m along x in [-10, 40] m."""
    placed: list[tuple[float, float, float]] = []  # x, y, bounding radius

    def free(x: float, y: float, r: float) -> bool:
        if abs(y) < 2.5 + r:
            return False
        return all(math.hypot(x - px, y - py) > r + pr + 0.8 for px, py, pr in placed)

    obstacles: list[Obstacle] = []
    attempts = 0

    def budget() -> None:
        nonlocal attempts
        attempts += 1
        if attempts > 200_000:
            raise ValueError(f"cannot place {n_trees} trees and {n_boxes} boxes 0.8 m apart in 50 m x 40 m")

    while len(obstacles) < n_trees:
        budget()
        x, y, r = rng.uniform(-10.0, 40.0), rng.uniform(-20.0, 20.0), rng.uniform(0.15, 0.5)
        if free(x, y, r):
            placed.append((x, y, r))
            obstacles.append(circle(x, y, r))
    while len(obstacles) < n_trees + n_boxes:
        budget()
        x, y = rng.uniform(-10.0, 40.0), rng.uniform(-18.0, 18.0)
        ln, wd = rng.uniform(0.6, 2.5), rng.uniform(0.4, 1.2)
        r = 0.5 * math.hypot(ln, wd)
        if free(x, y, r):
            placed.append((x, y, r))
            obstacles.append(box(x, y, ln, wd, rng.uniform(-math.pi, math.pi), height_m=rng.uniform(0.5, 1.5)))
    people: list[Person] = []
    while len(people) < n_people:
        x0, y0 = rng.uniform(0.0, 30.0), rng.choice([-1.0, 1.0]) * rng.uniform(4.0, 12.0)
        h = rng.uniform(-math.pi, math.pi)
        x1, y1 = x0 + 6.0 * math.cos(h), y0 + 6.0 * math.sin(h)
        if abs(y1) < 3.5 or np.sign(y1) != np.sign(y0):
            continue
        people.append(Person(((x0, y0), (x1, y1)), speed_mps=1.2, loop=True, start_s=0.0))
    return World(obstacles, people)


def plane_attitude(gx: float, gy: float, yaw_rad: float) -> tuple[float, float]:
    """(roll, pitch) of a machine heading `yaw_rad` on the plane of gradient (gx, gy), in the convention of
    `forestnav.sim.lidar` (world-from-body Rz(yaw) Ry(pitch) Rx(roll)): its body z is the plane's normal."""
    n = np.array([-gx, -gy, 1.0]) / math.sqrt(gx * gx + gy * gy + 1.0)
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    a, b, cz = c * n[0] + s * n[1], -s * n[0] + c * n[1], n[2]  # the normal in the heading-aligned level frame
    roll = -math.asin(max(-1.0, min(1.0, b)))
    pitch = math.atan2(a, cz)
    return roll, pitch


@dataclass(frozen=True)
class Scan:
    cloud: PointCloud
    labels: npt.NDArray[np.int32]
    pose: Pose2D  # the sensor's 2D pose (local frame)
    roll_rad: float
    pitch_rad: float
    truth_xy: F64  # (M, 2) obstacle then person centres in the levelled sensor frame
    truth_r: F64  # (M,) radius (bounding radius of boxes, 0.25 m for people)
    truth_label: npt.NDArray[np.int64]  # obstacle index k or PERSON_LABEL_BASE + j
    visible: npt.NDArray[np.bool_]  # (M,) >= 5 returns 0.3 m above the ground


def drive(world: World, slope_deg: float, n_scans: int, rng: np.random.Generator,
          dust_probability: float = 0.002) -> list[Scan]:
    t = math.tan(math.radians(slope_deg))
    gx, gy = t * math.cos(SLOPE_HEADING_RAD), t * math.sin(SLOPE_HEADING_RAD)
    scene = Scene.from_world(world, ground=(0.0, gx, gy))
    model = Vlp16Model(Vlp16Config(dust_probability=dust_probability), scene, rng)
    mount = Mounts().lidar
    yaw = 0.0
    roll, pitch = plane_attitude(gx, gy, yaw)
    obs_xy = np.array([[o.cx_m, o.cy_m] for o in world.obstacles]).reshape(-1, 2)
    obs_r = np.array([o.bound_radius_m for o in world.obstacles])
    scans = []
    for i in range(n_scans):
        t_s = i / RATE_HZ
        x, y = -2.0 + SPEED_MPS * t_s, 0.0
        origin, rot = sensor_pose(x, y, yaw, roll, pitch, gx * x + gy * y, mount)
        people = np.array(world.people_positions(t_s)).reshape(-1, 2)
        cloud, labels = model.sample(t_s, origin, rot, people, with_labels=True)
        pw = cloud.xyz_m.astype(np.float64) @ rot.T + origin
        above = pw[:, 2] - (gx * pw[:, 0] + gy * pw[:, 1]) > 0.3
        truth_w = np.vstack([obs_xy, people])
        truth_label = np.concatenate([np.arange(len(obs_xy)), PERSON_LABEL_BASE + np.arange(len(people))])
        counts = {int(k): int(c) for k, c in zip(*np.unique(labels[above], return_counts=True), strict=True)}
        visible = np.array([counts.get(int(k), 0) >= 5 for k in truth_label], dtype=bool)
        c, s = math.cos(yaw), math.sin(yaw)
        rel = truth_w - origin[:2]
        truth_s = np.column_stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]])
        truth_r = np.concatenate([obs_r, np.full(len(people), PERSON_RADIUS_M)])
        scans.append(Scan(cloud, labels, Pose2D(float(origin[0]), float(origin[1]), yaw), roll, pitch, truth_s,
                          truth_r, truth_label, visible))
    return scans


# --------------------------------------------------------------------------- methods
Front = tuple[F64, F64]  # obstacle points (levelled sensor frame) and the ground height under each
Method = Callable[[CloudConfig, float, F64, F64], tuple[F64, F64, F64]]  # boxes, heights, vertical extents


def shared_front(cfg: CloudConfig, xyz: npt.NDArray[np.float32], roll: float, pitch: float) -> Front:
    """What every method shares: levelling, self-crop, ground removal, height band."""
    pts = level_and_crop(xyz, cfg, roll, pitch)
    g = ground_mod.ground_height(pts, cell_m=cfg.ground_cell_m, half_extent_m=cfg.max_range_m,
                                 max_slope_rad=cfg.max_slope_rad, seed_tol_m=cfg.ground_seed_tol_m,
                                 cone_cells=cfg.ground_cone_cells, fit_cells=cfg.ground_fit_cells,
                                 plane_tol_m=cfg.ground_plane_tol_m, band_m=cfg.ground_band_m)
    h = pts[:, 2] - g
    keep = (h > cfg.ground_threshold_m) & (h <= cfg.max_height_m)
    return pts[keep], g[keep]


def size_filtered(labels: npt.NDArray[np.int64], cfg: CloudConfig) -> tuple[npt.NDArray[np.int32], int]:
    """Labels renumbered 0.. in order of first point, clusters outside the size limits set to -1 (the peers
    get forestnav's fixed minimum, not its range-dependent one)."""
    _, first, inverse, counts = np.unique(labels, return_index=True, return_inverse=True, return_counts=True)
    ok = (counts >= cfg.min_cluster_points) & (counts <= cfg.max_cluster_points)
    order = np.argsort(first[ok], kind="stable")
    new = np.full(len(counts), -1, dtype=np.int32)
    new[np.flatnonzero(ok)[order]] = np.arange(int(ok.sum()), dtype=np.int32)
    return new[inverse], int(ok.sum())


def boxes_of(cfg: CloudConfig, pts: F64, g: F64, labels: npt.NDArray[np.int32], k: int) -> tuple[F64, F64, F64]:
    bx, hts, ext = box_mod.cluster_boxes(pts, g, labels, k, min_size_m=cfg.min_box_size_m)
    tall = hts >= cfg.min_box_height_m
    return bx[tall], hts[tall], ext[tall]


def forestnav_cluster(cfg: CloudConfig, eps: float, pts: F64, g: F64) -> tuple[F64, F64, F64]:
    cl = clustering.cluster_points(pts, voxel_m=cfg.voxel_m, tol_xy_min_m=cfg.tol_xy_min_m,
                                   tol_xy_per_m=cfg.tol_xy_per_m, tol_z_min_m=cfg.tol_z_min_m,
                                   tol_z_per_m=cfg.tol_z_per_m, min_points=cfg.min_cluster_points,
                                   max_points=cfg.max_cluster_points, near_points_m=cfg.near_points_m)
    return boxes_of(cfg, pts, g, cl.labels, cl.n_clusters)


def kdtree_cluster(cfg: CloudConfig, eps: float, pts: F64, g: F64) -> tuple[F64, F64, F64]:
    if len(pts) == 0:
        return np.zeros((0, 5)), np.zeros(0), np.zeros(0)
    pairs = cKDTree(pts).query_pairs(eps, output_type="ndarray")
    n = len(pts)
    graph = coo_matrix((np.ones(len(pairs), dtype=np.int8), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, lab = connected_components(graph, directed=False)
    labels, k = size_filtered(lab, cfg)
    return boxes_of(cfg, pts, g, labels, k)


def dbscan_cluster(cfg: CloudConfig, eps: float, pts: F64, g: F64) -> tuple[F64, F64, F64]:
    if len(pts) == 0:
        return np.zeros((0, 5)), np.zeros(0), np.zeros(0)
    lab = DBSCAN(eps=eps, min_samples=1, algorithm="kd_tree").fit(pts).labels_
    labels, k = size_filtered(lab, cfg)
    return boxes_of(cfg, pts, g, labels, k)


def open3d_method() -> Method | None:
    try:
        import open3d
    except ImportError:
        return None

    def cluster(cfg: CloudConfig, eps: float, pts: F64, g: F64) -> tuple[F64, F64, F64]:
        pc = open3d.geometry.PointCloud(open3d.utility.Vector3dVector(pts))
        lab = np.asarray(pc.cluster_dbscan(eps=eps, min_points=1))
        labels, k = size_filtered(lab, cfg)
        return boxes_of(cfg, pts, g, labels, k)

    return cluster


# --------------------------------------------------------------------------- scoring
@dataclass
class Score:
    scans: int = 0
    tracked_scans: int = 0
    due: int = 0  # obstacle-scans with radius >= 0.3 m within 15 m
    due_visible: int = 0
    found_raw: int = 0
    found_raw_visible: int = 0
    found_trk: int = 0
    found_trk_visible: int = 0
    due_trk: int = 0
    due_trk_visible: int = 0
    false_raw: int = 0
    false_trk: int = 0
    boxes_raw: int = 0
    boxes_trk: int = 0
    centre_err_sum: float = 0.0
    centre_err_n: int = 0

    def add(self, scan: Scan, raw: F64, trk: F64, count_tracked: bool) -> None:
        self.scans += 1
        tol = np.maximum(0.5, scan.truth_r + 0.3)
        rng_m = np.hypot(scan.truth_xy[:, 0], scan.truth_xy[:, 1])
        is_obstacle = scan.truth_label < PERSON_LABEL_BASE
        due = is_obstacle & (scan.truth_r >= RECALL_RADIUS_M) & (rng_m <= RECALL_RANGE_M)
        vis = due & scan.visible
        for bx, raw_pass in ((raw, True), (trk, False)):
            if len(bx):
                d = np.hypot(scan.truth_xy[:, None, 0] - bx[None, :, 0], scan.truth_xy[:, None, 1] - bx[None, :, 1])
                hit = d <= tol[:, None]
                found = hit.any(axis=1)
                false = int((~hit.any(axis=0)).sum())
            else:
                d = np.zeros((len(tol), 0))
                found = np.zeros(len(tol), dtype=bool)
                false = 0
            if raw_pass:
                self.found_raw += int((found & due).sum())
                self.found_raw_visible += int((found & vis).sum())
                self.false_raw += false
                self.boxes_raw += len(bx)
                if len(bx):
                    err = d.min(axis=1)[found & due]
                    self.centre_err_sum += float(err.sum())
                    self.centre_err_n += len(err)
            elif count_tracked:
                self.found_trk += int((found & due).sum())
                self.found_trk_visible += int((found & vis).sum())
                self.false_trk += false
                self.boxes_trk += len(bx)
        self.due += int(due.sum())
        self.due_visible += int(vis.sum())
        if count_tracked:
            self.tracked_scans += 1
            self.due_trk += int(due.sum())
            self.due_trk_visible += int(vis.sum())

    def report(self) -> dict[str, Any]:
        def ratio(a: int, b: int) -> float | None:
            return round(a / b, 4) if b else None

        return {
            "recall_raw_in_sight": ratio(self.found_raw_visible, self.due_visible),
            "recall_tracked_in_sight": ratio(self.found_trk_visible, self.due_trk_visible),
            "recall_raw_all": ratio(self.found_raw, self.due),
            "recall_tracked_all": ratio(self.found_trk, self.due_trk),
            "obstacle_scans_due": self.due,
            "obstacle_scans_in_sight": self.due_visible,
            "false_boxes_per_scan_raw": round(self.false_raw / max(self.scans, 1), 4),
            "false_boxes_per_scan_tracked": round(self.false_trk / max(self.tracked_scans, 1), 4),
            "boxes_per_scan_raw": round(self.boxes_raw / max(self.scans, 1), 2),
            "boxes_per_scan_tracked": round(self.boxes_trk / max(self.tracked_scans, 1), 2),
            "mean_centre_error_m": round(self.centre_err_sum / self.centre_err_n, 4) if self.centre_err_n else None,
        }


def pct(ms: list[float], q: float) -> float:
    return round(float(np.percentile(ms, q)), 3) if ms else math.nan


# --------------------------------------------------------------------------- main
def run_drive(cfg: CloudConfig, scans: list[Scan], methods: dict[str, Method], eps: float, timing: dict[str, Any],
              scores: dict[str, Score], totals: dict[str, Score] | None) -> None:
    """Every method on every scan of one drive; times into `timing`, scores into `scores` (and `totals`)."""
    pipe = CloudPipeline(cfg)
    trackers = {m: BoxTracker(cfg.tracking) for m in methods if m != "forestnav"}
    first = scans[0]  # untimed warm-up on the first cloud (caches, sklearn's first-call overhead)
    front0 = shared_front(cfg, first.cloud.xyz_m, first.roll_rad, first.pitch_rad)
    CloudPipeline(cfg).detect(first.cloud.xyz_m, first.roll_rad, first.pitch_rad)
    for fn in methods.values():
        fn(cfg, eps, *front0)
    for i, sc in enumerate(scans):
        timing["points"].append(len(sc.cloud.xyz_m))
        count_tracked = i >= cfg.tracking.confirm_window
        t0 = time.perf_counter()
        out = pipe.process(sc.cloud, sc.pose, sc.roll_rad, sc.pitch_rad)
        timing["process_ms"].append((time.perf_counter() - t0) * 1e3)
        if out is None:
            raise RuntimeError(f"the pipeline rejected a simulated cloud: {pipe.stats.rejected}")
        trk = np.array([[b.x_m, b.y_m, b.length_m, b.width_m, b.yaw_rad] for b in out.boxes]).reshape(-1, 5)
        t0 = time.perf_counter()
        front = shared_front(cfg, sc.cloud.xyz_m, sc.roll_rad, sc.pitch_rad)
        front_ms = (time.perf_counter() - t0) * 1e3
        timing["front_ms"].append(front_ms)
        timing["obstacle_points"].append(len(front[0]))
        for m, fn in methods.items():
            t0 = time.perf_counter()
            raw_m, h_m, ext_m = fn(cfg, eps, *front)
            ms = (time.perf_counter() - t0) * 1e3
            timing["cluster_ms"][m].append(ms)
            timing["detect_ms"][m].append(front_ms + ms)
            if m == "forestnav":
                raw_m, trk_m = pipe.last_detections, trk  # the pipeline's own boxes (the same as raw_m)
            else:
                trk_m, _ = trackers[m].update(sc.cloud.t_s, raw_m, h_m, sc.pose,
                                              instant=ext_m >= cfg.instant_extent_m)
            scores[m].add(sc, raw_m, trk_m, count_tracked)
            if totals is not None:
                totals[m].add(sc, raw_m, trk_m, count_tracked)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scans", type=int, default=100, help="scans per slope (default 100: 10 s of driving)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--slopes", default="0,10,20,25", help="slopes in degrees, comma separated")
    ap.add_argument("--eps", type=float, default=0.5, help="the peers' fixed clustering distance (m)")
    ap.add_argument("--trees", type=int, default=120, help="trees per world (in 50 m x 40 m)")
    ap.add_argument("--dense-trees", type=int, default=500,
                    help="trees of the extra dense, flat world whose clouds come near a full 28.8k points (0: none)")
    ap.add_argument("--dust", type=float, default=0.002, help="chance per ray of a dust return")
    ap.add_argument("--no-peers", action="store_true", help="forestnav only")
    args = ap.parse_args(argv)
    slopes = [float(s) for s in args.slopes.split(",") if s.strip()]

    cfg = CloudConfig()
    raycast.warm_up()
    perception_warm_up()
    methods: dict[str, Method] = {"forestnav": forestnav_cluster}
    if not args.no_peers:
        methods["kdtree"] = kdtree_cluster
        methods["dbscan"] = dbscan_cluster
        o3d = open3d_method()
        if o3d is not None:
            methods["open3d"] = o3d
    names = list(methods)

    def new_timing() -> dict[str, Any]:
        return {"points": [], "obstacle_points": [], "process_ms": [], "front_ms": [],
                "cluster_ms": {m: [] for m in names}, "detect_ms": {m: [] for m in names}}

    rng = np.random.default_rng(args.seed)
    timing = new_timing()
    totals = {m: Score() for m in names}
    by_slope: dict[str, dict[str, Score]] = {m: {} for m in names}
    for slope in slopes:
        world = build_world(rng, n_trees=args.trees)
        scans = drive(world, slope, args.scans, rng, args.dust)
        scores = {m: Score() for m in names}
        run_drive(cfg, scans, methods, args.eps, timing, scores, totals)
        for m in names:
            by_slope[m][f"{slope:g}"] = scores[m]
    dense_timing = new_timing()
    dense_scores = {m: Score() for m in names}
    if args.dense_trees > 0:
        world = build_world(rng, n_trees=args.dense_trees)
        run_drive(cfg, drive(world, 0.0, max(args.scans // 2, 10), rng, args.dust), methods, args.eps, dense_timing,
                  dense_scores, None)

    def timing_report(tm: dict[str, Any], m: str) -> dict[str, Any]:
        ref = pct(tm["detect_ms"]["forestnav"], 50)
        ref_c = pct(tm["cluster_ms"]["forestnav"], 50)
        d = tm["detect_ms"][m]
        c = tm["cluster_ms"][m]
        out = {"ms_per_scan_p50": pct(d, 50), "ms_per_scan_p99": pct(d, 99),
               "ratio_p50_to_forestnav": round(pct(d, 50) / ref, 2) if ref else None,
               "cluster_and_box_ms_p50": pct(c, 50), "cluster_and_box_ms_p99": pct(c, 99),
               "cluster_ratio_p50_to_forestnav": round(pct(c, 50) / ref_c, 2) if ref_c else None}
        if m == "forestnav":
            out["process_ms_p50"] = pct(tm["process_ms"], 50)
            out["process_ms_p99"] = pct(tm["process_ms"], 99)
        return out

    def points_report(tm: dict[str, Any]) -> dict[str, Any]:
        p = tm["points"]
        return {"points_per_scan_mean": round(float(np.mean(p)), 1), "points_per_scan_max": int(np.max(p)),
                "obstacle_points_per_scan_mean": round(float(np.mean(tm["obstacle_points"])), 1),
                "shared_front_ms_p50": pct(tm["front_ms"], 50)}

    result: dict[str, Any] = {
        "benchmark": "perception",
        "command": " ".join([".venv/bin/python benchmarks/perception.py", *(sys.argv[1:] if argv is None else argv)]),
        "seed": args.seed,
        "slopes_deg": slopes,
        "scans": len(timing["points"]),
        "trees_per_world": args.trees,
        "peer_eps_m": args.eps,
        "dust_probability": args.dust,
        **points_report(timing),
        "targets": {"recall_in_sight_min": 0.99, "false_boxes_per_scan_tracked_max": 0.05,
                    "ms_per_scan_max": 20.0},
        "methods": {m: {**timing_report(timing, m), **totals[m].report(),
                        "by_slope": {k: v.report() for k, v in by_slope[m].items()}} for m in names},
    }
    if args.dense_trees > 0:
        result["dense_forest"] = {
            "trees": args.dense_trees, "scans": len(dense_timing["points"]), **points_report(dense_timing),
            "methods": {m: {**timing_report(dense_timing, m), **dense_scores[m].report()} for m in names},
        }
    if not args.no_peers and "open3d" not in methods:
        result["open3d"] = "not installed (import open3d failed): skipped"
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
