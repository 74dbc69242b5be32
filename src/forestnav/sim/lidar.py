"""The simulated Velodyne VLP-16 ("Puck"): point clouds ray-cast from the scene, in the sensor frame.

`Vlp16Model.sample` casts the 16 rings x 1800 columns of one 10 Hz turn (`forestnav.sim.raycast`), adds
range noise along each ray, loses a few returns (dropouts), drops what is nearer than the minimum or
beyond the maximum range, and lets airborne dust return early. The scan is taken from one pose: the
machine moves at most ~0.1 m during a turn, which the model ignores (no motion distortion).

Figures from the VLP-16 datasheet (Velodyne Lidar, "VLP-16", 63-9229 Rev-C):
16 channels; vertical field of view 30 deg (+15 to -15) at 2 deg resolution; horizontal resolution
0.1-0.4 deg (0.2 deg at 10 Hz); rotation 5-20 Hz; range up to 100 m; range accuracy +-3 cm (typical).
The VLP-16 user manual (63-9243) notes that returns closer than about 1 m are not reliable: `min_range_m`.

Frames and conventions (`sensor_pose`): world/local ENU; body x forward, y left, z up (REP 103).
world-from-body = Rz(yaw) Ry(pitch) Rx(roll), right-handed, so positive pitch is nose DOWN and positive roll
is the left side UP. This is the convention of `ImuModel.sample` (at rest it reports the specific force
R^T (0, 0, g) = (-g sin(pitch), g sin(roll) cos(pitch), g cos(roll) cos(pitch))) and of
`TerrainConfig.attitude` (its tilts are right-handed rotations about east/north seen in the body axes):
facing up a slope the machine's pitch is negative.
"""

from __future__ import annotations

import functools
import math
from typing import Literal, overload

import numpy as np
import numpy.typing as npt

from forestnav.config.mounts import SensorMount
from forestnav.core.types import PointCloud
from forestnav.sim import raycast
from forestnav.sim.raycast import DUST_LABEL, GROUND_LABEL, PERSON_LABEL_BASE, Scene, scan_pattern
from forestnav.sim.sensors import Vlp16Config  # with the other sensors' settings: a scenario loads it without numba

__all__ = [
    "DUST_LABEL",
    "GROUND_LABEL",
    "PERSON_LABEL_BASE",
    "Vlp16Config",
    "Vlp16Model",
    "bernoulli_indices",
    "ground_plane_under",
    "rotation_zyx",
    "sensor_pose",
]


def rotation_zyx(yaw_rad: float, pitch_rad: float, roll_rad: float) -> npt.NDArray[np.float64]:
    """Rz(yaw) Ry(pitch) Rx(roll), right-handed (REP 103)."""
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def sensor_pose(x_m: float, y_m: float, yaw_rad: float, roll_rad: float, pitch_rad: float, ground_z_m: float,
                mount: SensorMount) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """(origin (3,), R (3, 3) world-from-sensor) of a sensor mounted at `mount` on a machine at (x, y, yaw).

    The body frame's origin is the machine's reference point on the ground (height `ground_z_m`); body
    roll/pitch as in the module docstring (positive pitch: nose down; positive roll: left side up).
    world-from-body = Rz(yaw) Ry(pitch) Rx(roll); body-from-sensor likewise from the mount's angles.
    """
    r_wb = rotation_zyx(yaw_rad, pitch_rad, roll_rad)
    r_bs, offset = _mount_frame(mount.yaw_rad, mount.pitch_rad, mount.roll_rad, mount.fwd_m, mount.left_m, mount.up_m)
    origin = np.array([x_m, y_m, ground_z_m]) + r_wb @ offset
    return origin, r_wb @ r_bs


@functools.lru_cache(maxsize=8)
def _mount_frame(yaw_rad: float, pitch_rad: float, roll_rad: float, fwd_m: float, left_m: float,
                 up_m: float) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """body-from-sensor rotation and the sensor's offset in the body frame: one pair per mount, read-only (the
    simulator asks for them at every scan and frame)."""
    r_bs = rotation_zyx(yaw_rad, pitch_rad, roll_rad)
    offset = np.array([fwd_m, left_m, up_m])
    r_bs.flags.writeable = False
    offset.flags.writeable = False
    return r_bs, offset


def ground_plane_under(x_m: float, y_m: float, yaw_rad: float, roll_rad: float, pitch_rad: float,
                       ground_z_m: float) -> tuple[float, float, float]:
    """(z0, gx, gy) of the plane z = z0 + gx*x + gy*y through (x, y, ground_z) that the machine's tracks lie
    on: its normal is the body z axis. Pass it to `Scene.with_ground` / `Vlp16Model.set_ground`."""
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)  # the third column of rotation_zyx, without the matrix
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    n0, n1, n2 = cy * sp * cr + sy * sr, sy * sp * cr - cy * sr, cp * cr
    if n2 <= 1e-6:
        raise ValueError(f"roll {roll_rad} and pitch {pitch_rad} rad leave no ground plane under the machine")
    gx, gy = -n0 / n2, -n1 / n2
    return float(ground_z_m - gx * x_m - gy * y_m), float(gx), float(gy)


