"""Sensor models: GNSS (by fix mode), dual-antenna heading, IMU, magnetometer, LiDAR obstacle boxes, person detections.

Each model is sampled by the runner at its own rate and returns measurement value types
(forestnav.core.types) stamped with the simulation time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from forestnav.core.angles import wrap_pi
from forestnav.core.types import (
    FixMode,
    GnssFix,
    GnssHeading,
    Imu,
    MagField,
    ObstacleBox,
    ObstacleBoxes,
    PersonDetection,
    PersonDetections,
)
from forestnav.geo.frames import LocalFrame, magnetic_north_yaw_rad, reference_to_antenna
from forestnav.sim.camera import DepthCameraConfig
from forestnav.sim.noise import Gaussian, GaussianRows, GaussMarkov, PinkNoise
from forestnav.sim.world import World

LIDAR_MODELS = ("oracle", "vlp16")  # boxes as a clustering node reports them, or a VLP-16's point clouds
CAMERA_MODELS = ("oracle", "d435")  # people as a detector reports them, or a D435's depth frames

GRAVITY_MPS2 = 9.80665


@dataclass(frozen=True)
class GnssNoiseConfig:
    """Error model per fix mode (1-sigma, metres; time constants in seconds)."""

    rtk_fixed_sigma_m: float = 0.015  # white, per axis
    rtk_float_sigma_m: float = 0.10  # white, per axis
    rtk_float_bias_sigma_m: float = 0.35  # slowly wandering bias, per axis
    rtk_float_bias_tau_s: float = 40.0
    single_sigma_m: float = 0.3  # white, per axis
    single_walk_sigma_m: float = 1.5  # random-walk-like wander, per axis
    single_walk_tau_s: float = 120.0


@dataclass(frozen=True)
class ImuConfig:
    """Simulated gyro and accelerometer: rate, noise and biases."""

    rate_hz: float = 100.0
    gyro_noise_radps: float = 0.003  # white, per sample
    gyro_bias_radps: float = 0.004  # 1-sigma of the turn-on bias, per axis
    gyro_bias_walk_radps: float = 0.0005  # wander of the bias (Gauss-Markov sigma)
    accel_noise_mps2: float = 0.05
    accel_bias_mps2: float = 0.05


@dataclass(frozen=True)
class MagConfig:
    """Magnetometer with hard- and soft-iron distortion and pink + white noise (microtesla)."""

    rate_hz: float = 20.0
    field_ut: float = 44.0  # total intensity of the Earth field (Coimbra, about 44 uT)
    inclination_rad: float = math.radians(53.0)  # dip below horizontal
    declination_rad: float = math.radians(-1.5)  # magnetic north east of true north
    hard_iron_ut: tuple[float, float, float] = (12.0, -7.0, 4.0)
    soft_iron: tuple[tuple[float, float, float], ...] = (
        (1.06, 0.03, -0.02),
        (0.03, 0.95, 0.015),
        (-0.02, 0.015, 1.01),
    )
    white_noise_ut: float = 0.4
    pink_noise_ut: float = 0.6


@dataclass(frozen=True)
class Vlp16Config:
    """The simulated VLP-16 (datasheet figures: forestnav.sim.lidar's docstring)."""

    rate_hz: float = 10.0  # rotation rate: 5-20 Hz, 10 Hz by default
    rings: int = 16  # 16 lasers
    elevation_min_deg: float = -15.0  # vertical field of view +-15 deg, 2 deg apart
    elevation_max_deg: float = 15.0
    azimuth_step_deg: float = 0.2  # horizontal resolution at 10 Hz (0.1 deg at 5 Hz .. 0.4 deg at 20 Hz)
    max_range_m: float = 100.0  # "up to 100 m"
    min_range_m: float = 0.9  # nearer returns are not reported (user manual: unreliable below ~1 m)
    range_noise_m: float = 0.02  # 1-sigma for the datasheet's "+-3 cm typical" accuracy
    dropout_probability: float = 0.01  # chance that a return is lost (dark or wet bark, grazing incidence)
    dust_probability: float = 0.0  # chance per ray of an early return off airborne dust
    dust_range_m: tuple[float, float] = (1.0, 4.0)  # dust hangs about the machine

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0.0):
            raise ValueError(f"rate_hz must be positive, got {self.rate_hz}")
        if not (isinstance(self.rings, int) and 1 <= self.rings <= 255):
            raise ValueError(f"rings must be an integer in 1..255 (a uint8 ring index), got {self.rings!r}")
        lo, hi = self.elevation_min_deg, self.elevation_max_deg
        if not (-90.0 < lo <= hi < 90.0) or (self.rings > 1 and lo == hi):
            raise ValueError(
                f"elevations must satisfy -90 < elevation_min_deg < elevation_max_deg < 90, got {lo}, {hi}"
            )
        cols = 360.0 / self.azimuth_step_deg if self.azimuth_step_deg > 0.0 else 0.0
        if not (self.azimuth_step_deg > 0.0 and abs(cols - round(cols)) < 1e-6 and round(cols) >= 1):
            raise ValueError(f"azimuth_step_deg must divide 360 deg, got {self.azimuth_step_deg}")
        if not (0.0 <= self.min_range_m < self.max_range_m and math.isfinite(self.max_range_m)):
            raise ValueError(
                f"ranges must satisfy 0 <= min_range_m < max_range_m < inf, got {self.min_range_m}, {self.max_range_m}"
            )
        if not self.range_noise_m >= 0.0:
            raise ValueError(f"range_noise_m must be at least 0, got {self.range_noise_m}")
        for name in ("dropout_probability", "dust_probability"):
            p = getattr(self, name)
            if not 0.0 <= p <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {p}")
        d0, d1 = self.dust_range_m
        if not (0.0 < d0 <= d1 <= self.max_range_m):
            raise ValueError(f"dust_range_m must satisfy 0 < near <= far <= max_range_m, got {self.dust_range_m}")

    @property
    def columns(self) -> int:
        return round(360.0 / self.azimuth_step_deg)

    @property
    def elevations_rad(self) -> npt.NDArray[np.float64]:
        """Ring elevations, lowest (ring 0) first."""
        return np.radians(np.linspace(self.elevation_min_deg, self.elevation_max_deg, self.rings))


