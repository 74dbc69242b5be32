"""`assemble(profile, mission)`: the configuration a profile gives reaches the navigator it builds."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from forestnav.assembly import assemble
from forestnav.mapping.grid import OccupancyGrid
from forestnav.navigator import Navigator
from forestnav.sim.runner import simulate
from forestnav.sim.scenario import Scenario, parse_scenario

ROOT = Path(__file__).resolve().parents[1]
BASE = "name: t\nstart: {x: 0, y: 0, yaw_deg: 0}\nwaypoints: [[8, 0], [8, 8]]\n"
# exactly what `forestnav calibrate-drive --out` writes for the simulated machine
CALIBRATE_DRIVE_OUT = (
    "drive: {linear_min_level: 66, linear_max_level: 100, angular_min_level: 83, angular_max_level: 100}\n"
)


def navigator(extra: str) -> Navigator:
    sc = parse_scenario(BASE + extra, "t.yaml")
    return assemble(sc.profile, sc.mission, start_xy=(0.0, 0.0))


# ---------------------------------------------------------------------------- the drive calibration


def test_a_drive_section_with_only_levels_keeps_the_simulated_machines_track_gauge() -> None:
    nav = navigator("tractor: {track_gauge_m: 1.3}\n" + CALIBRATE_DRIVE_OUT)
    assert (nav.drive.linear_min_level, nav.drive.angular_min_level) == (66, 83)
    assert nav.drive.track_gauge_m == 1.3  # was reset to the 1.1 m default


def test_a_drive_section_with_only_levels_keeps_the_profiles_track_gauge() -> None:
    assert navigator("geometry: {track_gauge_m: 1.3}\n" + CALIBRATE_DRIVE_OUT).drive.track_gauge_m == 1.3


def test_an_explicit_drive_track_gauge_wins() -> None:
    nav = navigator("tractor: {track_gauge_m: 1.3}\ndrive: {linear_min_level: 66, track_gauge_m: 1.2}\n")
    assert nav.drive.track_gauge_m == 1.2


# ---------------------------------------------------------------------------- planners, grid, estimator


def test_astar_weights_from_the_profile_build_the_astar_planner() -> None:
    from forestnav.planning.astar import AStarPlanner, HeuristicWeights

    nav = navigator("planner: astar\nplanners: {astar: {weights: [1, 0, 0], smoothing_tolerance_cells: 1.5}}\n")
    assert isinstance(nav.planner, AStarPlanner)
    assert nav.planner.weights == HeuristicWeights(1.0, 0.0, 0.0)
    assert nav.planner.smoothing_tolerance_cells == 1.5


def test_without_a_planners_section_astar_has_the_line_weights_and_the_thesis_ones_by_name() -> None:
    from forestnav.planning.astar import LINE_WEIGHTS, THESIS_WEIGHTS

    assert navigator("planner: astar\n").planner.weights == LINE_WEIGHTS  # type: ignore[attr-defined]
    thesis = navigator("planner: astar\nplanners: {astar: {weight_set: thesis}}\n")
    assert thesis.planner.weights == THESIS_WEIGHTS  # type: ignore[attr-defined]


def test_dstar_lite_smoothing_from_the_profile_reaches_the_planner() -> None:
    from forestnav.planning.dstar_lite import DStarLitePlanner

    nav = navigator("planner: dstar_lite\nplanners: {dstar_lite: {smoothing_tolerance_cells: 1.0}}\n")
    assert isinstance(nav.planner, DStarLitePlanner)
    assert nav.planner.smoothing_tolerance_cells == 1.0


def test_bug_parameters_from_the_profile_reach_the_planner() -> None:
    from forestnav.planning.bug import BugConfig, BugPlanner

    nav = navigator("planner: bug\nplanners: {bug: {safe_distance_m: 1.2, contour_offset_m: 0.7}}\n")
    assert isinstance(nav.planner, BugPlanner)
    assert nav.planner.config == BugConfig(safe_distance_m=1.2, contour_offset_m=0.7, simplify_m=0.05)


def test_vector_field_parameters_from_the_profile_reach_the_planner() -> None:
    from forestnav.planning.vector_field_planner import VectorFieldPlanner

    nav = navigator("planner: vector_field\nplanners: {vector_field: {repulsion_gain: 3.0, rotation_deg: 60}}\n")
    assert isinstance(nav.planner, VectorFieldPlanner)
    assert nav.planner.config.repulsion_gain == 3.0
    assert nav.planner.config.rotation_rad == pytest.approx(math.radians(60))
    assert nav.planner.config.k_per_m == 0.6  # the keys not given keep their defaults


def test_parameters_of_a_planner_not_chosen_are_kept_but_unused() -> None:
    from forestnav.planning.base import StraightPlanner

    nav = navigator("planners: {astar: {weights: [1, 0, 0]}}\n")
    assert isinstance(nav.planner, StraightPlanner)
    assert nav.world_map is None  # the straight planner plans on no map


def test_the_grid_section_reaches_the_occupancy_grid_of_a_map_planner() -> None:
    nav = navigator("planner: astar\ngrid: {resolution_m: 0.2, safety_margin_m: 0.6}\n")
    assert isinstance(nav.world_map, OccupancyGrid)
    cfg = nav.world_map.config
    assert (cfg.resolution_m, cfg.safety_margin_m, cfg.rows) == (0.2, 0.6, 400)
    assert cfg.inflation_radius_m == pytest.approx(1.3)  # 0.7 m half width + 0.6 m margin


def test_the_ekf_section_reaches_the_estimator_and_the_declination_still_comes_from_the_mission() -> None:
    from forestnav.estimation.ekf import EkfEstimator

    nav = navigator("declination_deg: 3.5\nestimators: {ekf: {sigma_mag_yaw_deg: 10, sigma_rtk_fixed_m: 0.03}}\n")
    assert isinstance(nav.estimator, EkfEstimator)
    cfg = nav.estimator.config
    assert cfg.sigma_mag_yaw_rad == pytest.approx(math.radians(10))
    assert cfg.sigma_rtk_fixed_m == 0.03
    assert cfg.declination_deg == pytest.approx(3.5, abs=1e-12)
    assert cfg.sigma_rtk_float_m == 0.4  # the keys not given keep their defaults


def test_the_gnss_compass_section_reaches_that_estimator() -> None:
    from forestnav.estimation.simple import SimpleEstimator

    nav = navigator("estimator: gnss_compass\nestimators: {gnss_compass: {heading_gain_per_s: 0.3}}\n")
    assert isinstance(nav.estimator, SimpleEstimator)
    assert nav.estimator.cfg.heading_gain_per_s == 0.3


def complex_scenario(extra: str = "") -> Scenario:
    return parse_scenario((ROOT / "scenarios" / "complex.yaml").read_text() + extra, "complex.yaml")


def test_a_scenario_with_planner_grid_and_ekf_parameters_runs_round_the_obstacles_and_completes() -> None:
    configured = simulate(complex_scenario(
        "planners: {astar: {weights: [1, 0, 0]}}\n"
        "grid: {resolution_m: 0.2, safety_margin_m: 0.6}\n"
        "estimators: {ekf: {sigma_mag_yaw_deg: 10}}\n"
    ), seed=1)  # fmt: skip
    s = configured.summary
    assert (s["completed"], s["goals_reached"], s["collisions"], s["unsafe_events"]) == (True, 3, 0, 0)
    # measured 0.65 m: the 0.6 m margin (0.8 m by default) still keeps the machine's edge off the obstacles
    assert s["min_clearance_m"] > 0.3
    assert configured.profile is not None and configured.profile.planners["astar"].weights == (1.0, 0.0, 0.0)
    default = simulate(complex_scenario("planners: {astar: {weight_set: thesis}}\n"), seed=1).summary
    # the shortest-path weights drive a shorter mission than the thesis weights (measured 140.8 s against 150.9 s)
    assert s["sim_time_s"] < default["sim_time_s"] - 5.0
