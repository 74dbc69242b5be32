"""The LiDAR pipeline's settings (`CloudConfig`), apart from its numba kernels: the machine profile loads them
(its `perception.lidar` section) without compiling or importing anything heavy."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from forestnav.config.mounts import Mounts, SensorMount
from forestnav.perception.tracking import TrackerConfig


@dataclass(frozen=True)
class CloudConfig:
    """Settings of `CloudPipeline`; lengths in metres, angles in radians, sizes in points."""

    mount: SensorMount = field(default_factory=lambda: Mounts().lidar)  # the LiDAR in the body frame
    # the machine's own footprint (body frame, centred on the reference point); points above it are the machine
    machine_length_m: float = 2.0
    machine_width_m: float = 1.4
    self_crop_margin_m: float = 0.15  # added on every side of the footprint (mirrors, hoses, the mount itself)
    min_range_m: float = 0.5  # horizontal range below which points are dropped (the VLP-16 blind zone)
    max_range_m: float = 30.0  # horizontal range beyond which points are dropped (sparse, and beyond any plan)
    # ground removal (forestnav.perception.ground)
    ground_cell_m: float = 0.5  # cell side of the lowest-point grid
    ground_threshold_m: float = 0.15  # a point this far above the local ground plane is an obstacle point
    max_slope_rad: float = math.radians(30.0)  # steepest terrain expected (the thesis machine drives <= 25 deg)
    ground_cone_cells: int = 2  # neighbourhood radius (cells) of the slope-cone seed test
    ground_seed_tol_m: float = 0.05  # slack of the slope-cone test (range noise)
    ground_fit_cells: int = 6  # largest neighbourhood radius (cells) of a cell's ground plane fit
    ground_plane_tol_m: float = 0.1  # a seed this far above the plane of the seeds about it is an object's face
    ground_band_m: float = 0.75  # seeds within this range of a tested seed are left out of its test plane
    max_height_m: float = 3.0  # points higher above the ground are ignored (canopy, branches over the machine)
    # clustering (forestnav.perception.clustering)
    voxel_m: float = 0.15  # points are merged into voxels of this side before clustering (their centroids)
    tol_xy_min_m: float = 0.25  # horizontal joining distance near the sensor ...
    tol_xy_per_m: float = 0.015  # ... growing with range r as tol_xy_per_m * r (m per m)
    tol_z_min_m: float = 0.5  # vertical joining distance near the sensor ...
    tol_z_per_m: float = 0.12  # ... growing as tol_z_per_m * r: VLP-16 rings are 2 deg = 0.035 m per m apart, and a
    # column must hold together across two lost rings (3 x 0.035 = 0.105 m per m: dropouts, a branch in front)
    min_cluster_points: int = 3  # smaller clusters are noise (a trunk seen through a gap may be one column)
    near_points_m: float = 24.0  # a cluster at range r needs at least this / r points: one column of returns over
    # 0.85 m of a vertical surface (rings 2 deg apart); dust about the machine returns a few scattered points
    max_cluster_points: int = 20000  # larger clusters are a ground-removal failure, not an obstacle
    # boxes (forestnav.perception.boxes)
    min_box_size_m: float = 0.1  # a box side is at least this (a single column of returns has zero width)
    min_box_height_m: float = 0.3  # clusters lower than this above the ground are dropped (ground clutter)
    instant_extent_m: float = 1.5  # a cluster whose returns span this much height is a standing object (a trunk
    # seen through a gap), never dust or noise: reported on its first scan, without M-of-N confirmation (inf: off)
    # tracking (forestnav.perception.tracking)
    tracking: TrackerConfig = field(default_factory=TrackerConfig)
    timing_window: int = 10000  # scans whose processing times are kept for the p50/p99 summary

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, (int, float)) and not math.isfinite(v) and f.name != "instant_extent_m":
                raise ValueError(f"CloudConfig.{f.name} must be finite, got {v!r}")
        m = self.mount
        for name in ("fwd_m", "left_m", "up_m", "roll_rad", "pitch_rad", "yaw_rad"):
            if not math.isfinite(getattr(m, name)):
                raise ValueError(f"CloudConfig.mount.{name} must be finite, got {getattr(m, name)!r}")
        positive = ("machine_length_m", "machine_width_m", "max_range_m", "ground_cell_m", "max_height_m",
                    "voxel_m", "tol_xy_min_m", "tol_z_min_m")
        for name in positive:
            if getattr(self, name) <= 0.0:
                raise ValueError(f"CloudConfig.{name} must be > 0, got {getattr(self, name)}")
        non_negative = ("self_crop_margin_m", "min_range_m", "ground_threshold_m", "ground_seed_tol_m",
                        "ground_plane_tol_m", "ground_band_m", "tol_xy_per_m", "tol_z_per_m", "min_box_size_m",
                        "min_box_height_m", "near_points_m")
        for name in non_negative:
            if getattr(self, name) < 0.0:
                raise ValueError(f"CloudConfig.{name} must be >= 0, got {getattr(self, name)}")
        if not self.instant_extent_m > 0.0:
            raise ValueError(f"CloudConfig.instant_extent_m must be > 0 (inf: off), got {self.instant_extent_m}")
        if self.min_range_m >= self.max_range_m:
            raise ValueError(f"CloudConfig.min_range_m ({self.min_range_m}) must be below max_range_m "
                             f"({self.max_range_m})")
        if not 0.0 < self.max_slope_rad < 0.5 * math.pi:
            raise ValueError(f"CloudConfig.max_slope_rad must be in (0, pi/2), got {self.max_slope_rad}")
        for name in ("ground_cone_cells", "ground_fit_cells"):
            if getattr(self, name) < 1:
                raise ValueError(f"CloudConfig.{name} must be >= 1, got {getattr(self, name)}")
        if self.max_range_m / self.ground_cell_m > 500:
            raise ValueError(f"CloudConfig: max_range_m / ground_cell_m = {self.max_range_m / self.ground_cell_m:.0f}"
                             "; at most 500 (the ground grid is a dense square of 2 max_range_m a side)")
        if self.ground_threshold_m >= self.max_height_m:
            raise ValueError(f"CloudConfig.ground_threshold_m ({self.ground_threshold_m}) must be below "
                             f"max_height_m ({self.max_height_m})")
        if not 1 <= self.min_cluster_points <= self.max_cluster_points:
            raise ValueError(f"CloudConfig: need 1 <= min_cluster_points <= max_cluster_points, got "
                             f"{self.min_cluster_points}, {self.max_cluster_points}")
        if self.timing_window < 1:
            raise ValueError(f"CloudConfig.timing_window must be >= 1, got {self.timing_window}")
