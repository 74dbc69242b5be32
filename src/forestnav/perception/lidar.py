"""LiDAR point cloud to obstacle boxes: levelling, self-crop, ground removal, range-adaptive clustering,
oriented boxes and M-of-N tracking, with counters and per-scan timing.

The thesis ran the ROS package `adaptive_clustering` (Yan, Duckett & Bellotto 2020, Autonomous Robots 44) on a
Velodyne VLP-16; `CloudPipeline` is this project's replacement (see the modules of `forestnav.perception` for the
sources of each step).

Frames: a `PointCloud` is in the sensor frame (x forward, y left, z up). The pipeline turns it into the
gravity-levelled sensor frame: the same origin and the same heading (the horizontal projection of the sensor's
x axis), z against gravity. Rotations follow `forestnav.sim.lidar.sensor_pose` (REP 103, right-handed: positive
pitch is nose down, positive roll left side up): level <- body is Ry(pitch) Rx(roll) and body <- sensor is the
mount's Rz(yaw) Ry(pitch) Rx(roll). Boxes come out in the levelled sensor frame, which is what the navigator takes
as LiDAR boxes (x forward, y left about the sensor). The ground is found in the data, so the mount's `up_m` is not
used.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field, fields
from typing import Any

import numba
import numpy as np
import numpy.typing as npt

from forestnav.config.mounts import SensorMount
from forestnav.core.types import ObstacleBoxes, PointCloud, Pose2D
from forestnav.perception import boxes as box_mod
from forestnav.perception import clustering, ground
from forestnav.perception.config import CloudConfig  # in a module without numba: the profile loads it
from forestnav.perception.tracking import BoxTracker

REJECT_REASONS = ("not_a_cloud", "bad_time", "xyz_shape", "xyz_dtype", "xyz_non_finite", "ring_shape",
                  "ring_dtype", "intensity_shape", "bad_pose", "bad_attitude")


def _rz(a: float) -> npt.NDArray[np.float64]:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _ry(a: float) -> npt.NDArray[np.float64]:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rx(a: float) -> npt.NDArray[np.float64]:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def levelling_rotation(mount: SensorMount, roll_rad: float = 0.0, pitch_rad: float = 0.0) -> npt.NDArray[np.float64]:
    """3 x 3 rotation from the sensor frame into the gravity-levelled sensor frame (same heading).

    The sensor's attitude in a yaw-free level frame is M = Ry(pitch) Rx(roll) Rz(my) Ry(mp) Rx(mr); written as
    Rz(psi) Ry(theta) Rx(phi), its heading psi is kept and Ry(theta) Rx(phi) is the levelling."""
    m = _ry(pitch_rad) @ _rx(roll_rad) @ _rz(mount.yaw_rad) @ _ry(mount.pitch_rad) @ _rx(mount.roll_rad)
    theta = -math.asin(max(-1.0, min(1.0, float(m[2, 0]))))
    phi = math.atan2(float(m[2, 1]), float(m[2, 2]))
    return _ry(theta) @ _rx(phi)


@numba.njit(cache=True, nogil=True)
def _level_crop_kernel(xyz: npt.NDArray[Any], rot: npt.NDArray[np.float64], r_min: float, r_max: float,
                       fwd: float, left: float, cy: float, sy: float, half_l: float,
                       half_w: float) -> tuple[npt.NDArray[np.float64], bool]:
    """(the kept points, levelled; whether every input coordinate is finite)."""
    n = xyz.shape[0]
    out = np.empty((n, 3))
    m = 0
    finite = True
    r_min2, r_max2 = r_min * r_min, r_max * r_max
    for i in range(n):
        px, py, pz = float(xyz[i, 0]), float(xyz[i, 1]), float(xyz[i, 2])
        finite &= math.isfinite(px) and math.isfinite(py) and math.isfinite(pz)
        x = rot[0, 0] * px + rot[0, 1] * py + rot[0, 2] * pz
        y = rot[1, 0] * px + rot[1, 1] * py + rot[1, 2] * pz
        r2 = x * x + y * y
        if r2 < r_min2 or r2 > r_max2:
            continue
        bx = fwd + cy * x - sy * y  # the point in the body frame (horizontal part)
        by = left + sy * x + cy * y
        if abs(bx) <= half_l and abs(by) <= half_w:
            continue
        out[m, 0] = x
        out[m, 1] = y
        out[m, 2] = rot[2, 0] * px + rot[2, 1] * py + rot[2, 2] * pz
        m += 1
    return out[:m], finite  # a view: a copy would cost as much again (and fresh pages)


def _level_crop(xyz_m: npt.NDArray[Any], cfg: CloudConfig, roll_rad: float,
                pitch_rad: float) -> tuple[npt.NDArray[np.float64], bool]:
    """`level_and_crop`, and whether every coordinate of the cloud is finite (checked in the same pass)."""
    m = cfg.mount
    rot = levelling_rotation(m, roll_rad, pitch_rad)
    pts, finite = _level_crop_kernel(np.ascontiguousarray(xyz_m), rot, cfg.min_range_m, cfg.max_range_m, m.fwd_m,
                                     m.left_m, math.cos(m.yaw_rad), math.sin(m.yaw_rad),
                                     0.5 * cfg.machine_length_m + cfg.self_crop_margin_m,
                                     0.5 * cfg.machine_width_m + cfg.self_crop_margin_m)
    return pts, bool(finite)


def level_and_crop(xyz_m: npt.NDArray[Any], cfg: CloudConfig, roll_rad: float = 0.0,
                   pitch_rad: float = 0.0) -> npt.NDArray[np.float64]:
    """(M, 3) float64 points in the levelled sensor frame, without those nearer than min_range_m or farther than
    max_range_m (horizontal) or above the machine's own footprint (grown by self_crop_margin_m)."""
    return _level_crop(xyz_m, cfg, roll_rad, pitch_rad)[0]


