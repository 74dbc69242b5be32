"""Whole missions in the simulator: the path-tracking issue's acceptance bounds on a few seeds.

The full ten-seed tables come from `forestnav compare` (see the issue's report); here two
seeds of the square and one of the multipath keep the suite fast while still failing if a
controller's tuning regresses.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path
from typing import Any

import pytest

from forestnav.sim.runner import simulate
from forestnav.sim.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
ALL = ["bang_bang", "heading_pid", "cte_pid", "nonlinear", "vector_field", "pure_pursuit", "stanley"]
PRECISE = ["nonlinear", "vector_field", "pure_pursuit", "stanley"]
SEEDS = {"square": (1, 2), "multipath": (1,)}


@cache
def summary(scenario: str, controller: str, seed: int) -> dict[str, Any]:
    """One run's summary; `scenario` is a path under scenarios/ without .yaml."""
    return simulate(load_scenario(SCENARIOS / f"{scenario}.yaml"), controller=controller, seed=seed).summary


def mean_over(scenario: str, controller: str, key: str) -> float:
    seeds = SEEDS[scenario]
    return sum(float(summary(scenario, controller, s)[key]) for s in seeds) / len(seeds)


@pytest.mark.parametrize("controller", ALL)
@pytest.mark.parametrize("scenario", ["square", "multipath"])
def test_every_controller_completes_without_collision(scenario: str, controller: str) -> None:
    for seed in SEEDS[scenario]:
        s = summary(scenario, controller, seed)
        assert s["completed"] is True, (controller, seed)
        assert (s["goals_reached"], s["collisions"], s["align_timeouts"]) == (s["goals_total"], 0, 0)


@pytest.mark.parametrize("controller", PRECISE)
@pytest.mark.parametrize("scenario", ["square", "multipath"])
def test_precise_controllers_stay_within_3_cm_mean_and_10_cm_p95(scenario: str, controller: str) -> None:
    assert mean_over(scenario, controller, "cte_mean_m") <= 0.03
    assert mean_over(scenario, controller, "cte_p95_m") <= 0.10


def test_the_coarse_controllers_are_measurably_worse_than_the_precise_ones() -> None:
    # The thesis's ranking: bang-bang is the roughest; the comparison would be meaningless if all tied.
    worst_precise = max(mean_over("square", c, "cte_mean_m") for c in PRECISE)
    assert mean_over("square", "bang_bang", "cte_mean_m") > 2.0 * worst_precise


@pytest.mark.parametrize("controller", ALL)
def test_rtk_float_for_the_whole_run_completes_within_a_metre(controller: str) -> None:
    s = summary("robustness/square_rtk_float", controller, 1)
    assert s["completed"] is True
    assert s["cte_mean_m"] < 1.0
    assert s["cte_mean_m"] > 0.05  # float really is worse than fixed: the scenario is not vacuous


@pytest.mark.parametrize("controller", PRECISE)
@pytest.mark.parametrize("variant", ["gain_0.7", "gain_1.3", "drift_x2"])
def test_drive_train_changes_keep_the_precise_controllers_within_10_cm(variant: str, controller: str) -> None:
    s = summary(f"robustness/square_{variant}", controller, 1)
    assert s["completed"] is True and s["collisions"] == 0
    assert s["cte_mean_m"] <= 0.10


def test_terrain_gain_changes_the_mission_time_as_the_speed_does() -> None:
    slow = summary("robustness/square_gain_0.7", "nonlinear", 1)["sim_time_s"]
    base = summary("square", "nonlinear", 1)["sim_time_s"]
    fast = summary("robustness/square_gain_1.3", "nonlinear", 1)["sim_time_s"]
    assert slow > 1.2 * base and fast < 0.9 * base


def test_each_controller_is_configured_under_its_own_name_in_the_scenario() -> None:
    import math

    from forestnav.assembly import build_controller
    from forestnav.core.errors import ScenarioError
    from forestnav.sim.scenario import parse_scenario

    base = "name: t\nstart: {x: 0, y: 0}\nwaypoints: [[5, 0]]\ncontroller: vector_field\n"
    sections = "controllers:\n  vector_field: {chi_inf_deg: 30, k_per_m: 2}\n  stanley: {gain_k_per_s: 3}\n"
    sc = parse_scenario(base + sections)
    vf = build_controller(sc.profile, "vector_field")
    assert vf.cfg.chi_inf_rad == pytest.approx(math.radians(30.0)) and vf.cfg.k_per_m == 2.0  # type: ignore[attr-defined]
    assert build_controller(sc.profile, "stanley").cfg.gain_k_per_s == 3.0  # type: ignore[attr-defined]
    with pytest.raises(ScenarioError, match=r"controllers\.pure_pursuit\.lookahead_time: .*lookahead_time_s"):
        parse_scenario(base + "controllers: {pure_pursuit: {lookahead_time: 1.0}}\n")
    with pytest.raises(ScenarioError, match=r"controllers\.bang_bang: .*min_closing_rad"):
        parse_scenario(base + "controllers: {bang_bang: {aligned_deg: 5, min_closing_deg: 4}}\n")
