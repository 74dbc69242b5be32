"""The simulated depth camera (RealSense D435-like): a depth image and the people a detector would find.

Each frame carries
- a depth image of the profile's size (848 x 480 by default), rendered by ray-casting the scene (ground,
  trunks, prisms, people) with the D435's noise, which grows with the square of the range; it is rendered
  lazily, crop by crop, when the people pipeline reads it (a full frame is 407k rays; the pipeline reads a
  few thousand pixels per person), and `full()` renders all of it;
- person silhouettes as a detector would report them: the box of each person's projected cylinder, missed
  when the person is farther than the detector's range, smaller than `min_height_px`, mostly hidden
  behind an obstacle, or by chance (`miss_probability`), and false boxes at `false_rate_hz`.

The noise of a crop is drawn from a generator seeded by the frame's seed and the crop's corners, so the
same crop of the same frame always reads the same, in whatever order the pipeline asks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from forestnav.core.types import CameraFrame, PixelBox
from forestnav.perception.camera import CameraIntrinsics

if TYPE_CHECKING:
    from forestnav.sim.raycast import Scene

PERSON_RADIUS_M = 0.25  # as the LiDAR's ray-cast sees a person
PERSON_HEIGHT_M = 1.75


@dataclass(frozen=True)
class DepthCameraConfig:
    """The simulated D435 and the person detector run on it."""

    rate_hz: float = 15.0  # the D435 streams 848x480 depth at 6/15/30/60/90 fps
    max_range_m: float = 10.0  # the D435's useful depth range (its datasheet: up to 10 m)
    subpixel_px: float = 0.08  # disparity error (1-sigma) behind depth RMS error = z^2 * subpixel / (f * baseline)
    baseline_m: float = 0.050  # the D435's stereo baseline
    detector_range_m: float = 12.0  # silhouettes farther than this are not found
    min_height_px: float = 40.0  # smaller silhouettes are not found
    min_visible_fraction: float = 0.35  # a person hidden behind more than the rest is not found
    miss_probability: float = 0.05  # chance that a visible person is missed on one frame
    false_rate_hz: float = 0.2  # mean rate of false person boxes
    box_jitter_px: float = 3.0  # 1-sigma jitter of each box edge

    def __post_init__(self) -> None:
        if not self.rate_hz > 0.0:
            raise ValueError(f"rate_hz must be positive, got {self.rate_hz}")
        for name in ("max_range_m", "baseline_m", "detector_range_m"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        for name in ("miss_probability", "min_visible_fraction"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)}")
        for name in ("subpixel_px", "min_height_px", "false_rate_hz", "box_jitter_px"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name} must be at least 0, got {getattr(self, name)}")


class SimDepth:
    """A frame's depth image (the `DepthImage` protocol), rendered on demand."""

    def __init__(self, camera: DepthCamera, origin: np.ndarray, rot: np.ndarray, people_xy: np.ndarray,
                 seed: int) -> None:
        self._camera = camera
        self._origin = origin
        self._rot = rot  # world from camera (x forward, y left, z up)
        self._people = people_xy
        self._seed = seed

    @property
    def shape(self) -> tuple[int, int]:
        k = self._camera.intrinsics
        return (k.height_px, k.width_px)

    def crop(self, u0: int, v0: int, u1: int, v1: int) -> np.ndarray:
        h, w = self.shape
        u0, v0, u1, v1 = max(0, u0), max(0, v0), min(w, u1), min(h, v1)
        if u1 <= u0 or v1 <= v0:
            return np.zeros((max(0, v1 - v0), max(0, u1 - u0)), np.float32)
        cam = self._camera
        dirs_cam = cam.pixel_dirs[v0:v1, u0:u1].reshape(-1, 3)  # unit rays, camera frame
        ranges = cam.cast(self._origin, dirs_cam @ self._rot.T, self._people)
        depth = ranges * dirs_cam[:, 0]  # along the optical axis, as a stereo camera reports it
        c = cam.cfg
        valid = np.isfinite(depth) & (depth > 0.0) & (depth <= c.max_range_m)
        rng = np.random.default_rng([self._seed, u0, v0, u1, v1])
        noise = rng.standard_normal(depth.shape[0])  # one draw per pixel: a crop reads the same whatever it holds
        out = np.zeros(depth.shape[0], np.float32)
        d = depth[valid]
        out[valid] = np.maximum(d + d * d * (c.subpixel_px / (cam.fx_px * c.baseline_m)) * noise[valid], 0.0)
        return out.reshape(v1 - v0, u1 - u0)

    def full(self) -> np.ndarray:
        h, w = self.shape
        return self.crop(0, 0, w, h)


