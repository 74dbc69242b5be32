"""The simulated D435: silhouettes where people are, a depth image with range-squared noise, misses and false boxes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from forestnav.config.profile import SensorMount
from forestnav.perception.camera import CameraIntrinsics, depth_noise_sigma_m
from forestnav.perception.people import PeopleConfig, PeoplePipeline
from forestnav.sim import world as W
from forestnav.sim.camera import PERSON_HEIGHT_M, DepthCamera, DepthCameraConfig
from forestnav.sim.lidar import sensor_pose
from forestnav.sim.raycast import Scene

MOUNT = SensorMount(up_m=1.2)
K = CameraIntrinsics()
QUIET = DepthCameraConfig(miss_probability=0.0, false_rate_hz=0.0, box_jitter_px=0.0)


def _camera(obstacles: list[W.Obstacle], cfg: DepthCameraConfig = QUIET, seed: int = 1) -> DepthCamera:
    scene = Scene.from_world(W.World(obstacles, []), ground=(0.0, 0.0, 0.0))
    return DepthCamera(cfg, K, scene, np.random.default_rng(seed))


def _pose(yaw_rad: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    return sensor_pose(0.0, 0.0, yaw_rad, 0.0, 0.0, 0.0, MOUNT)


def test_a_person_5_m_ahead_gives_one_box_of_the_projected_height_and_depth_at_the_front_of_the_body() -> None:
    cam = _camera([])
    origin, rot = _pose()
    frame = cam.sample(0.0, origin, rot, np.array([[5.0, 0.0]]), [0.0])
    assert frame.boxes is not None and len(frame.boxes) == 1
    b = frame.boxes[0]
    assert 0.5 * (b.u0 + b.u1) == pytest.approx(K.c_u_px, abs=1.0)
    # the cylinder's near face at 4.75 m spans the most pixels: 1.2 m up to the head, 1.2 m down to the feet
    assert b.v1 - b.v0 == pytest.approx(K.f_v_px * PERSON_HEIGHT_M / 4.75, rel=0.03)
    assert frame.depth.shape == (480, 848)
    crop = frame.depth.crop(int(b.u0), int(b.v0), int(b.u1), int(b.v1))
    torso = crop[crop.shape[0] // 4 : 3 * crop.shape[0] // 4, crop.shape[1] // 3 : 2 * crop.shape[1] // 3]
    # near the axis the body is 4.75..4.8 m away; D435 noise at 4.8 m is ~8 mm
    assert float(np.median(torso)) == pytest.approx(4.77, abs=0.04)
    assert float(np.std(torso)) < 4 * depth_noise_sigma_m(4.8) + 0.02


def test_the_depth_of_flat_ground_follows_the_pinhole_model_and_its_noise_grows_with_range_squared() -> None:
    cam = _camera([])
    origin, rot = _pose()
    frame = cam.sample(0.0, origin, rot, np.zeros((0, 2)), [])
    full = frame.depth.full()
    assert full.shape == (480, 848) and full.dtype == np.float32
    assert not full[: int(K.c_v_px) - 2].any()  # above the horizon: no ground, nothing in range
    for v, depth in ((460, None), (330, None)):
        # a ray through row v meets the ground at depth = height * f / (v - cy) along the optical axis
        expected = 1.2 * K.f_v_px / (v + 0.5 - K.c_v_px) if depth is None else depth
        row = full[v, 300:548]
        assert float(np.mean(row)) == pytest.approx(expected, rel=0.01)
        assert float(np.std(row)) == pytest.approx(depth_noise_sigma_m(expected), rel=0.25)


def test_a_crop_reads_the_same_every_time_and_the_same_as_the_full_image() -> None:
    cam = _camera([W.circle(4.0, 0.5, 0.3)])
    origin, rot = _pose()
    frame = cam.sample(0.0, origin, rot, np.zeros((0, 2)), [])
    a = frame.depth.crop(300, 200, 500, 400)
    assert np.array_equal(a, frame.depth.crop(300, 200, 500, 400))
    assert frame.depth.crop(-10, -10, 5, 5).shape == (5, 5)  # clipped to the image
    full = frame.depth.full()
    assert np.allclose(full[200:400, 300:500], a, atol=5 * depth_noise_sigma_m(10.0))


def test_a_person_hidden_behind_a_wide_box_is_not_found_and_one_beside_it_is() -> None:
    cam = _camera([W.box(3.0, 0.0, 0.6, 2.0, 0.0, height_m=2.0)])
    origin, rot = _pose()
    frame = cam.sample(0.0, origin, rot, np.array([[6.0, 0.0], [6.0, 3.0]]), [0.0, 0.0])
    assert frame.boxes is not None and len(frame.boxes) == 1
    b = frame.boxes[0]
    assert 0.5 * (b.u0 + b.u1) < K.c_u_px - 100  # the one on the left (y = 3 m)


def test_people_outside_the_field_of_view_or_beyond_the_detector_are_not_found() -> None:
    cam = _camera([])
    origin, rot = _pose()
    people = np.array([[0.0, 5.0], [-5.0, 0.0], [14.0, 0.0]])  # beside (90 deg), behind, too far
    frame = cam.sample(0.0, origin, rot, people, [0.0, 0.0, 0.0])
    assert frame.boxes == ()


def test_misses_and_false_boxes_come_at_their_configured_rates() -> None:
    cfg = DepthCameraConfig(miss_probability=0.2, false_rate_hz=1.5)
    cam = _camera([], cfg, seed=7)
    origin, rot = _pose()
    n = 1500
    found = false = 0
    for i in range(n):
        boxes = cam.sample(i / cfg.rate_hz, origin, rot, np.array([[5.0, 0.0]]), [0.0]).boxes or ()
        found += sum(1 for b in boxes if b.score > 0.8)
        false += sum(1 for b in boxes if b.score <= 0.8)
    sd_found = math.sqrt(n * 0.2 * 0.8)
    assert abs(found - 0.8 * n) < 4 * sd_found
    p_false = cfg.false_rate_hz / cfg.rate_hz
    assert abs(false - p_false * n) < 4 * math.sqrt(n * p_false * (1 - p_false))


def test_the_people_pipeline_ranges_a_simulated_person_from_the_depth_image() -> None:
    cam = _camera([])
    pipe = PeoplePipeline(PeopleConfig(), K)
    origin, rot = _pose()
    out = None
    for i in range(3):  # the tracker confirms on the second frame
        out = pipe.process(cam.sample(i / 15, origin, rot, np.array([[6.0, 1.0]]), [0.0]), None)
    assert out is not None and len(out.people) == 1
    p = out.people[0]
    # the camera sees the near face of the body: about the radius short of its axis
    assert math.hypot(p.x_m, p.y_m) == pytest.approx(math.hypot(6.0, 1.0) - 0.25, abs=0.08)
    assert math.atan2(p.y_m, p.x_m) == pytest.approx(math.atan2(1.0, 6.0), abs=0.01)
