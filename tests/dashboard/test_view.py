"""The dashboard's still view: what the simulator's page draws, and the machine's, built from its documents."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from forestnav.config.mission import parse_mission
from forestnav.config.profile import parse_profile
from forestnav.core.types import Pose2D
from forestnav.dashboard.view import mission_message, view_from_documents, view_from_scenario
from forestnav.sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
PROFILE = """
name: lv600
geometry: {length_m: 3.1, width_m: 1.9}
safety: {person_stop_radius_m: 6.5, gnss_timeout_s: 0.8}
mounts: {camera: {fwd_m: 1.0}}
"""
MISSION = "name: north_stand\nwaypoints: [[30, 0], [30, 20]]\n"


def test_the_scenario_view_has_the_start_waypoints_footprint_and_stop_radius_of_the_simulator() -> None:
    view = view_from_scenario(load_scenario(ROOT / "scenarios" / "square.yaml"))
    assert view.mission_name == "square" and view.start == Pose2D(0.0, 0.0, 0.0)
    assert view.waypoints == ((8.0, 0.0), (8.0, 8.0), (0.0, 8.0), (0.0, 0.0))
    assert (view.length_m, view.width_m, view.person_stop_radius_m) == (2.0, 1.4, 5.0)
    assert view.obstacles == () and view.people_paths == () and view.world_people == ()
    assert view.simulated  # a world, even one without people: its truth is drawn, never detections
    hello = mission_message(view, controls=False)
    assert hello["segments"][0] == [0.0, 0.0, 8.0, 0.0] and len(hello["segments"]) == 4  # from the start on
    assert hello["controls"] is False and hello["simulated"] is True


def test_the_scenario_view_outlines_each_obstacle_of_the_world() -> None:
    view = view_from_scenario(load_scenario(ROOT / "scenarios" / "three_obstacles_right.yaml"))
    assert len(view.obstacles) == 3
    circle, box, _ = view.obstacles
    assert max(abs(math.dist(p, (8.0, 0.6)) - 1.0) for p in circle) < 1e-9  # circle at (8, 0.6), radius 1
    assert {round(x, 6) for x, _ in box} == {14.25, 15.75} and {round(y, 6) for _, y in box} == {-0.3, 2.7}


def test_the_scenario_view_keeps_the_worlds_people_and_their_paths() -> None:
    view = view_from_scenario(load_scenario(ROOT / "scenarios" / "faults" / "people_crossing.yaml"))
    assert len(view.people_paths) == 3 and view.people_paths[0] == ((12.0, -10.0), (12.0, 10.0))
    assert view.world_people is not None and [p.start_s for p in view.world_people] == [3.0, 10.0, 25.0]


def test_the_machine_view_has_no_world_and_takes_its_footprint_radius_and_limits_from_the_profile() -> None:
    view = view_from_documents(parse_profile(PROFILE), parse_mission(MISSION))
    assert view.mission_name == "north_stand" and view.start is None
    assert view.waypoints == ((30.0, 0.0), (30.0, 20.0))
    assert view.obstacles == () and view.people_paths == () and view.world_people is None and not view.simulated
    assert (view.length_m, view.width_m, view.person_stop_radius_m) == (3.1, 1.9, 6.5)
    assert (view.camera_fwd_m, view.camera_left_m, view.camera_yaw_rad) == (1.0, 0.0, 0.0)
    assert (view.gnss_timeout_s, view.heading_timeout_s, view.obstacles_timeout_s, view.people_timeout_s) == (
        0.8, 0.5, 1.0, 1.0,
    )  # fmt: skip


def test_the_machine_hello_has_no_start_and_draws_lines_only_between_waypoints() -> None:
    hello = mission_message(view_from_documents(parse_profile(PROFILE), parse_mission(MISSION)), controls=True)
    assert hello["start"] is None and hello["scenario"] == "north_stand"
    assert hello["segments"] == [[30.0, 0.0, 30.0, 20.0]]  # the first line starts at the estimate at START
    assert hello["controls"] is True and hello["simulated"] is False
    assert hello["age_limits_s"] == pytest.approx({"gnss": 0.8, "heading": 0.5, "obstacles": 1.0, "people": 1.0})
    assert (hello["length_m"], hello["width_m"], hello["person_stop_radius_m"]) == (3.1, 1.9, 6.5)
