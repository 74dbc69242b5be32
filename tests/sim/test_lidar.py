"""The simulated VLP-16: geometry of the returns, noise, dropouts and dust, the sensor pose convention."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import shapely

from forestnav.config.profile import SensorMount
from forestnav.core.types import PointCloud
from forestnav.sim import raycast
from forestnav.sim.lidar import (
    DUST_LABEL,
    GROUND_LABEL,
    PERSON_LABEL_BASE,
    Vlp16Config,
    Vlp16Model,
    bernoulli_indices,
    ground_plane_under,
    rotation_zyx,
    sensor_pose,
)
from forestnav.sim.raycast import Scene
from forestnav.sim.scenario import load_scenario
from forestnav.sim.sensors import ImuConfig, ImuModel
from forestnav.sim.world import World, box, circle

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
SIGMA = Vlp16Config().range_noise_m
UP = SensorMount(up_m=1.5)  # a level sensor 1.5 m over the reference point
NOBODY = np.zeros((0, 2))


@pytest.fixture(scope="module", autouse=True)
def _warm() -> None:
    raycast.warm_up()


Pose = tuple[float, float, float, float, float, float]  # x, y, yaw, roll, pitch, ground z
LEVEL: Pose = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def scan(world: World, cfg: Vlp16Config | None = None, *, seed: int = 1,
         ground: tuple[float, float, float] = (0.0, 0.0, 0.0), pose: Pose = LEVEL, mount: SensorMount = UP,
         people: np.ndarray = NOBODY) -> tuple[PointCloud, np.ndarray, np.ndarray, np.ndarray]:
    """One scan: (cloud, labels, points in the local frame, sensor origin)."""
    model = Vlp16Model(cfg or Vlp16Config(), Scene.from_world(world, ground), np.random.default_rng(seed))
    x, y, yaw, roll, pitch, gz = pose
    origin, rot = sensor_pose(x, y, yaw, roll, pitch, gz, mount)
    cloud, labels = model.sample(2.5, origin, rot, people, with_labels=True)
    world_xyz = cloud.xyz_m.astype(np.float64) @ rot.T + origin
    return cloud, labels, world_xyz, origin


def fit_plane(xyz: np.ndarray) -> tuple[float, float, float]:
    """Least squares z = a x + b y + c."""
    a = np.column_stack([xyz[:, 0], xyz[:, 1], np.ones(len(xyz))])
    sol, *_ = np.linalg.lstsq(a, xyz[:, 2], rcond=None)
    return float(sol[0]), float(sol[1]), float(sol[2])


def test_cloud_is_float32_in_the_sensor_frame_with_rings_from_the_lowest_beam() -> None:
    cloud, labels, _, _ = scan(World([], []))
    assert isinstance(cloud, PointCloud) and cloud.t_s == 2.5 and cloud.intensity is None
    assert cloud.xyz_m.dtype == np.float32 and cloud.xyz_m.shape == (len(cloud.ring), 3)
    assert cloud.ring.dtype == np.uint8 and labels.dtype == np.int32 and len(labels) == len(cloud.ring)
    elev = np.degrees(np.arcsin(cloud.xyz_m[:, 2] / np.linalg.norm(cloud.xyz_m, axis=1)))
    np.testing.assert_allclose(elev, -15.0 + 2.0 * cloud.ring, atol=0.01)  # ring 0 = -15 deg, 2 deg apart
    # flat ground, level sensor: the eight beams below the horizon return (-1 deg reaches 86 m < 100 m)
    assert set(np.unique(cloud.ring)) == set(range(8))


def test_a_tree_10_m_ahead_is_hit_on_its_front_face_by_the_beams_below_its_top() -> None:
    cfg = Vlp16Config(dropout_probability=0.0)
    cloud, labels, xyz, origin = scan(World([circle(10.0, 0.0, 0.3, height_m=2.5)], []), cfg)
    on = labels == 0
    pts = xyz[on]
    # beams that reach x = 9.7 above the ground (-7 deg and up) and below the 2.5 m top (up to +5 deg)
    assert sorted(np.unique(cloud.ring[on]).tolist()) == list(range(4, 11))
    axis = np.hypot(pts[:, 0] - 10.0, pts[:, 1])
    assert np.abs(axis - 0.3).max() < 4.0 * SIGMA  # on the trunk's surface, up to the range noise
    horiz = np.hypot(pts[:, 0] - origin[0], pts[:, 1] - origin[1])
    front = np.abs(pts[:, 1]) < 0.03
    assert np.median(horiz[front]) == pytest.approx(9.7, abs=2.0 * SIGMA)
    assert horiz.min() > 9.7 - 4.0 * SIGMA and horiz.max() < 10.0 + 4.0 * SIGMA
    # columns: azimuth of each point, 0.2 deg apart
    columns = np.unique(np.round(np.degrees(np.arctan2(cloud.xyz_m[on, 1], cloud.xyz_m[on, 0])) / 0.2))
    assert abs(len(columns) - 2.0 * math.degrees(math.asin(0.3 / 10.0)) / 0.2) <= 2.0
    assert (pts[:, 2] <= 2.5 + 4.0 * SIGMA).all()


def test_flat_ground_returns_lie_1_5_m_below_the_sensor_within_the_maximum_range() -> None:
    cfg = Vlp16Config(max_range_m=30.0)
    cloud, labels, _, _ = scan(World([], []), cfg)
    assert (labels == GROUND_LABEL).all()
    z = cloud.xyz_m[:, 2]
    assert np.abs(z + 1.5).max() < 4.0 * SIGMA
    r = np.linalg.norm(cloud.xyz_m, axis=1)
    assert r.max() < 30.0 + 4.0 * SIGMA
    # -3 deg meets the ground at 28.7 m, -1 deg at 86 m: beyond 30 m, so ring 7 is absent
    assert set(np.unique(cloud.ring)) == set(range(7))
    assert np.count_nonzero(cloud.ring == 6) > 0.95 * 1800


def test_a_20_deg_slope_rising_east_is_recovered_from_the_ground_points() -> None:
    slope = math.tan(math.radians(20.0))
    cloud, labels, _, _ = scan(World([], []), ground=(0.0, slope, 0.0))
    g = cloud.xyz_m[labels == GROUND_LABEL].astype(np.float64)
    a, b, c = fit_plane(g)
    assert math.degrees(math.atan(a)) == pytest.approx(20.0, abs=0.5)
    assert math.degrees(math.atan(b)) == pytest.approx(0.0, abs=0.5)
    assert c == pytest.approx(-1.5, abs=0.01)
    straight_back = (g[:, 0] < 0.0) & (np.abs(g[:, 1]) < 0.2 * np.abs(g[:, 0]))
    assert not straight_back.any()  # straight downhill the ground falls away faster than the -15 deg beam


def ahead_minus_behind_m(pose: Pose, ground: tuple[float, float, float]) -> float:
    """Median sensor-frame height of the ground 8-12 m ahead minus that 8-12 m behind."""
    cloud, labels, _, _ = scan(World([], []), ground=ground, pose=pose)
    g = cloud.xyz_m[labels == GROUND_LABEL]
    near_axis = np.abs(g[:, 1]) < 1.0
    ahead = g[near_axis & (g[:, 0] > 8.0) & (g[:, 0] < 12.0), 2]
    behind = g[near_axis & (g[:, 0] < -8.0) & (g[:, 0] > -12.0), 2]
    assert len(ahead) > 10 and len(behind) > 10
    return float(np.median(ahead) - np.median(behind))


def test_ground_ahead_appears_higher_on_a_slope_rising_east_and_when_pitched_nose_down() -> None:
    slope_deg = 5.0
    rise = math.tan(math.radians(slope_deg))
    # a level sensor facing east on ground rising east: ahead is higher (the bands' centres: 20 m * tan 5 deg)
    assert 1.2 < ahead_minus_behind_m((0.0, 0.0, 0.0, 0.0, 0.0, 0.0), (0.0, rise, 0.0)) < 20.0 * rise + 0.1
    # the same seen from a machine facing west: the ground ahead is lower
    assert ahead_minus_behind_m((0.0, 0.0, math.pi, 0.0, 0.0, 0.0), (0.0, rise, 0.0)) < -1.2
    # positive pitch is nose down: on flat ground the ground ahead then appears higher too
    assert ahead_minus_behind_m((0.0, 0.0, 0.0, 0.0, math.radians(slope_deg), 0.0), (0.0, 0.0, 0.0)) > 1.2


def test_a_machine_standing_on_the_slope_sees_it_level_nose_up_is_negative_pitch() -> None:
    slope = math.tan(math.radians(20.0))
    pitch = -math.radians(20.0)  # facing east, up the slope: nose up
    z0, gx, gy = ground_plane_under(4.0, 2.0, 0.0, 0.0, pitch, 4.0 * slope)
    assert (z0, gx, gy) == pytest.approx((0.0, slope, 0.0), abs=1e-12)
    cloud, labels, _, _ = scan(World([], []), ground=(0.0, slope, 0.0),
                               pose=(4.0, 2.0, 0.0, 0.0, pitch, 4.0 * slope))
    a, b, c = fit_plane(cloud.xyz_m[labels == GROUND_LABEL].astype(np.float64))
    assert abs(math.degrees(math.atan(a))) < 0.5 and abs(math.degrees(math.atan(b))) < 0.5
    assert c == pytest.approx(-1.5, abs=0.01)


@pytest.mark.parametrize(("roll", "pitch", "yaw"), [(0.2, -0.3, 0.7), (-0.4, 0.1, -2.0)])
def test_sensor_pose_uses_the_imu_models_attitude_convention(roll: float, pitch: float, yaw: float) -> None:
    quiet = ImuConfig(gyro_noise_radps=0.0, gyro_bias_radps=0.0, gyro_bias_walk_radps=0.0, accel_noise_mps2=0.0,
                      accel_bias_mps2=0.0)
    imu = ImuModel(quiet, np.random.default_rng(0)).sample(0.0, 0.01, 0.0, 0.0, 0.0, roll, pitch)
    _, r_wb = sensor_pose(0.0, 0.0, yaw, roll, pitch, 0.0, SensorMount())
    # at rest an accelerometer reads the reaction to gravity in the body frame: R^T (0, 0, g)
    np.testing.assert_allclose(r_wb.T @ np.array([0.0, 0.0, 9.80665]), imu.accel_mps2, atol=1e-12)


def test_sensor_pose_composes_the_mount_on_the_body() -> None:
    mount = SensorMount(fwd_m=0.9, left_m=-0.2, up_m=1.5, roll_rad=0.0, pitch_rad=0.1, yaw_rad=0.3)
    origin, rot = sensor_pose(10.0, 5.0, math.pi / 2.0, 0.0, 0.0, 2.0, mount)
    np.testing.assert_allclose(origin, [10.2, 5.9, 3.5], atol=1e-12)  # facing north: forward is +y, left is -x
    np.testing.assert_allclose(rot, rotation_zyx(math.pi / 2.0 + 0.3, 0.1, 0.0), atol=1e-12)
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)


def test_box_returns_lie_on_its_walls_and_top() -> None:
    b = box(8.0, 3.0, 2.0, 1.5, math.radians(30.0), height_m=1.0)  # lower than the sensor: its top is seen
    outline = b.geometry.exterior
    for sigma in (0.0, SIGMA):
        cfg = Vlp16Config(range_noise_m=sigma, dropout_probability=0.0)
        _, labels, xyz, _ = scan(World([b], []), cfg)
        pts = xyz[labels == 0]
        assert len(pts) > 100
        to_wall = shapely.distance(shapely.points(pts[:, :2]), outline)  # the walls span z 0..1
        over = shapely.contains_xy(b.geometry.buffer(1e-3), pts[:, 0], pts[:, 1])
        to_top = np.where(over, np.abs(pts[:, 2] - 1.0), np.inf)
        to_surface = np.minimum(to_wall, to_top)
        if sigma == 0.0:
            assert to_surface.max() < 1e-4
            assert np.count_nonzero(to_top < 1e-4) > 20 and np.count_nonzero(to_wall < 1e-4) > 50  # both are seen
            assert pts[:, 2].min() > -1e-4 and pts[:, 2].max() < 1.0 + 1e-4
        else:
            assert np.mean(to_surface < 3.0 * sigma) > 0.99 and to_surface.max() < 5.0 * sigma


def test_a_person_on_a_slope_is_hit_only_up_to_1_75_m_above_the_ground() -> None:
    slope = math.tan(math.radians(10.0))
    mount = SensorMount(up_m=3.0)  # 3 m up, over the person's head (2.81 m on the slope there)
    cfg = Vlp16Config(range_noise_m=0.0, dropout_probability=0.0)
    cloud, labels, xyz, _ = scan(World([], []), cfg, ground=(0.0, slope, 0.0), mount=mount,
                                 people=np.array([[6.0, -2.0]]))
    on = labels == PERSON_LABEL_BASE
    above_ground = xyz[on, 2] - slope * 6.0
    assert np.count_nonzero(on) > 30
    assert 1.5 < above_ground.max() <= 1.75 + 1e-6 and above_ground.min() > 0.0
    # the -1 deg beam passes 2.89 m up at the person: over the head, so it never meets the person
    assert not (cloud.ring[on] == 7).any() and (cloud.ring[on] == 6).any()
    assert np.hypot(xyz[on, 0] - 6.0, xyz[on, 1] + 2.0).max() <= 0.25 + 1e-4


def test_dropouts_follow_their_probability() -> None:
    world = World([], [])
    n_all = len(scan(world, Vlp16Config(dropout_probability=0.0))[0].ring)
    p = 0.1
    n_kept = len(scan(world, Vlp16Config(dropout_probability=p), seed=5)[0].ring)
    lost = n_all - n_kept
    assert abs(lost - n_all * p) < 4.0 * math.sqrt(n_all * p * (1.0 - p))


def test_dust_returns_early_about_the_machine_at_their_rate() -> None:
    p = 0.05
    cfg = Vlp16Config(dust_probability=p, dropout_probability=0.0, dust_range_m=(1.0, 4.0))
    cloud, labels, _, _ = scan(World([], []), cfg, seed=9)
    dust = labels == DUST_LABEL
    n = 16 * 1800  # every ray can carry dust: the nearest ground return (-15 deg) is 5.6 m away
    assert abs(dust.sum() - n * p) < 4.0 * math.sqrt(n * p * (1.0 - p))
    r = np.linalg.norm(cloud.xyz_m[dust], axis=1)
    assert r.min() > 1.0 - 4.0 * SIGMA and r.max() < 4.0 + 4.0 * SIGMA
    assert set(np.unique(cloud.ring[dust])) == set(range(16))  # dust also returns on the beams to the sky


def test_bernoulli_indices_pick_each_index_with_the_probability() -> None:
    rng = np.random.default_rng(3)
    picks = np.concatenate([bernoulli_indices(rng, 1000, 0.3) for _ in range(40)])
    assert abs(len(picks) - 12000) < 4.0 * math.sqrt(40000 * 0.3 * 0.7)
    assert picks.min() >= 0 and picks.max() < 1000
    counts = np.bincount(picks, minlength=1000)  # every index equally likely: binomial(40, 0.3) each
    assert abs(counts.mean() - 12.0) < 0.5 and counts.var() == pytest.approx(40 * 0.3 * 0.7, rel=0.2)
    one = bernoulli_indices(rng, 500, 0.02)
    assert (np.diff(one) > 0).all()
    assert len(bernoulli_indices(rng, 100, 0.0)) == 0 and bernoulli_indices(rng, 5, 1.0).tolist() == [0, 1, 2, 3, 4]


def test_same_seed_gives_identical_clouds_and_another_seed_does_not() -> None:
    sc = load_scenario(SCENARIOS / "complex.yaml")
    cfg = Vlp16Config(dust_probability=0.01)
    people = np.array([[4.0, -3.0]])
    a = scan(World(list(sc.world.obstacles), []), cfg, seed=4, people=people, pose=(0.0, 0.0, -0.8, 0.05, -0.03, 0.0))
    b = scan(World(list(sc.world.obstacles), []), cfg, seed=4, people=people, pose=(0.0, 0.0, -0.8, 0.05, -0.03, 0.0))
    c = scan(World(list(sc.world.obstacles), []), cfg, seed=5, people=people, pose=(0.0, 0.0, -0.8, 0.05, -0.03, 0.0))
    assert np.array_equal(a[0].xyz_m, b[0].xyz_m) and np.array_equal(a[0].ring, b[0].ring)
    assert np.array_equal(a[1], b[1])
    assert len(a[0].ring) != len(c[0].ring) or not np.array_equal(a[0].xyz_m, c[0].xyz_m)
    # every obstacle of the scenario and the person are seen from the start
    assert set(np.unique(a[1]).tolist()) >= {GROUND_LABEL, 0, 1, 2, 3, PERSON_LABEL_BASE}


def test_the_model_reuses_its_buffers_but_returns_fresh_clouds() -> None:
    model = Vlp16Model(Vlp16Config(), Scene.from_world(World([circle(5.0, 0.0, 0.5)], [])), np.random.default_rng(1))
    origin, rot = sensor_pose(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, UP)
    first = model.sample(0.0, origin, rot, NOBODY)
    kept = first.xyz_m.copy()
    model.set_ground(-0.5, 0.0, 0.0)
    second = model.sample(0.1, origin, rot, NOBODY)
    assert np.array_equal(first.xyz_m, kept)  # the second scan did not overwrite the first
    g2 = second.xyz_m[second.xyz_m[:, 0] < 0.0]  # behind the sensor: ground only, now 2.0 m down
    assert np.median(g2[:, 2]) == pytest.approx(-2.0, abs=0.01)
    assert model.rays_per_scan == 28800


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"rate_hz": 0.0}, "rate_hz"),
        ({"rings": 0}, "rings"),
        ({"elevation_min_deg": 20.0}, "elevation"),
        ({"azimuth_step_deg": 0.7}, "azimuth_step_deg"),
        ({"min_range_m": 200.0}, "min_range_m"),
        ({"range_noise_m": -0.1}, "range_noise_m"),
        ({"dropout_probability": 1.5}, "dropout_probability"),
        ({"dust_probability": -0.1}, "dust_probability"),
        ({"dust_range_m": (4.0, 1.0)}, "dust_range_m"),
    ],
)
def test_config_rejects_bad_values(changes: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Vlp16Config(**changes)  # type: ignore[arg-type]


def test_bad_pose_is_a_clear_error() -> None:
    model = Vlp16Model(Vlp16Config(), Scene.from_world(World([], [])), np.random.default_rng(1))
    with pytest.raises(ValueError, match="origin"):
        model.sample(0.0, np.array([0.0, math.nan, 1.0]), np.eye(3), NOBODY)
    with pytest.raises(ValueError, match="rotation"):
        model.sample(0.0, np.zeros(3), np.ones((3, 3)), NOBODY)
    with pytest.raises(ValueError, match="no ground plane"):
        ground_plane_under(0.0, 0.0, 0.0, 0.0, math.pi / 2.0, 0.0)
