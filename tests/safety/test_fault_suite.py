"""The fault-injection suite: every scenario in scenarios/faults over 20 seeds, invariants checked every tick.

Invariants (counted per tick by the runner as `unsafe_events`): no contact with an obstacle;
no person within the stop radius while the machine moves faster than 0.05 m/s; e-stop ->
zero command and zero levels in the same tick; never outside the geofence. The mission
completes once the faults clear.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from forestnav.sim.runner import simulate
from forestnav.sim.scenario import load_scenario

FAULTS = Path(__file__).resolve().parents[2] / "scenarios" / "faults"
SEEDS = range(1, 21)


def _count(section: str, key: str) -> Callable[[dict[str, Any]], int]:
    return lambda s: int(s[section].get(key, 0))


# The trace each fault must leave in the summary: the fault happened and the stack saw it.
SIGNALS: dict[str, tuple[str, Callable[[dict[str, Any]], int], int]] = {
    "estop_presses": ("e-stop stops", _count("stops", "estop"), 3),
    "ghost_obstacles": ("obstacle stops", _count("stops", "obstacle"), 1),
    "gnss_dropout": ("stale-GNSS stops", _count("stops", "stale_gnss"), 1),
    "mag_disturbance": ("compass samples refused for their field norm", _count("estimator_rejected", "mag_norm"), 20),
    "people_crossing": ("person stops", _count("stops", "person"), 1),
    "rtk_flapping": ("ticks slowed for the poor fix", _count("slow_ticks", "poor_fix"), 100),
    "serial_link_loss": ("link-loss stops", _count("stops", "link_lost"), 2),
}


def test_every_fault_scenario_has_a_signal() -> None:
    assert sorted(SIGNALS) == sorted(p.stem for p in FAULTS.glob("*.yaml"))


@pytest.mark.parametrize("path", sorted(FAULTS.glob("*.yaml")), ids=lambda p: p.stem)
def test_fault_scenario_is_safe_leaves_its_signal_and_completes_over_20_seeds(path: Path) -> None:
    scenario = load_scenario(path)
    what, signal, least = SIGNALS[path.stem]
    failures = []
    for seed in SEEDS:
        s = simulate(scenario, seed=seed).summary
        if s["unsafe_events"] or s["collisions"] or not s["completed"] or signal(s) < least:
            failures.append((seed, s["unsafe_events"], s["collisions"], s["completed"], s["stops"], what, signal(s)))
    assert failures == []


def test_estop_latency_is_zero_ticks_in_every_fault_run() -> None:
    scenario = load_scenario(FAULTS / "estop_presses.yaml")
    for seed in (1, 2, 3):
        r = simulate(scenario, seed=seed)
        tr = r.trace
        for k, t in enumerate(tr.t_s):
            if scenario.world.estop_pressed_at(t):
                assert (tr.v_cmd_mps[k], tr.w_cmd_radps[k], tr.left_level[k], tr.right_level[k]) == (0, 0, 0, 0)
        # the second press is reset 3 s after release: the latch holds the machine until then
        ev = scenario.world.estop[1]
        held = [
            k for k, t in enumerate(tr.t_s) if ev.t_s + ev.duration_s <= t < ev.t_s + ev.duration_s + ev.reset_delay_s
        ]
        assert held and all(tr.reason[k] == "estop" for k in held)


def test_people_are_never_inside_the_stop_radius_while_moving() -> None:
    scenario = load_scenario(FAULTS / "people_crossing.yaml")
    s = simulate(scenario, seed=4).summary
    assert s["unsafe_events"] == 0
    assert s["stops"]["person"] >= 1
    assert s["min_person_distance_m"] > scenario.profile.safety.person_stop_radius_m


def test_a_person_walking_into_a_moving_tractor_is_counted_as_unsafe_when_safety_is_off(tmp_path: Path) -> None:
    # The invariant check itself must be able to fail: with the person stop disabled it fires.
    scenario = load_scenario(FAULTS / "people_crossing.yaml")
    from dataclasses import replace

    off = scenario.with_profile(
        safety=replace(
            scenario.profile.safety,
            person_stop_radius_m=5.0,
            person_stop_margin_m=0.0,
            person_slow_radius_m=0.0,
            person_hold_s=0.0,
        ),
    )
    from forestnav.safety import supervisor

    original = supervisor.SafetyConfig.person_stop_distance_m
    try:
        supervisor.SafetyConfig.person_stop_distance_m = property(lambda self: -1.0)  # type: ignore[assignment]
        s = simulate(off, seed=1).summary
    finally:
        supervisor.SafetyConfig.person_stop_distance_m = original  # type: ignore[method-assign]
    assert s["unsafe_events"] > 0
