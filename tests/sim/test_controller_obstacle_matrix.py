"""Every registered controller round every shipped obstacle scenario, on two seeds: all goals, no collision.

The scenarios are found, not listed: every `scenarios/**/*.yaml` whose world has obstacles, so a
new obstacle scenario joins the matrix. Left out are those whose mission is meant not to complete
(`NOT_COMPLETABLE`, each naming where its own outcome is tested). Each scenario runs with its own
planner (A* for all shipped ones; the Stanley × planner sweep is in tests/control/test_stanley.py).

Seeds 1 and 2, every cell: 7 controllers × 4 scenarios × 2 seeds = 56 runs, about 35 s in one
process on the 2-core machine, so no cell is dropped. Stanley failed three_obstacles_right and
complex on both seeds before its steering limit let it pivot at a detour's corners. A cell in
`KNOWN_FAILURES` is a defect of that controller found by this matrix, not fixed yet: it is a strict
xfail, so the fix shows up as an XPASS that asks for the entry to be removed.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path
from typing import Any

import pytest

from forestnav.control.base import CONTROLLERS
from forestnav.plugins import load_plugins
from forestnav.sim.runner import simulate
from forestnav.sim.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
SEEDS = (1, 2)
NOT_COMPLETABLE = {
    "planning/blocked_segment": "the goal is walled in: tests/planning checks the safe stop and its reason",
    "coverage/stand": "left out for time, not failing: a 48-minute area mission (30 s a run, 14 runs here)",
}
KNOWN_FAILURES: dict[tuple[str, str, int], str] = {}


@cache
def obstacle_scenarios() -> tuple[str, ...]:
    """Scenario names (paths under scenarios/ without .yaml) whose world has obstacles."""
    names = []
    for path in sorted(SCENARIOS.rglob("*.yaml")):
        name = path.relative_to(SCENARIOS).with_suffix("").as_posix()
        if load_scenario(path).world.obstacles and name not in NOT_COMPLETABLE:
            names.append(name)
    return tuple(names)


def controllers() -> list[str]:
    load_plugins()
    return list(CONTROLLERS.names())


def cells() -> list[Any]:
    out = []
    for controller in controllers():
        for scenario in obstacle_scenarios():
            for seed in SEEDS:
                reason = KNOWN_FAILURES.get((controller, scenario, seed))
                marks = [pytest.mark.xfail(strict=True, reason=reason)] if reason else []
                out.append(pytest.param(controller, scenario, seed, marks=marks, id=f"{controller}-{scenario}-{seed}"))
    return out


def test_the_matrix_holds_the_issue_scenarios_and_every_controller() -> None:
    names = obstacle_scenarios()
    assert {"three_obstacles_left", "three_obstacles_right", "complex"} <= set(names)
    assert "stanley" in controllers() and len(controllers()) >= 7
    for name in NOT_COMPLETABLE:  # an exclusion must name a shipped obstacle scenario, or it hides nothing
        assert load_scenario(SCENARIOS / f"{name}.yaml").world.obstacles, name


@pytest.mark.parametrize(("controller", "scenario", "seed"), cells())
def test_controller_completes_the_obstacle_scenario_without_collision(
    controller: str, scenario: str, seed: int
) -> None:
    s = simulate(load_scenario(SCENARIOS / f"{scenario}.yaml"), controller=controller, seed=seed).summary
    assert s["completed"] is True, (s["goals_reached"], s["goals_total"], s["distance_m"], s["stops"])
    assert s["goals_reached"] == s["goals_total"]
    assert s["collisions"] == 0