def _reject_reason(cloud: Any, sensor_pose: Pose2D | None, roll_rad: float, pitch_rad: float) -> str | None:
    """The first thing wrong with a scan, in the order of REJECT_REASONS; None when nothing is. The xyz values'
    finiteness is left to the levelling kernel, which checks it as it goes, unless a later check fails (the
    reason is then "xyz_non_finite" if they are not)."""
    reason = _reject_reason_but_finite(cloud, sensor_pose, roll_rad, pitch_rad)
    if reason is not None and reason not in _BEFORE_FINITE and not np.isfinite(cloud.xyz_m).all():
        return "xyz_non_finite"
    return reason


_BEFORE_FINITE = ("not_a_cloud", "bad_time", "xyz_shape", "xyz_dtype")


def _reject_reason_but_finite(cloud: Any, sensor_pose: Pose2D | None, roll_rad: float,
                              pitch_rad: float) -> str | None:
    if not isinstance(cloud, PointCloud):
        return "not_a_cloud"
    if not isinstance(cloud.t_s, (int, float)) or not math.isfinite(cloud.t_s):
        return "bad_time"
    xyz = cloud.xyz_m
    if not isinstance(xyz, np.ndarray) or xyz.ndim != 2 or xyz.shape[1] != 3:
        return "xyz_shape"
    if xyz.dtype not in (np.float32, np.float64):
        return "xyz_dtype"
    ring = cloud.ring
    if not isinstance(ring, np.ndarray) or ring.shape != (xyz.shape[0],):
        return "ring_shape"
    if ring.dtype != np.uint8:
        return "ring_dtype"
    if cloud.intensity is not None and (not isinstance(cloud.intensity, np.ndarray)
                                        or cloud.intensity.shape != (xyz.shape[0],)):
        return "intensity_shape"
    if sensor_pose is not None and not (isinstance(sensor_pose, Pose2D) and all(
            math.isfinite(v) for v in (sensor_pose.x_m, sensor_pose.y_m, sensor_pose.yaw_rad))):
        return "bad_pose"
    if not all(isinstance(a, (int, float)) and math.isfinite(a) and abs(a) < 1.2 for a in (roll_rad, pitch_rad)):
        return "bad_attitude"  # 1.2 rad is ~70 deg: the machine would have rolled over long before
    return None