def bernoulli_indices(rng: np.random.Generator, n: int, p: float) -> npt.NDArray[np.int64]:
    """Indices 0..n-1 each chosen independently with probability p, drawn as geometric gaps between
    successes: ~n*p draws instead of n uniforms."""
    if n <= 0 or p <= 0.0:
        return np.zeros(0, dtype=np.int64)
    if p >= 1.0:
        return np.arange(n, dtype=np.int64)
    mean = n * p
    chunk = int(mean + 6.0 * math.sqrt(mean) + 8)  # almost always one chunk reaches past n
    parts: list[npt.NDArray[np.int64]] = []
    last = -1
    while True:
        idx = last + np.cumsum(rng.geometric(p, size=chunk))
        if idx[-1] >= n:
            parts.append(idx[idx < n])
            break
        parts.append(idx)
        last = int(idx[-1])
    out = parts[0] if len(parts) == 1 else np.concatenate(parts)
    return out.astype(np.int64, copy=False)


class Vlp16Model:
    """The simulated VLP-16 over a `Scene`; all randomness from `rng` (same seed, same clouds).

    One `sample` per turn (every 1 / rate_hz s). The ground plane under the machine is set with
    `set_ground` (or by passing a scene already `with_ground`). After `raycast.warm_up()` a scan costs
    ~0.4 ms on scenarios/complex.yaml and ~0.8 ms among 300 trunks (benchmarks/sim_sensors.py); a sensor
    inside a shape's bounding circle tests that shape on every column (~1 ms for a box).
    """

    def __init__(self, cfg: Vlp16Config, scene: Scene, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.scene = scene
        self._rng = rng
        self.pattern = scan_pattern(list(cfg.elevations_rad), cfg.columns)
        n = self.pattern.size
        self._scratch = (np.empty(n), np.empty(n, dtype=np.int32))
        self._no_idx = np.zeros(0, dtype=np.int64)
        self._no_r = np.zeros(0)

    @property
    def rays_per_scan(self) -> int:
        return self.pattern.size

    def set_ground(self, z0_m: float, gx: float, gy: float) -> None:
        """The ground plane z = z0 + gx*x + gy*y (local frame) for the following scans."""
        self.scene = self.scene.with_ground(z0_m, gx, gy)

    @overload
    def sample(self, t_s: float, origin: npt.ArrayLike, R: npt.ArrayLike, people_xy: npt.ArrayLike,
               with_labels: Literal[False] = ...) -> PointCloud: ...

    @overload
    def sample(self, t_s: float, origin: npt.ArrayLike, R: npt.ArrayLike, people_xy: npt.ArrayLike,
               with_labels: Literal[True]) -> tuple[PointCloud, npt.NDArray[np.int32]]: ...

    def sample(self, t_s: float, origin: npt.ArrayLike, R: npt.ArrayLike, people_xy: npt.ArrayLike,
               with_labels: bool = False) -> PointCloud | tuple[PointCloud, npt.NDArray[np.int32]]:
        """One turn from `origin` (3,) with world-from-sensor rotation `R` (3, 3) (see `sensor_pose`); people
        at `people_xy` (M, 2). Points in the sensor frame, column by column, rings ascending within a column.

        With `with_labels` also the truth of each point (int32): -1 ground, -2 dust, k the obstacle
        `world.obstacles[k]`, 1000 + j person j.
        """
        c, rng = self.cfg, self._rng
        ranges, labels = raycast.cast_scan(self.scene, origin, R, self.pattern, people_xy, c.max_range_m,
                                           self._scratch)
        n = len(ranges)
        dust_idx, dust_r = self._no_idx, self._no_r
        if c.dust_probability > 0.0:
            dust_idx = bernoulli_indices(rng, n, c.dust_probability)
            dust_r = rng.uniform(c.dust_range_m[0], c.dust_range_m[1], size=len(dust_idx))
        drop_idx = bernoulli_indices(rng, n, c.dropout_probability) if c.dropout_probability > 0.0 else self._no_idx
        count = raycast.select_returns(ranges, labels, dust_idx, dust_r, drop_idx, c.min_range_m, c.max_range_m)
        noise = rng.standard_normal(count, dtype=np.float32)  # as many normals as there are returns
        p = self.pattern
        xyz, ring, lab = raycast.emit_points(ranges, labels, count, p.cos_az, p.sin_az, p.cos_el, p.sin_el, noise,
                                             c.range_noise_m)
        cloud = PointCloud(t_s=t_s, xyz_m=xyz, ring=ring, intensity=None)
        if with_labels:
            return cloud, lab
        return cloud