@dataclass(frozen=True)
class LidarConfig:
    """Simulated LiDAR: by default the box oracle (a clustering node's output: rate, range, mount and noise);
    `model: vlp16` gives point clouds instead, which the navigator's perception turns into boxes."""

    model: str = "oracle"  # oracle or vlp16
    vlp16: Vlp16Config = field(default_factory=Vlp16Config)  # the VLP-16's beams, range, noise, dropouts, dust
    rate_hz: float = 10.0
    range_m: float = 15.0
    mount_fwd_m: float = 0.9  # sensor origin in the body frame
    position_noise_m: float = 0.05
    size_noise_m: float = 0.05
    ghost_rate_hz: float = 0.05  # mean rate of ghost boxes (vibration, dust)
    ghost_range_m: float = 12.0

    def __post_init__(self) -> None:
        if self.model not in LIDAR_MODELS:
            raise ValueError(f"model must be one of {', '.join(LIDAR_MODELS)}, got {self.model!r}")


@dataclass(frozen=True)
class PeopleSensorConfig:
    """Simulated people: by default the oracle (a detector's output: rate, range, noise and misses); `model:
    d435` gives depth-camera frames instead, which the navigator's perception turns into people."""

    model: str = "oracle"  # oracle or d435
    d435: DepthCameraConfig = field(default_factory=DepthCameraConfig)  # the camera and its detector's misses
    rate_hz: float = 10.0
    range_m: float = 12.0  # detection range of the depth camera + detector
    position_noise_m: float = 0.1
    miss_probability: float = 0.05  # chance that a person in range is missed on one frame

    def __post_init__(self) -> None:
        if self.model not in CAMERA_MODELS:
            raise ValueError(f"model must be one of {', '.join(CAMERA_MODELS)}, got {self.model!r}")


@dataclass(frozen=True)
class GnssHeadingConfig:
    """Dual-antenna (moving-base) GNSS heading: off unless enabled, so existing scenarios are unchanged."""

    enabled: bool = False
    rate_hz: float = 10.0
    sigma_rad: float = math.radians(0.3)  # white, 1-sigma: a ~1 m baseline in RTK fixed (the EKF assumes 0.5 deg)
    offset_rad: float = 0.0  # yaw of the baseline (primary -> secondary antenna) in the body frame