class DepthCamera:
    """The simulated camera: `sample()` gives one `CameraFrame` with its depth and silhouettes."""

    def __init__(self, cfg: DepthCameraConfig, intrinsics: CameraIntrinsics, scene: Scene,
                 rng: np.random.Generator) -> None:
        from forestnav.sim import raycast

        self.cfg = cfg
        self.intrinsics = intrinsics
        self.scene = scene
        self._rng = rng
        self._raycast = raycast
        k = intrinsics
        self.fx_px, self.fy_px = k.f_u_px, k.f_v_px
        self.cx_px, self.cy_px = k.c_u_px, k.c_v_px
        w, h = k.width_px, k.height_px
        u, v = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
        d = np.stack([np.ones_like(u), -(u - self.cx_px) / self.fx_px, -(v - self.cy_px) / self.fy_px], axis=-1)
        self.pixel_dirs = d / np.linalg.norm(d, axis=-1, keepdims=True)

    def set_scene(self, scene: Scene) -> None:
        self.scene = scene

    def cast(self, origin: np.ndarray, dirs: np.ndarray, people_xy: np.ndarray) -> np.ndarray:
        return self._raycast.cast_rays(self.scene, origin, np.ascontiguousarray(dirs), people_xy,
                                       self.cfg.max_range_m * 1.5)

    def project(self, rot: np.ndarray, origin: np.ndarray, p_world: np.ndarray) -> tuple[float, float, float]:
        """(u, v, depth) of a world point."""
        x, y, z = rot.T @ (p_world - origin)
        if x <= 1e-6:
            return math.nan, math.nan, float(x)
        return self.cx_px - self.fx_px * y / x, self.cy_px - self.fy_px * z / x, float(x)

    def sample(self, t_s: float, origin: np.ndarray, rot: np.ndarray, people_xy: np.ndarray,
               ground_z: list[float]) -> CameraFrame:
        """The frame at t_s for a camera at `origin` with world-from-camera `rot`; `ground_z` per person."""
        c, rng = self.cfg, self._rng
        h, w = self.intrinsics.shape
        seed = int(rng.integers(0, 2**62))
        depth = SimDepth(self, origin, rot, people_xy, seed)
        boxes: list[PixelBox] = []
        for j in range(len(people_xy)):
            px, py = float(people_xy[j, 0]), float(people_xy[j, 1])
            lost = rng.random() < c.miss_probability  # drawn for every person: the stream does not depend on the scene
            jitter = rng.standard_normal(4) * c.box_jitter_px
            if lost:
                continue
            box = self._silhouette(rot, origin, px, py, ground_z[j], w, h)
            if box is None:
                continue
            u0, v0, u1, v1, dist = box
            if dist > c.detector_range_m or v1 - v0 < c.min_height_px:
                continue
            if self._visible_fraction(origin, px, py, ground_z[j], dist, people_xy) < c.min_visible_fraction:
                continue
            boxes.append(PixelBox(float(np.clip(u0 + jitter[0], 0, w)), float(np.clip(v0 + jitter[1], 0, h)),
                                  float(np.clip(u1 + jitter[2], 0, w)), float(np.clip(v1 + jitter[3], 0, h)),
                                  0.9))
        if rng.random() < c.false_rate_hz / c.rate_hz:  # a false box: a person-sized box anywhere in the image
            r = rng.uniform(3.0, c.detector_range_m)
            bh = min(h * 0.9, self.fy_px * PERSON_HEIGHT_M / r)
            bw = self.fx_px * 2 * PERSON_RADIUS_M / r
            u = rng.uniform(0.0, w - bw)
            v = rng.uniform(0.0, h - bh)
            boxes.append(PixelBox(float(u), float(v), float(u + bw), float(v + bh), 0.6))
        return CameraFrame(t_s, depth, None, tuple(boxes))

    def _silhouette(self, rot: np.ndarray, origin: np.ndarray, px: float, py: float, gz: float, w: int,
                    h: int) -> tuple[float, float, float, float, float] | None:
        """The clipped image box of a person's cylinder and the distance to its axis (None: not in view)."""
        rel = np.array([px - origin[0], py - origin[1]])
        dist = float(np.hypot(*rel))
        if dist < 0.3:
            return None
        side = np.array([-rel[1], rel[0]]) / dist * PERSON_RADIUS_M
        near = -rel / dist * PERSON_RADIUS_M  # the face towards the camera: the top and bottom edges nearest it
        us, vs = [], []
        for dz in (0.0, PERSON_HEIGHT_M):
            for ox, oy in ((side[0], side[1]), (-side[0], -side[1]), (near[0], near[1])):
                u, v, x = self.project(rot, origin, np.array([px + ox, py + oy, gz + dz]))
                if not x > 0.1:
                    return None
                us.append(u)
                vs.append(v)
        u0, u1, v0, v1 = min(us), max(us), min(vs), max(vs)
        if u1 <= 0 or u0 >= w or v1 <= 0 or v0 >= h:
            return None
        if (min(u1, w) - max(u0, 0.0)) < 0.5 * (u1 - u0):
            return None  # mostly outside the image: a detector does not find half a person
        return max(u0, 0.0), max(v0, 0.0), min(u1, float(w)), min(v1, float(h)), dist

    def _visible_fraction(self, origin: np.ndarray, px: float, py: float, gz: float, dist: float,
                          people_xy: np.ndarray) -> float:
        """The share of rays towards points on the person's axis that reach the person first."""
        heights = gz + np.linspace(0.15, PERSON_HEIGHT_M - 0.1, 7)
        targets = np.stack([np.full(7, px), np.full(7, py), heights], axis=1)
        d = targets - origin
        n = np.linalg.norm(d, axis=1)
        ranges = self.cast(origin, d / n[:, None], people_xy)
        return float(np.mean(ranges >= n - PERSON_RADIUS_M - 0.05))
