"""The cloud pipeline: levelling and self-crop, counted rejections, obstacle boxes on slopes, counters, and the
targets on simulated VLP-16 clouds (recall and false boxes; never time)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from forestnav.config.profile import Mounts, SensorMount
from forestnav.core.types import ObstacleBoxes, PointCloud, Pose2D
from forestnav.perception.lidar import CloudConfig, CloudPipeline, level_and_crop, levelling_rotation

from .test_ground import Cyl, Prism, vlp16_scan

TREES = [Cyl(7.0, 2.0, 0.3, 8.0), Cyl(14.0, -3.0, 0.35, 8.0), Cyl(-6.0, -5.0, 0.2, 8.0), Cyl(3.0, 6.0, 0.5, 8.0)]
PERSON = Cyl(5.0, -3.0, 0.25, 1.75)
ROCK = Prism(-9.0, 4.0, 1.5, 0.8, 0.5, 0.8)


def rotation_zyx(yaw: float, pitch: float, roll: float) -> np.ndarray:
    cy, sy, cp, sp, cr, sr = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch), math.cos(roll), \
        math.sin(roll)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def tilted_cloud(t_s: float, xyz_level: np.ndarray, ring: np.ndarray, mount: SensorMount, roll: float,
                 pitch: float) -> PointCloud:
    """A level-frame scan as the tilted sensor reports it."""
    rot = levelling_rotation(mount, roll, pitch)
    return PointCloud(t_s, (xyz_level.astype(np.float64) @ rot).astype(np.float32), ring)


def matched(boxes: ObstacleBoxes, objects: list[Cyl | Prism], tol_m: float = 0.3) -> list[bool]:
    xy = np.array([[b.x_m, b.y_m] for b in boxes.boxes]).reshape(-1, 2)
    out = []
    for ob in objects:
        r = ob.radius_m if isinstance(ob, Cyl) else 0.5 * math.hypot(ob.length_m, ob.width_m)
        d = np.hypot(xy[:, 0] - ob.x_m, xy[:, 1] - ob.y_m) if len(xy) else np.zeros(0)
        out.append(bool((d <= max(0.5, r + tol_m)).any()))
    return out


@pytest.mark.parametrize(("yaw", "pitch", "roll", "mount"), [
    (0.3, 0.2, -0.1, SensorMount(fwd_m=0.9, up_m=1.5)),
    (-2.0, -0.4, 0.3, SensorMount(fwd_m=0.9, up_m=1.5, roll_rad=0.05, pitch_rad=0.1, yaw_rad=0.0)),
    (1.0, 0.1, 0.25, SensorMount(fwd_m=0.5, left_m=0.3, up_m=1.2, roll_rad=-0.1, pitch_rad=0.2, yaw_rad=1.2)),
])
def test_levelling_turns_gravity_up_and_keeps_the_sensor_heading(yaw: float, pitch: float, roll: float,
                                                                 mount: SensorMount) -> None:
    # world-from-sensor as the simulator builds it: Rz(yaw) Ry(pitch) Rx(roll) of the body, then the mount's
    r_ws = rotation_zyx(yaw, pitch, roll) @ rotation_zyx(mount.yaw_rad, mount.pitch_rad, mount.roll_rad)
    lev = levelling_rotation(mount, roll, pitch)
    up_in_sensor = r_ws.T @ np.array([0.0, 0.0, 1.0])
    assert lev @ up_in_sensor == pytest.approx([0.0, 0.0, 1.0], abs=1e-12)
    x_level = lev @ np.array([1.0, 0.0, 0.0])
    assert x_level[1] == pytest.approx(0.0, abs=1e-12)  # the sensor's x axis stays in the levelled x-z plane
    assert x_level[0] > 0.0
    assert lev @ lev.T == pytest.approx(np.eye(3), abs=1e-12)


def test_points_on_the_machine_and_nearer_than_the_blind_zone_are_dropped() -> None:
    cfg = CloudConfig(mount=SensorMount(fwd_m=0.9, up_m=1.5))
    pts = np.array([
        [-0.5, 0.3, -0.8],  # the cab, behind the sensor: inside the footprint
        [-1.8, -0.7, -1.2],  # the rear corner of the machine
        [0.2, 0.1, 1.0],  # straight above: nearer than min_range_m
        [0.3, 1.0, -1.0],  # beside the machine: kept
        [-2.3, 0.0, -1.0],  # behind the machine: kept
        [31.0, 0.0, 0.0],  # beyond max_range_m
    ], dtype=np.float32)
    kept = level_and_crop(pts, cfg)
    assert kept.shape == (2, 3)
    assert kept[:, :2] == pytest.approx(pts[[3, 4], :2])
    turned = CloudConfig(mount=SensorMount(fwd_m=0.9, up_m=1.5, yaw_rad=math.pi / 2))  # looking left
    assert level_and_crop(np.array([[0.0, 1.0, -1.0]]), turned).shape == (0, 3)  # 1 m behind the sensor
    assert level_and_crop(np.array([[1.0, 0.0, -1.0]]), turned).shape == (1, 3)  # off the side of the body


@pytest.mark.parametrize("slope_deg", [0.0, 20.0])
def test_trees_a_person_and_a_rock_become_boxes_on_flat_ground_and_a_slope(slope_deg: float) -> None:
    rng = np.random.default_rng(int(slope_deg) + 1)
    objects = [*TREES, PERSON, ROCK]
    xyz, ring, _ = vlp16_scan(rng, objects, slope_rad=math.radians(slope_deg), slope_dir_rad=0.7)
    pipe = CloudPipeline(CloudConfig(mount=SensorMount(fwd_m=0.9, up_m=1.5)))
    roll, pitch = 0.05, -0.1  # the machine's attitude: the cloud is tilted with it
    out = None
    for i in range(3):
        out = pipe.process(tilted_cloud(0.1 * i, xyz, ring, pipe.cfg.mount, roll, pitch), Pose2D(0, 0, 0), roll,
                           pitch)
    assert out is not None
    found = matched(out, objects)
    assert all(found), found
    assert len(out.boxes) == len(objects)  # nothing else: the ground is gone
    assert out.heights_m == pytest.approx(tuple(pipe.last_heights))
    assert max(out.heights_m) <= 3.0 + 0.6  # trunks are cut at max_height_m above the ground
    assert min(out.heights_m) >= 0.5  # the rock is 0.8 m tall
    st = pipe.summary()
    assert st["scans"] == 3 and st["confirmed_boxes"] >= 2 * len(objects)
    assert st["ground_points"] > 0.5 * st["points_in"]
    assert st["time_ms"]["scans"] == 3 and st["time_ms"]["p99"] >= st["time_ms"]["p50"] > 0.0


def test_a_dust_puff_seen_in_one_scan_never_reaches_the_output() -> None:
    rng = np.random.default_rng(8)
    pipe = CloudPipeline(CloudConfig(mount=SensorMount(fwd_m=0.9, up_m=1.5)))
    for i in range(5):
        xyz, ring, _ = vlp16_scan(rng, TREES)
        if i == 2:  # 20 early returns off a puff 3 m to the left, in 0.4 m: a cluster of its own
            puff = (np.array([0.5, 3.0, -0.4]) + rng.uniform(-0.2, 0.2, (20, 3))).astype(np.float32)
            xyz, ring = np.vstack([xyz, puff]), np.concatenate([ring, np.full(20, 5, np.uint8)])
        out = pipe.process(PointCloud(0.1 * i, xyz, ring), Pose2D(0.0, 0.0, 0.0))
        assert out is not None
        if i == 2:
            assert len(pipe.last_detections) == len(TREES) + 1  # the clustering sees it ...
        assert all(math.hypot(b.x_m - 0.5, b.y_m - 3.0) > 1.0 for b in out.boxes)  # ... the output never does
        assert len(out.boxes) == len(TREES)  # the trunks (15 m of rings each) are reported from the first scan
    assert pipe.summary()["ghosts_dropped"] == 1


def test_the_tilted_and_the_level_cloud_give_the_same_boxes() -> None:
    rng = np.random.default_rng(9)
    xyz, ring, _ = vlp16_scan(rng, [*TREES, PERSON], slope_rad=math.radians(10.0))
    cfg = CloudConfig(mount=SensorMount(fwd_m=0.9, up_m=1.5, pitch_rad=0.05))
    level = CloudPipeline(cfg).detect(tilted_cloud(0.0, xyz, ring, cfg.mount, 0.0, 0.0).xyz_m)
    tilted = CloudPipeline(cfg).detect(tilted_cloud(0.0, xyz, ring, cfg.mount, 0.2, -0.3).xyz_m, 0.2, -0.3)
    assert level[0].shape[0] == 5
    assert tilted[0] == pytest.approx(level[0], abs=2e-3)


@pytest.mark.parametrize(("cloud", "reason"), [
    ("not a cloud", "not_a_cloud"),
    (PointCloud(math.nan, np.zeros((3, 3), np.float32), np.zeros(3, np.uint8)), "bad_time"),
    (PointCloud(0.0, np.zeros((3, 2), np.float32), np.zeros(3, np.uint8)), "xyz_shape"),
    (PointCloud(0.0, [[1.0, 2.0, 3.0]], np.zeros(1, np.uint8)), "xyz_shape"),
    (PointCloud(0.0, np.zeros((3, 3), np.int32), np.zeros(3, np.uint8)), "xyz_dtype"),
    (PointCloud(0.0, np.array([[1.0, np.nan, 0.0]], np.float32), np.zeros(1, np.uint8)), "xyz_non_finite"),
    (PointCloud(0.0, np.zeros((3, 3), np.float32), np.zeros(2, np.uint8)), "ring_shape"),
    (PointCloud(0.0, np.zeros((3, 3), np.float32), np.zeros(3, np.int16)), "ring_dtype"),
    (PointCloud(0.0, np.zeros((3, 3), np.float32), np.zeros(3, np.uint8), np.zeros(4, np.uint8)), "intensity_shape"),
])
def test_a_malformed_cloud_is_a_counted_rejection_not_an_error(cloud: object, reason: str) -> None:
    pipe = CloudPipeline()
    assert pipe.process(cloud, None) is None  # type: ignore[arg-type]
    assert pipe.stats.rejected[reason] == 1
    assert sum(pipe.stats.rejected.values()) == 1 and pipe.stats.scans == 0
    ok = pipe.process(PointCloud(0.1, np.array([[5.0, 0.0, -1.5]], np.float32), np.zeros(1, np.uint8)), None)
    assert ok == ObstacleBoxes(0.1, ())


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_non_finite_point_is_named_before_the_later_faults_of_the_same_cloud(bad: float) -> None:
    # the finiteness is checked by the levelling kernel as it goes; the order of the reasons is kept
    pipe = CloudPipeline()
    xyz = np.array([[5.0, 0.0, -1.5], [4.0, 1.0, -1.5], [6.0, -1.0, bad]], np.float64)
    assert pipe.process(PointCloud(0.0, xyz, np.zeros(2, np.uint8)), None) is None  # a ring fault too
    assert pipe.process(PointCloud(0.0, xyz, np.zeros(3, np.uint8)), Pose2D(math.nan, 0.0, 0.0)) is None
    assert pipe.process(PointCloud(0.0, xyz, np.zeros(3, np.uint8)), None) is None
    assert pipe.stats.rejected["xyz_non_finite"] == 3 and sum(pipe.stats.rejected.values()) == 3
    assert pipe.stats.scans == 0 and pipe.stats.points_in == 0


def test_a_bad_pose_or_attitude_is_a_counted_rejection() -> None:
    pipe = CloudPipeline()
    cloud = PointCloud(0.0, np.array([[5.0, 0.0, -1.5]], np.float32), np.zeros(1, np.uint8))
    assert pipe.process(cloud, Pose2D(math.inf, 0.0, 0.0)) is None
    assert pipe.process(cloud, None, roll_rad=math.nan) is None
    assert pipe.process(cloud, None, pitch_rad=2.0) is None
    assert pipe.stats.rejected["bad_pose"] == 1 and pipe.stats.rejected["bad_attitude"] == 2


def test_reset_forgets_tracks_counters_and_timings_and_the_pipeline_is_deterministic() -> None:
    rng = np.random.default_rng(3)
    clouds = []
    for i in range(4):
        xyz, ring, _ = vlp16_scan(rng, TREES)
        clouds.append(PointCloud(0.1 * i, xyz, ring))
    pipe = CloudPipeline(CloudConfig(mount=SensorMount(fwd_m=0.9, up_m=1.5)))
    first = [pipe.process(c, Pose2D(0.0, 0.0, 0.0)) for c in clouds]
    pipe.reset()
    assert pipe.stats.scans == 0 and pipe.summary()["time_ms"]["scans"] == 0 and not pipe.tracker.tracks
    again = [pipe.process(c, Pose2D(0.0, 0.0, 0.0)) for c in clouds]
    assert first == again
    assert len(first[-1].boxes) == len(TREES)  # type: ignore[union-attr]


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"max_range_m": 0.0}, "max_range_m"),
    ({"min_range_m": 40.0}, "min_range_m"),
    ({"ground_threshold_m": -0.1}, "ground_threshold_m"),
    ({"max_slope_rad": 2.0}, "max_slope_rad"),
    ({"min_cluster_points": 0}, "min_cluster_points"),
    ({"voxel_m": math.nan}, "voxel_m"),
    ({"mount": SensorMount(fwd_m=math.inf)}, "mount.fwd_m"),
    ({"ground_fit_cells": 0}, "ground_fit_cells"),
])
def test_bad_cloud_settings_are_value_errors_naming_the_key(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        CloudConfig(**kwargs)  # type: ignore[arg-type]


def test_the_default_mount_is_the_profiles_lidar() -> None:
    assert CloudConfig().mount == Mounts().lidar


# --------------------------------------------------------------------------- on the simulated VLP-16
def _sim_drive(slope_deg: float, scans: int, seed: int) -> tuple[float, float, int]:
    """(recall of obstacles in sight, radius >= 0.3 m within 15 m; false boxes per scan; obstacle-scans due),
    after tracking, over the scans after the confirmation window."""
    from forestnav.sim import raycast
    from forestnav.sim.lidar import PERSON_LABEL_BASE, Vlp16Config, Vlp16Model, sensor_pose
    from forestnav.sim.world import Person, World, box, circle

    rng = np.random.default_rng(seed)
    obstacles = [circle(float(x), float(y), float(r)) for x, y, r in [
        (6.0, 4.0, 0.3), (9.0, -5.0, 0.45), (13.0, 3.5, 0.35), (4.0, -8.0, 0.5), (-5.0, 6.0, 0.3), (11.0, 9.0, 0.4),
        (2.0, 12.0, 0.3), (16.0, -2.5, 0.5), (7.5, -12.0, 0.3), (-3.0, -4.0, 0.2), (20.0, 6.0, 0.3)]]
    obstacles.append(box(10.0, -8.5, 2.0, 1.0, 0.4, height_m=1.2))
    obstacles.append(box(-7.0, -7.0, 1.2, 0.8, -0.3, height_m=0.6))
    people = [Person(((3.0, 6.5), (8.0, 7.0)), 1.2, True, 0.0)]
    world = World(obstacles, people)
    t = math.tan(math.radians(slope_deg))
    gx, gy = t * math.cos(1.0), t * math.sin(1.0)
    raycast.warm_up()
    model = Vlp16Model(Vlp16Config(dust_probability=0.002), raycast.Scene.from_world(world, (0.0, gx, gy)), rng)
    pipe = CloudPipeline()
    mount = Mounts().lidar
    # the machine lies on the plane: its body z is the plane's normal (heading east)
    n = np.array([-gx, -gy, 1.0]) / math.sqrt(gx * gx + gy * gy + 1.0)
    roll, pitch = -math.asin(n[1]), math.atan2(n[0], n[2])
    found = due = false = counted = 0
    for i in range(scans):
        x = 0.5 * i * 0.1
        origin, rot = sensor_pose(x, 0.0, 0.0, roll, pitch, gx * x, mount)
        ppl = np.array(world.people_positions(0.1 * i))
        cloud, labels = model.sample(0.1 * i, origin, rot, ppl, with_labels=True)
        out = pipe.process(cloud, Pose2D(float(origin[0]), float(origin[1]), 0.0), roll, pitch)
        assert out is not None
        if i < pipe.cfg.tracking.confirm_window:
            continue
        counted += 1
        pw = cloud.xyz_m.astype(np.float64) @ rot.T + origin
        above = pw[:, 2] - (gx * pw[:, 0] + gy * pw[:, 1]) > 0.3
        bxy = np.array([[b.x_m, b.y_m] for b in out.boxes]).reshape(-1, 2)
        truth = [(o.cx_m, o.cy_m, o.bound_radius_m, k) for k, o in enumerate(obstacles)]
        truth += [(px, py, 0.25, PERSON_LABEL_BASE + j) for j, (px, py) in enumerate(ppl)]
        hit_box = np.zeros(len(bxy), dtype=bool)
        for tx, ty, r, lab in truth:
            sx, sy = tx - origin[0], ty - origin[1]
            d = np.hypot(bxy[:, 0] - sx, bxy[:, 1] - sy)
            near = d <= max(0.5, r + 0.3)
            hit_box |= near
            in_sight = int(np.count_nonzero(above & (labels == lab))) >= 5
            if lab < PERSON_LABEL_BASE and r >= 0.3 and math.hypot(sx, sy) <= 15.0 and in_sight:
                due += 1
                found += int(near.any())
        false += int(np.count_nonzero(~hit_box))
    return found / due, false / counted, due


@pytest.mark.parametrize("slope_deg", [0.0, 20.0])
def test_on_simulated_vlp16_clouds_obstacles_in_sight_are_found_and_ghosts_stay_out(slope_deg: float) -> None:
    recall, false_per_scan, due = _sim_drive(slope_deg, scans=8, seed=int(slope_deg) + 3)
    assert due >= 30
    assert recall >= 0.99
    assert false_per_scan <= 0.05
