"""Whole missions seen through the simulated VLP-16 and D435 instead of the box and person oracles."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from forestnav.config.profile import MachineProfile
from forestnav.core.types import Imu, ObstacleBoxes, PointCloud
from forestnav.perception.stage import Perception, PerceptionSettings
from forestnav.sim.plant import every
from forestnav.sim.runner import simulate
from forestnav.sim.scenario import PHYSICS_RATE_HZ, load_scenario, parse_scenario, with_perception

ROOT = Path(__file__).resolve().parents[2]

ONE_TREE = """
name: one_tree
seed: 3
start: {x: 0, y: 0, yaw_deg: 0}
waypoints: [[16, 0]]
duration_limit_s: 40
planner: astar
obstacles:
  - {shape: circle, x: 8, y: 0.3, radius: 0.35}
sensors: {lidar: {model: vlp16, vlp16: {dust_probability: 0.002}}}
"""


def test_three_obstacles_right_completes_seen_through_point_clouds_and_depth_frames() -> None:
    scenario = with_perception(load_scenario(ROOT / "scenarios" / "three_obstacles_right.yaml"), "sensors")
    s = simulate(scenario, seed=2).summary
    assert s["completed"] and s["collisions"] == 0 and s["unsafe_events"] == 0
    assert s["min_clearance_m"] > 0.5
    lidar, camera = s["perception"]["lidar"], s["perception"]["camera"]
    assert lidar["scans"] == pytest.approx(10 * s["sim_time_s"], abs=2)  # every 10 Hz scan was processed
    assert lidar["confirmed_boxes"] > 0 and sum(lidar["rejected"].values()) == 0
    # 15 Hz on the 100 Hz physics grid: a frame every 7 steps
    assert camera["frames"] == pytest.approx(s["sim_time_s"] * PHYSICS_RATE_HZ / every(15.0), abs=2)


def test_people_crossing_stops_for_the_people_the_camera_sees() -> None:
    scenario = with_perception(load_scenario(ROOT / "scenarios" / "faults" / "people_crossing.yaml"), "camera")
    s = simulate(scenario, seed=3).summary
    assert s["completed"] and s["unsafe_events"] == 0
    assert s["stops"].get("person", 0) >= 1
    assert s["min_person_distance_m"] > scenario.profile.safety.person_stop_radius_m
    assert s["perception"]["camera"]["detections"] > 50


def test_a_tree_on_the_line_is_mapped_from_the_clouds_and_passed_the_same_way_for_the_same_seed() -> None:
    scenario = parse_scenario(ONE_TREE, "one_tree.yaml")
    a, b = simulate(scenario).summary, simulate(scenario).summary
    assert a["completed"] and a["collisions"] == 0 and a["min_clearance_m"] > 0.5
    assert a["replans"] >= 1  # the straight line went through the tree: the map from the clouds moved the path
    a.pop("wall_time_s"), b.pop("wall_time_s")
    assert a["perception"]["lidar"].pop("time_ms") and b["perception"]["lidar"].pop("time_ms")
    assert a == b


def test_a_malformed_cloud_is_counted_and_gives_no_boxes_while_a_good_one_does() -> None:
    stage = Perception(PerceptionSettings(lidar_mount=MachineProfile().mounts.lidar))
    bad = PointCloud(0.1, np.zeros((10, 2), np.float32), np.zeros(10, np.uint8))
    out = stage.process(0.1, [bad], None)
    assert out == [bad]
    assert stage.summary()["lidar"]["rejected"]["xyz_shape"] == 1
    # a trunk 5 m ahead on flat ground, seen twice (the tracker confirms a tall cluster at once)
    theta = np.linspace(-0.05, 0.05, 30)
    z = np.linspace(-1.4, 1.0, 20)  # the sensor is 1.5 m up: a trunk from the ground to 2.5 m
    tx, tz = np.meshgrid(5.0 * np.cos(theta), z)
    ty, _ = np.meshgrid(5.0 * np.sin(theta), z)
    gx, gy = np.meshgrid(np.linspace(1.5, 12, 60), np.linspace(-6, 6, 60))
    pts = np.vstack([np.column_stack([tx.ravel(), ty.ravel(), tz.ravel()]),
                     np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, -1.5)])]).astype(np.float32)
    good = PointCloud(0.2, pts, np.zeros(len(pts), np.uint8))
    level = Imu(0.2, (0.0, 0.0, 0.0), (0.0, 0.0, 9.81))
    out = stage.process(0.2, [level, good], None)
    boxes = [m for m in out if isinstance(m, ObstacleBoxes)]
    assert len(boxes) == 1 and len(boxes[0].boxes) == 1
    b = boxes[0].boxes[0]
    assert b.x_m == pytest.approx(5.0, abs=0.2) and abs(b.y_m) < 0.2
    assert boxes[0].heights_m[0] == pytest.approx(2.5, abs=0.2)


def test_a_recorded_point_cloud_run_gets_a_perception_page_in_its_report(tmp_path: Path) -> None:
    scenario = tmp_path / "one_tree.yaml"
    scenario.write_text(ONE_TREE.replace("duration_limit_s: 40", "duration_limit_s: 6"))
    record = tmp_path / "run.mcap"
    exe = [sys.executable, "-c", "import sys; from forestnav.cli import main; sys.exit(main(sys.argv[1:]))"]
    run = subprocess.run([*exe, "run", str(scenario), "--record", str(record), "--json"], capture_output=True,
                         text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    summary = json.loads(run.stdout.strip().splitlines()[-1])
    assert summary["perception"]["lidar"]["scans"] == 60
    rep = subprocess.run([*exe, "report", str(record), "--out", str(tmp_path / "report")], capture_output=True,
                         text=True, timeout=300)
    assert rep.returncode == 0, rep.stderr
    page = (tmp_path / "report" / "perception.html").read_text()
    assert "6 scans recorded" in page and "lidar.scans" in page
    assert (tmp_path / "report" / "perception_scan.png").stat().st_size > 10_000
    assert 'href="perception.html"' in (tmp_path / "report" / "index.html").read_text()
    # the record's inputs hold the boxes the clouds gave, not the clouds: its replay decides every tick alike
    replay = subprocess.run([*exe, "replay", str(record), "--json"], capture_output=True, text=True, timeout=300)
    assert replay.returncode == 0, replay.stderr
    assert json.loads(replay.stdout.strip().splitlines()[-1])["first_difference"] is None
