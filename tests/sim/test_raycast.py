"""The ray-cast kernels: exact ranges on hand-checked shapes, and numba against the numpy oracle."""

from __future__ import annotations

import math

import numpy as np
import pytest

from forestnav.sim import raycast
from forestnav.sim.lidar import rotation_zyx
from forestnav.sim.raycast import (
    GROUND_LABEL,
    NO_HIT_LABEL,
    PERSON_LABEL_BASE,
    Scene,
    cast_rays,
    cast_rays_labelled,
    cast_rays_numpy,
    cast_scan,
    scan_pattern,
    scan_world_dirs,
)
from forestnav.sim.world import Obstacle, World, box, circle, polygon


@pytest.fixture(scope="module", autouse=True)
def _warm() -> None:
    raycast.warm_up()


def unit(*v: float) -> np.ndarray:
    a = np.array(v, dtype=np.float64)
    return a / np.linalg.norm(a)


def random_world(rng: np.random.Generator, n: int = 12, clear_xy: tuple[float, float] = (99.0, 99.0)) -> World:
    """Random trunks, boxes and polygons in a 30 m square, none within 4 m of `clear_xy`."""
    obstacles: list[Obstacle] = []
    for _ in range(n):
        x, y = rng.uniform(-15.0, 15.0, 2)
        if math.hypot(x - clear_xy[0], y - clear_xy[1]) < 4.0:
            continue
        kind = rng.integers(3)
        h = float(rng.uniform(0.5, 8.0))
        if kind == 0:
            obstacles.append(circle(float(x), float(y), float(rng.uniform(0.1, 1.5)), h))
        elif kind == 1:
            obstacles.append(box(float(x), float(y), float(rng.uniform(0.3, 3.0)), float(rng.uniform(0.3, 3.0)),
                                 float(rng.uniform(-math.pi, math.pi)), h))
        else:  # a star-shaped polygon: simple, often not convex
            ang = np.sort(rng.uniform(0.0, 2.0 * math.pi, int(rng.integers(3, 8))))
            rad = rng.uniform(0.4, 2.0, len(ang))
            pts = [(float(x + r * math.cos(a)), float(y + r * math.sin(a))) for a, r in zip(ang, rad, strict=True)]
            try:
                obstacles.append(polygon(pts, h))
            except ValueError:
                continue  # a degenerate draw (collinear corners)
    return World(obstacles, [])


