"""Whole missions in the simulator: the foundation's done-when figures."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from forestnav.cli import main
from forestnav.sim.runner import simulate
from forestnav.sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
SC = ROOT / "scenarios"
CONTRACT_KEYS = {
    "scenario", "controller", "planner", "seed", "completed", "goals_reached", "goals_total", "collisions",
    "min_clearance_m", "cte_mean_m", "cte_max_m", "cte_var_m2", "cte_p95_m", "distance_m", "sim_time_s",
    "wall_time_s", "min_person_distance_m", "unsafe_events", "stops",
}  # fmt: skip
COVERAGE_KEYS = ["coverage_pct", "uncovered_m2", "overlap_pct", "worked_m2"]  # right after the contract's keys


def run_json(capsys: pytest.CaptureFixture[str], *argv: str) -> dict[str, object]:
    assert main(["run", *argv, "--json"]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    out: dict[str, object] = json.loads(last)
    return out


def test_square_meets_the_foundation_bounds(capsys: pytest.CaptureFixture[str]) -> None:
    s = run_json(capsys, str(SC / "square.yaml"), "--seed", "1")
    assert set(s) >= CONTRACT_KEYS | set(COVERAGE_KEYS)
    assert s["completed"] is True
    assert (s["goals_reached"], s["goals_total"], s["collisions"]) == (4, 4, 0)
    assert s["cte_mean_m"] <= 0.05  # type: ignore[operator]
    assert s["cte_max_m"] <= 0.30  # type: ignore[operator]
    assert 30.0 < s["distance_m"] < 34.0  # type: ignore[operator]


def test_every_run_measures_coverage_right_after_the_contract_keys() -> None:
    r = simulate(load_scenario(SC / "square.yaml"), seed=1)
    keys = list(r.summary)
    at = keys.index("stops") + 1
    assert keys[at : at + 4] == COVERAGE_KEYS
    s = r.summary
    # the 8 m square's four 1.2 m swaths (36.96 m2 with the corners counted once): the front tool, 1.3 m ahead,
    # misses the first 0.7 m of the first line and the inner corner after each pivot; the rest is worked
    assert r.coverage is not None and r.coverage.coverable_m2 == pytest.approx(36.96, abs=0.05)
    assert 85.0 < s["coverage_pct"] < 95.0
    assert s["uncovered_m2"] == pytest.approx(r.coverage.coverable_m2 * (1 - s["coverage_pct"] / 100), abs=1e-9)
    assert 30.0 < s["worked_m2"] < 36.96
    assert 0.0 <= s["overlap_pct"] < 3.0


def test_a_failed_run_still_reports_its_coverage() -> None:
    def fail(tick: object, pose: object) -> None:
        if getattr(tick, "t_s", 0.0) >= 10.0:
            raise RuntimeError("sink failed")

    with pytest.raises(RuntimeError) as err:
        simulate(load_scenario(SC / "square.yaml"), seed=1, on_tick=fail)
    s = err.value.partial_result.summary  # type: ignore[attr-defined]
    assert s["error"] == "RuntimeError: sink failed"
    assert 0.0 < s["coverage_pct"] < 40.0 and s["worked_m2"] > 5.0  # about 8 m of the first line in 10 s


def test_a_failed_run_whose_coverage_cannot_be_measured_keeps_its_own_error_and_summary(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import forestnav.sim.runner as runner

    def fail(tick: object, pose: object) -> None:
        if getattr(tick, "t_s", 0.0) >= 2.0:
            raise RuntimeError("sink failed")

    def broken(*args: object) -> None:
        raise ValueError("no raster")

    monkeypatch.setattr(runner, "trace_coverage", broken)
    with pytest.raises(RuntimeError, match="sink failed") as err:
        runner.simulate(load_scenario(SC / "square.yaml"), seed=1, on_tick=fail)
    s = err.value.partial_result.summary  # type: ignore[attr-defined]
    assert s["error"] == "RuntimeError: sink failed" and s["distance_m"] > 0.5
    assert all(s[k] is None for k in COVERAGE_KEYS)


def test_same_scenario_and_seed_give_the_same_run(capsys: pytest.CaptureFixture[str]) -> None:
    a = run_json(capsys, str(SC / "square.yaml"), "--seed", "1")
    b = run_json(capsys, str(SC / "square.yaml"), "--seed", "1")
    a.pop("wall_time_s")
    b.pop("wall_time_s")
    assert a == b


def test_another_seed_gives_another_run(capsys: pytest.CaptureFixture[str]) -> None:
    a = run_json(capsys, str(SC / "square.yaml"), "--seed", "1")
    b = run_json(capsys, str(SC / "square.yaml"), "--seed", "2")
    assert a["cte_mean_m"] != b["cte_mean_m"]


def test_estop_zeroes_command_from_the_press_tick_until_release_then_completes() -> None:
    sc = load_scenario(SC / "square_estop.yaml")
    press = sc.world.estop[0]
    r = simulate(sc)
    tr = r.trace
    inside = [k for k, t in enumerate(tr.t_s) if press.t_s <= t < press.t_s + press.duration_s]
    assert inside and tr.t_s[inside[0]] == pytest.approx(press.t_s)  # the first zero tick is the press tick
    assert tr.v_cmd_mps[inside[0] - 1] > 0.1  # it was driving just before: the test is not vacuous
    for k in inside:
        assert (tr.v_cmd_mps[k], tr.w_cmd_radps[k], tr.left_level[k], tr.right_level[k]) == (0.0, 0.0, 0, 0)
        assert tr.reason[k] == "estop"
    after = inside[-1] + 1
    assert tr.reason[after] != "estop"
    assert r.summary["completed"] is True and r.summary["goals_reached"] == 4
    assert r.summary["stops"]["estop"] == 1


@pytest.mark.parametrize("name", ["three_obstacles_right", "three_obstacles_left", "complex"])
def test_obstacle_scenarios_stop_safely_without_a_planner(name: str) -> None:
    sc = load_scenario(SC / f"{name}.yaml").with_world(duration_limit_s=60.0)
    r = simulate(sc, planner="straight")
    s = r.summary
    assert s["collisions"] == 0
    assert s["min_clearance_m"] is not None and s["min_clearance_m"] > 0.5
    assert s["stops"].get("obstacle", 0) >= 1
    assert s["completed"] is False


def test_multipath_completes_with_centimetre_tracking() -> None:
    s = simulate(load_scenario(SC / "multipath.yaml")).summary
    assert s["completed"] is True and s["goals_reached"] == 7
    assert s["cte_mean_m"] <= 0.05
    assert s["cte_max_m"] <= 0.30


def test_out_writes_summary_and_trajectory(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", str(SC / "square.yaml"), "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["completed"] is True
    png = (tmp_path / "trajectory.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    assert "completed yes" in capsys.readouterr().out


def test_a_run_that_fails_halfway_still_writes_its_summary(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from forestnav import navigator

    calls = {"n": 0}
    original = navigator.Navigator.step

    def failing(self: navigator.Navigator, now_s: float, measurements: object) -> object:
        calls["n"] += 1
        if calls["n"] == 200:
            raise RuntimeError("sensor driver crashed")
        return original(self, now_s, measurements)  # type: ignore[arg-type]

    monkeypatch.setattr(navigator.Navigator, "step", failing)
    with pytest.raises(RuntimeError):
        main(["run", str(SC / "square.yaml"), "--out", str(tmp_path)])
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["error"] == "RuntimeError: sensor driver crashed"
    assert summary["sim_time_s"] == pytest.approx(199 * 0.05)
    assert (tmp_path / "trajectory.png").exists()


@pytest.mark.parametrize("path", sorted(SC.glob("*.yaml")), ids=lambda p: p.stem)
def test_every_shipped_scenario_loads(path: Path) -> None:
    sc = load_scenario(path)
    assert sc.waypoints