@dataclass(frozen=True)
class SensorsConfig:
    """Every simulated sensor of the box."""

    gnss_rate_hz: float = 10.0
    antenna_fwd_m: float = -0.6  # antenna lever arm in the body frame (thesis: about 1 m off centre)
    antenna_left_m: float = 0.8
    gnss_noise: GnssNoiseConfig = field(default_factory=GnssNoiseConfig)
    imu: ImuConfig = field(default_factory=ImuConfig)
    mag: MagConfig = field(default_factory=MagConfig)
    lidar: LidarConfig = field(default_factory=LidarConfig)
    people: PeopleSensorConfig = field(default_factory=PeopleSensorConfig)
    gnss_heading: GnssHeadingConfig = field(default_factory=GnssHeadingConfig)


class GnssModel:
    def __init__(self, cfg: SensorsConfig, frame: LocalFrame, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.frame = frame
        g = Gaussian(rng)
        self._g = g
        n = cfg.gnss_noise
        self._float_bias = (
            GaussMarkov(g, n.rtk_float_bias_sigma_m, n.rtk_float_bias_tau_s),
            GaussMarkov(g, n.rtk_float_bias_sigma_m, n.rtk_float_bias_tau_s),
        )
        self._walk = (
            GaussMarkov(g, n.single_walk_sigma_m, n.single_walk_tau_s),
            GaussMarkov(g, n.single_walk_sigma_m, n.single_walk_tau_s),
        )

    def sample(self, t_s: float, dt_s: float, x_m: float, y_m: float, yaw_rad: float, mode: FixMode) -> GnssFix | None:
        n = self.cfg.gnss_noise
        # The error processes run in every mode so a mode change does not reset their history.
        fb, walk = self._float_bias, self._walk
        bx, by = fb[0].step(dt_s), fb[1].step(dt_s)
        wx, wy = walk[0].step(dt_s), walk[1].step(dt_s)
        if mode == FixMode.NONE:
            return None
        ax, ay = reference_to_antenna(x_m, y_m, yaw_rad, self.cfg.antenna_fwd_m, self.cfg.antenna_left_m)
        if mode == FixMode.RTK_FIXED:
            sigma = n.rtk_fixed_sigma_m
            ex, ey = sigma * self._g(), sigma * self._g()
        elif mode == FixMode.RTK_FLOAT:
            sigma = math.hypot(n.rtk_float_sigma_m, n.rtk_float_bias_sigma_m)
            ex, ey = bx + n.rtk_float_sigma_m * self._g(), by + n.rtk_float_sigma_m * self._g()
        else:
            sigma = math.hypot(n.single_sigma_m, n.single_walk_sigma_m)
            ex, ey = wx + n.single_sigma_m * self._g(), wy + n.single_sigma_m * self._g()
        lat, lon = self.frame.to_wgs84(ax + ex, ay + ey)
        return GnssFix(t_s=t_s, lat_deg=lat, lon_deg=lon, alt_m=50.0, mode=mode, h_sigma_m=sigma)


class GnssHeadingModel:
    """A dual-antenna receiver's heading: the baseline's true yaw plus white noise, only in RTK fixed.

    The baseline's heading needs the carrier-phase ambiguities fixed between the two antennas,
    so a receiver gives none in any worse mode. ``sample`` is called as often as the runner
    likes; it reports at ``rate_hz`` (on the grid t0 + k / rate_hz from the first call) and
    returns None in between, when disabled, and when the fix is not RTK fixed.
    """

    def __init__(self, cfg: GnssHeadingConfig, convergence_rad: float, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self._convergence_rad = convergence_rad
        self._g = Gaussian(rng)
        self._t0_s: float | None = None
        self._k = 0  # samples due so far

    def sample(self, t_s: float, yaw_rad: float, mode: FixMode) -> GnssHeading | None:
        """The heading report at t_s, if one is due, for the body's grid-frame yaw yaw_rad."""
        c = self.cfg
        if not c.enabled:
            return None
        if self._t0_s is None:
            self._t0_s = t_s
        if t_s < self._t0_s + self._k / c.rate_hz - 1e-9:
            return None
        while self._t0_s + self._k / c.rate_hz <= t_s + 1e-9:  # a late call reports once, then catches up
            self._k += 1
        noise = c.sigma_rad * self._g()  # drawn in every mode, so a mode change does not shift the stream
        if mode != FixMode.RTK_FIXED:
            return None
        # the receiver reports yaw from true north: grid yaw minus the meridian convergence
        return GnssHeading(t_s, wrap_pi(yaw_rad + c.offset_rad - self._convergence_rad + noise), c.sigma_rad)


class ImuModel:
    """Gyro and accelerometer with turn-on bias, a slowly wandering gyro bias and white noise."""

    BIAS_UPDATE_S = 1.0  # the gyro bias wanders over minutes; stepping it once a second is enough

    def __init__(self, cfg: ImuConfig, rng: np.random.Generator) -> None:
        self.cfg = cfg
        g = Gaussian(rng)
        self._rows = GaussianRows(rng, 6)
        self._walk = [GaussMarkov(g, cfg.gyro_bias_walk_radps, 300.0) for _ in range(3)]
        self._gyro_offset = [cfg.gyro_bias_radps * g() for _ in range(3)]
        self._accel_offset = [cfg.accel_bias_mps2 * g() for _ in range(3)]
        self._bias = list(self._gyro_offset)
        self._since_bias_s = 0.0

    @property
    def gyro_bias_radps(self) -> tuple[float, float, float]:
        return (self._bias[0], self._bias[1], self._bias[2])

    def sample(
        self,
        t_s: float,
        dt_s: float,
        w_radps: float,
        accel_fwd_mps2: float,
        v_mps: float,
        roll_rad: float = 0.0,
        pitch_rad: float = 0.0,
        roll_rate_radps: float = 0.0,
        pitch_rate_radps: float = 0.0,
    ) -> Imu:
        c = self.cfg
        self._since_bias_s += dt_s
        if self._since_bias_s >= self.BIAS_UPDATE_S:
            self._bias = [o + gm.step(self._since_bias_s) for o, gm in zip(self._gyro_offset, self._walk, strict=True)]
            self._since_bias_s = 0.0
        b, n, ao = self._bias, self._rows(), self._accel_offset
        gn, an = c.gyro_noise_radps, c.accel_noise_mps2
        g = GRAVITY_MPS2
        if not (roll_rad or pitch_rad or roll_rate_radps or pitch_rate_radps):  # level ground: no trig needed
            return Imu(
                t_s,
                (b[0] + gn * n[0], b[1] + gn * n[1], w_radps + b[2] + gn * n[2]),
                (accel_fwd_mps2 + ao[0] + an * n[3], v_mps * w_radps + ao[1] + an * n[4], g + ao[2] + an * n[5]),
            )
        # Specific force: forward and centripetal acceleration plus gravity's reaction seen in the tilted body.
        sr, cr = math.sin(roll_rad), math.cos(roll_rad)
        sp, cp = math.sin(pitch_rad), math.cos(pitch_rad)
        return Imu(
            t_s=t_s,
            gyro_radps=(
                roll_rate_radps + b[0] + gn * n[0],
                pitch_rate_radps + b[1] + gn * n[1],
                w_radps + b[2] + gn * n[2],
            ),
            accel_mps2=(
                accel_fwd_mps2 - g * sp + ao[0] + an * n[3],
                v_mps * w_radps + g * sr * cp + ao[1] + an * n[4],
                g * cr * cp + ao[2] + an * n[5],
            ),
        )


class MagModel:
    def __init__(self, cfg: MagConfig, convergence_rad: float, rng: np.random.Generator) -> None:
        self.cfg = cfg
        g = Gaussian(rng)
        self._g = g
        self._pink = PinkNoise(rng, cfg.pink_noise_ut, axes=3)
        self._north_yaw = magnetic_north_yaw_rad(cfg.declination_rad, convergence_rad)
        self._h = cfg.field_ut * math.cos(cfg.inclination_rad)
        self._down = cfg.field_ut * math.sin(cfg.inclination_rad)
        self._extra: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def set_disturbance(self, field_ut: tuple[float, float, float]) -> None:
        """An extra body-frame field (e.g. a nearby steel mass) added before distortion."""
        self._extra = field_ut

    def sample(
        self, t_s: float, dt_s: float, yaw_rad: float, roll_rad: float = 0.0, pitch_rad: float = 0.0
    ) -> MagField:
        c = self.cfg
        rel = self._north_yaw - yaw_rad  # field direction seen from the body, level ground
        lx, ly, lz = self._h * math.cos(rel), self._h * math.sin(rel), -self._down
        if roll_rad or pitch_rad:  # into the tilted body: Rx(roll)^T Ry(pitch)^T of the level-frame field
            sp, cp = math.sin(pitch_rad), math.cos(pitch_rad)
            sr, cr = math.sin(roll_rad), math.cos(roll_rad)
            x1, z1 = cp * lx - sp * lz, sp * lx + cp * lz
            lx, ly, lz = x1, cr * ly + sr * z1, -sr * ly + cr * z1
        ex = self._extra
        b0, b1, b2 = lx + ex[0], ly + ex[1], lz + ex[2]
        s, h, g, wn = c.soft_iron, c.hard_iron_ut, self._g, c.white_noise_ut
        p0, p1, p2 = self._pink.step(dt_s)
        s0, s1, s2 = s
        return MagField(
            t_s=t_s,
            field_ut=(
                s0[0] * b0 + s0[1] * b1 + s0[2] * b2 + h[0] + p0 + wn * g(),
                s1[0] * b0 + s1[1] * b1 + s1[2] * b2 + h[1] + p1 + wn * g(),
                s2[0] * b0 + s2[1] * b1 + s2[2] * b2 + h[2] + p2 + wn * g(),
            ),
        )


class LidarModel:
    """What a LiDAR clustering node publishes: one box per obstacle in range, in the sensor frame."""

    def __init__(self, cfg: LidarConfig, world: World, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.world = world
        self._rng = rng
        self._g = Gaussian(rng)

    def sample(self, t_s: float, dt_s: float, x_m: float, y_m: float, yaw_rad: float) -> ObstacleBoxes:
        c, g = self.cfg, self._g
        cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
        sx, sy_ = x_m + c.mount_fwd_m * cy, y_m + c.mount_fwd_m * sy
        boxes: list[ObstacleBox] = []
        for ob in self.world.obstacles:
            if ob.distance_to_point(sx, sy_) > c.range_m:
                continue
            dx, dy = ob.cx_m - sx, ob.cy_m - sy_
            bx = cy * dx + sy * dy + c.position_noise_m * g()
            by = -sy * dx + cy * dy + c.position_noise_m * g()
            boxes.append(
                ObstacleBox(
                    x_m=bx,
                    y_m=by,
                    length_m=max(0.1, ob.length_m + c.size_noise_m * g()),
                    width_m=max(0.1, ob.width_m + c.size_noise_m * g()),
                    yaw_rad=math.remainder(ob.yaw_rad - yaw_rad, 2.0 * math.pi),
                )
            )
        if self._rng.random() < c.ghost_rate_hz * dt_s:
            r = c.ghost_range_m * math.sqrt(self._rng.random())
            a = self._rng.uniform(-math.pi, math.pi)
            boxes.append(ObstacleBox(r * math.cos(a), r * math.sin(a), 0.3, 0.3, 0.0))
        return ObstacleBoxes(t_s=t_s, boxes=tuple(boxes))


class PeopleSensorModel:
    def __init__(self, cfg: PeopleSensorConfig, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self._rng = rng
        self._g = Gaussian(rng)

    def sample(
        self, t_s: float, x_m: float, y_m: float, yaw_rad: float, people_xy: list[tuple[float, float]]
    ) -> PersonDetections:
        c, g = self.cfg, self._g
        cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
        found: list[PersonDetection] = []
        for px, py in people_xy:
            dx, dy = px - x_m, py - y_m
            if math.hypot(dx, dy) > c.range_m or self._rng.random() < c.miss_probability:
                continue
            found.append(
                PersonDetection(
                    cy * dx + sy * dy + c.position_noise_m * g(), -sy * dx + cy * dy + c.position_noise_m * g()
                )
            )
        return PersonDetections(t_s=t_s, people=tuple(found))