def random_dirs(rng: np.random.Generator, k: int) -> np.ndarray:
    d = rng.standard_normal((k, 3))
    d[: k // 4, 2] *= 0.1  # many near the horizon, where the walls are
    d[0] = (0.0, 0.0, -1.0)  # straight down and up: no horizontal part
    d[1] = (0.0, 0.0, 1.0)
    d[2] = (1.0, 0.0, 0.0)  # exactly horizontal: parallel to a flat ground and to the tops
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def test_numba_cast_equals_the_numpy_oracle_on_random_scenes_and_rays() -> None:
    rng = np.random.default_rng(7)
    hits = 0
    for trial in range(6):
        ground = (float(rng.uniform(-1, 1)), float(rng.uniform(-0.3, 0.3)), float(rng.uniform(-0.3, 0.3)))
        scene = Scene.from_world(random_world(rng), ground)
        people = rng.uniform(-12.0, 12.0, (int(rng.integers(0, 4)), 2))
        ox, oy = rng.uniform(-10.0, 10.0, 2)
        origin = np.array([ox, oy, ground[0] + ground[1] * ox + ground[2] * oy + rng.uniform(0.5, 3.0)])
        dirs = random_dirs(rng, 3000)
        max_range = 30.0 if trial % 2 else 8.0
        r_nb, lab_nb = cast_rays_labelled(scene, origin, dirs, people, max_range)
        r_np, lab_np = cast_rays_numpy(scene, origin, dirs, people, max_range)
        assert np.array_equal(np.isfinite(r_nb), np.isfinite(r_np))
        fin = np.isfinite(r_nb)
        assert np.abs(r_nb[fin] - r_np[fin]).max(initial=0.0) <= 1e-9
        assert np.array_equal(lab_nb, lab_np)
        assert (r_nb[fin] <= max_range).all()
        hits += int(((lab_nb >= 0) & (lab_nb < PERSON_LABEL_BASE)).sum())
    assert hits > 1000  # the scenes are not empty: obstacles were hit


@pytest.mark.parametrize("seed", [3, 11])
def test_culled_scan_equals_the_numpy_oracle_with_a_tilted_sensor(seed: int) -> None:
    rng = np.random.default_rng(seed)
    world = random_world(rng, 16, clear_xy=(0.0, 1.5))
    world = World([box(0.0, 0.0, 6.0, 0.4, 0.0, 1.0), *world.obstacles], [])  # the sensor beside it, within
    ground = (0.2, float(rng.uniform(-0.2, 0.2)), float(rng.uniform(-0.2, 0.2)))
    scene = Scene.from_world(world, ground)
    people = rng.uniform(-8.0, 8.0, (3, 2))
    pattern = scan_pattern(list(np.radians(np.linspace(-15.0, 15.0, 16))), 1800)
    ox, oy = 0.0, 1.5  # inside the long box's bounding radius (3 m): that box is tested on every column
    origin = np.array([ox, oy, ground[0] + ground[1] * ox + ground[2] * oy + 2.0])
    for roll, pitch in ((0.0, 0.0), (0.35, -0.25), (-0.5, 0.4)):
        rot = rotation_zyx(float(rng.uniform(-math.pi, math.pi)), pitch, roll)
        r_scan, lab_scan = cast_scan(scene, origin, rot, pattern, people, 40.0)
        dirs = scan_world_dirs(pattern, rot)
        r_np, lab_np = cast_rays_numpy(scene, origin, dirs, people, 40.0)
        assert np.array_equal(np.isfinite(r_scan), np.isfinite(r_np))
        fin = np.isfinite(r_scan)
        assert np.abs(r_scan[fin] - r_np[fin]).max() <= 1e-9
        assert np.array_equal(lab_scan, lab_np)
        assert len(np.unique(lab_scan[lab_scan >= 0])) >= 5  # several shapes seen, culled or not


def test_scan_directions_are_the_pattern_rotated() -> None:
    pattern = scan_pattern([-0.2, 0.0, 0.3], 12)
    rot = rotation_zyx(0.4, -0.2, 0.1)
    np.testing.assert_allclose(scan_world_dirs(pattern, rot), pattern.dirs @ rot.T, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(pattern.dirs, axis=1), 1.0, atol=1e-15)
    assert pattern.dirs[0] == pytest.approx([math.cos(-0.2), 0.0, math.sin(-0.2)])  # column 0, ring 0
    assert pattern.dirs[3 * 3 + 1] == pytest.approx([0.0, 1.0, 0.0])  # column 3 (90 deg CCW: left), ring 1


def test_ranges_to_a_trunk_a_box_top_and_the_ground_are_exact() -> None:
    world = World([circle(10.0, 0.0, 0.3, 8.0), box(0.0, 6.0, 2.0, 2.0, 0.0, 1.0)], [])
    scene = Scene.from_world(world)
    o = np.array([0.0, 0.0, 1.5])
    dirs = np.array([
        unit(1, 0, 0),  # the trunk's front face
        unit(10, 0, 7.0),  # over the trunk's top (8 m at 10 m): the sky
        unit(0, 6, -0.5),  # onto the box top, 1.0 m high, reached at (0, 6)
        unit(1, -1, -0.375),  # the ground, 4 * sqrt(2) m away horizontally
        unit(0, 5.0, -1.0),  # the box's near wall at y = 5, 0.5 m up
    ])
    r, lab = cast_rays_labelled(scene, o, dirs, np.zeros((0, 2)), 100.0)
    assert r[0] == pytest.approx(9.7, abs=1e-12)
    assert math.isinf(r[1]) and lab[1] == NO_HIT_LABEL
    assert r[2] == pytest.approx(math.hypot(6.0, 0.5), abs=1e-12) and lab[2] == 1
    assert r[3] == pytest.approx(math.sqrt(32.0 + 1.5**2), abs=1e-12) and lab[3] == GROUND_LABEL
    assert r[4] == pytest.approx(math.hypot(5.0, 1.0), abs=1e-12) and lab[4] == 1
    assert lab[0] == 0
    # beyond the maximum range there is no hit
    assert math.isinf(cast_rays(scene, o, dirs[:1], np.zeros((0, 2)), 9.0)[0])


def test_a_person_is_an_upright_cylinder_on_the_ground() -> None:
    scene = Scene.from_world(World([], []), (0.5, 0.0, 0.0))  # ground at z = 0.5
    o = np.array([0.0, 0.0, 3.0])
    people = np.array([[5.0, 0.0]])
    chest = unit(4.75, 0.0, 1.5 - 3.0)  # the front of the person (x = 4.75) 1.0 m above the ground
    over = unit(4.75, 0.0, 2.35 - 3.0)  # 0.1 m over the head (2.25 m), and past the top disc
    r, lab = cast_rays_labelled(scene, o, np.array([chest, over]), people, 50.0)
    assert lab[0] == PERSON_LABEL_BASE and r[0] == pytest.approx(math.hypot(4.75, 1.5), abs=1e-12)
    assert lab[1] == GROUND_LABEL  # the ground behind


def test_with_ground_moves_the_obstacles_with_the_plane() -> None:
    scene = Scene.from_world(World([circle(10.0, 0.0, 0.5, 2.0)], []))
    tilted = scene.with_ground(1.0, 0.1, 0.0)  # ground at the trunk: 2.0 m; its top 4.0 m
    assert tilted.cylinders is scene.cylinders and tilted.ground == (1.0, 0.1, 0.0)
    o = np.array([0.0, 0.0, 3.0])
    over_flat_top = unit(9.5, 0.0, 0.5)  # reaches the trunk at z = 3.5: above 2 m, below 4 m
    assert math.isinf(cast_rays(scene, o, over_flat_top[None], np.zeros((0, 2)), 50.0)[0])
    assert cast_rays(tilted, o, over_flat_top[None], np.zeros((0, 2)), 50.0)[0] == pytest.approx(
        math.hypot(9.5, 0.5), abs=1e-9
    )


def test_scene_packs_circles_as_cylinders_and_shapes_as_prisms() -> None:
    pts = [(6.5, 7.5), (8.5, 6.8), (9.0, 8.8), (7.2, 9.4)]
    scene = Scene.from_world(World([circle(1.0, 2.0, 0.4), box(3.0, 0.0, 2.0, 1.0, 0.3), polygon(pts)], []))
    assert scene.cylinders.tolist() == [[1.0, 2.0, 0.4, 8.0]]
    assert scene.cylinder_labels.tolist() == [0] and scene.prism_labels.tolist() == [1, 2]
    assert scene.edge_start.tolist() == [0, 4, 8]
    np.testing.assert_allclose(scene.edges[4:, :2], np.array(pts), atol=1e-12)  # the exterior ring, in order
    np.testing.assert_allclose(scene.edges[4:, 2:], np.roll(np.array(pts), -1, axis=0), atol=1e-12)
    assert scene.prisms[:, 3].tolist() == [1.5, 1.5]


def test_bad_inputs_raise_clear_errors() -> None:
    scene = Scene.from_world(World([circle(1.0, 2.0, 0.4)], []))
    with pytest.raises(ValueError, match="origin"):
        cast_rays(scene, np.array([0.0, 0.0]), np.array([[1.0, 0.0, 0.0]]), np.zeros((0, 2)), 10.0)
    with pytest.raises(ValueError, match="dirs"):
        cast_rays(scene, np.zeros(3), np.array([1.0, 0.0, 0.0]), np.zeros((0, 2)), 10.0)
    with pytest.raises(ValueError, match="people_xy"):
        cast_rays(scene, np.zeros(3), np.array([[1.0, 0.0, 0.0]]), np.zeros((2, 3)), 10.0)
    with pytest.raises(ValueError, match="max_range_m"):
        cast_rays(scene, np.zeros(3), np.array([[1.0, 0.0, 0.0]]), np.zeros((0, 2)), math.inf)
    with pytest.raises(ValueError, match="rotation"):
        cast_scan(scene, np.zeros(3), 2.0 * np.eye(3), scan_pattern([0.0], 4), np.zeros((0, 2)), 10.0)
    with pytest.raises(ValueError, match="ground"):
        scene.with_ground(math.nan, 0.0, 0.0)
    odd = Obstacle("blob", None, 0.0, 0.0, 1.0, 1.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="unknown kind 'blob'"):
        Scene.from_world(World([odd], []))