@dataclass
class CloudStats:
    """Counters of a `CloudPipeline` since its last reset."""

    scans: int = 0  # clouds processed (not rejected)
    points_in: int = 0  # points in processed clouds
    points_cropped: int = 0  # dropped by range or as the machine itself
    ground_points: int = 0
    obstacle_points: int = 0  # non-ground points kept for clustering (below max_height_m)
    clusters: int = 0  # clusters kept after the size filter
    clusters_too_small: int = 0
    clusters_too_large: int = 0
    clusters_too_low: int = 0  # kept by size but lower than min_box_height_m
    detections: int = 0  # boxes handed to the tracker
    confirmed_boxes: int = 0  # boxes reported (confirmed tracks)
    rejected: dict[str, int] = field(default_factory=lambda: dict.fromkeys(REJECT_REASONS, 0))


class CloudPipeline:
    """Point cloud -> obstacle boxes, one scan per `process` call. State: the tracker and the counters."""

    def __init__(self, cfg: CloudConfig | None = None) -> None:
        self.cfg = cfg or CloudConfig()
        self.tracker = BoxTracker(self.cfg.tracking)
        self.stats = CloudStats()
        self._durations_s: deque[float] = deque(maxlen=self.cfg.timing_window)
        self.last_heights: npt.NDArray[np.float64] = np.zeros(0)  # height of each box `process` last returned
        self.last_detections: npt.NDArray[np.float64] = np.zeros((0, 5))  # the last scan's boxes before tracking
        self.last_detection_heights: npt.NDArray[np.float64] = np.zeros(0)

    def reset(self) -> None:
        """Forget tracks, counters and timings."""
        self.tracker.reset()
        self.stats = CloudStats()
        self._durations_s.clear()
        self.last_heights = np.zeros(0)
        self.last_detections = np.zeros((0, 5))
        self.last_detection_heights = np.zeros(0)

    def warm_up(self) -> None:
        """Compile (or load from numba's cache) every kernel; call once at start-up, not in a control tick."""
        warm_up()

    def process(self, cloud: PointCloud, sensor_pose: Pose2D | None, roll_rad: float = 0.0,
                pitch_rad: float = 0.0) -> ObstacleBoxes | None:
        """One scan: the confirmed obstacle boxes in the levelled sensor frame (with their heights above the ground,
        also in `last_heights`), or None when the cloud (or the pose or attitude given with it) is malformed: a
        counted rejection (`stats.rejected`), never an error.

        `sensor_pose` is the sensor's 2D pose in the local frame (None before the estimator has one: the tracker
        then works in the sensor frame); `roll_rad`, `pitch_rad` the machine's current attitude."""
        t0 = time.perf_counter()
        reason = _reject_reason(cloud, sensor_pose, roll_rad, pitch_rad)
        if reason is not None:
            self.stats.rejected[reason] += 1
            return None
        xyz = cloud.xyz_m
        pts, finite = _level_crop(xyz, self.cfg, roll_rad, pitch_rad)
        if not finite:
            self.stats.rejected["xyz_non_finite"] += 1
            return None
        st = self.stats
        st.scans += 1
        st.points_in += xyz.shape[0]
        det, det_h, det_ext = self._detect_levelled(xyz.shape[0], pts)
        self.last_detections, self.last_detection_heights = det, det_h
        out, hts = self.tracker.update(float(cloud.t_s), det, det_h, sensor_pose,
                                       instant=det_ext >= self.cfg.instant_extent_m)
        self.last_heights = hts
        st.confirmed_boxes += out.shape[0]
        result = ObstacleBoxes(float(cloud.t_s), box_mod.to_obstacle_boxes(out), tuple(float(h) for h in hts))
        self._durations_s.append(time.perf_counter() - t0)
        return result

    def detect(self, xyz_m: npt.NDArray[Any], roll_rad: float = 0.0,
               pitch_rad: float = 0.0) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """One scan's boxes ((K, 5), levelled sensor frame) and heights before tracking, from (N, 3) float32 or
        float64 points in the sensor frame; counts into `stats`."""
        det, hts, _ = self._detect(xyz_m, roll_rad, pitch_rad)
        return det, hts

    def _detect(self, xyz_m: npt.NDArray[Any], roll_rad: float,
                pitch_rad: float) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        return self._detect_levelled(xyz_m.shape[0], level_and_crop(xyz_m, self.cfg, roll_rad, pitch_rad))

    def _detect_levelled(self, n_in: int, pts: npt.NDArray[np.float64]
                         ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        cfg, st = self.cfg, self.stats
        st.points_cropped += int(n_in - pts.shape[0])
        if pts.shape[0] == 0:
            return np.zeros((0, 5)), np.zeros(0), np.zeros(0)
        obs_pts, obs_g, n_ground = ground.split_obstacles(
            pts, threshold_m=cfg.ground_threshold_m, max_height_m=cfg.max_height_m, cell_m=cfg.ground_cell_m,
            half_extent_m=cfg.max_range_m, max_slope_rad=cfg.max_slope_rad, seed_tol_m=cfg.ground_seed_tol_m,
            cone_cells=cfg.ground_cone_cells, fit_cells=cfg.ground_fit_cells, plane_tol_m=cfg.ground_plane_tol_m,
            band_m=cfg.ground_band_m)
        st.ground_points += n_ground
        st.obstacle_points += obs_pts.shape[0]
        cl = clustering.cluster_points(obs_pts, voxel_m=cfg.voxel_m, tol_xy_min_m=cfg.tol_xy_min_m,
                                       tol_xy_per_m=cfg.tol_xy_per_m, tol_z_min_m=cfg.tol_z_min_m,
                                       tol_z_per_m=cfg.tol_z_per_m, min_points=cfg.min_cluster_points,
                                       max_points=cfg.max_cluster_points, near_points_m=cfg.near_points_m)
        st.clusters += cl.n_clusters
        st.clusters_too_small += cl.n_too_small
        st.clusters_too_large += cl.n_too_large
        bx, hts, ext = box_mod.cluster_boxes(obs_pts, obs_g, cl.labels, cl.n_clusters,
                                             min_size_m=cfg.min_box_size_m)
        tall = hts >= cfg.min_box_height_m
        st.clusters_too_low += int(tall.size - np.count_nonzero(tall))
        st.detections += int(np.count_nonzero(tall))
        return bx[tall], hts[tall], ext[tall]

    def summary(self) -> dict[str, Any]:
        """Counters plus the processing time per scan (p50/p99/max in ms over the last `timing_window` scans)."""
        st = self.stats
        d = {f.name: getattr(st, f.name) for f in fields(st)}
        d["rejected"] = dict(st.rejected)
        d["ghosts_dropped"] = self.tracker.ghosts_dropped
        d["tracks_lost"] = self.tracker.confirmed_lost
        d["tracker_resets"] = self.tracker.resets
        if self._durations_s:
            ms = np.asarray(self._durations_s) * 1e3
            d["time_ms"] = {"p50": float(np.percentile(ms, 50)), "p99": float(np.percentile(ms, 99)),
                            "max": float(ms.max()), "scans": int(ms.size)}
        else:
            d["time_ms"] = {"p50": math.nan, "p99": math.nan, "max": math.nan, "scans": 0}
        return d


def warm_up() -> None:
    """Compile (or load from numba's cache) the levelling, ground, clustering and box kernels."""
    for dtype in (np.float32, np.float64):
        level_and_crop(np.array([[3.0, 0.0, -1.0], [0.0, 0.0, -1.0]], dtype=dtype), CloudConfig(), 0.01, 0.02)
    ground.warm_up()
    clustering.warm_up()
    box_mod.warm_up()
