"""Replay as a library: the recorded setup is the run's, and a changed profile differs exactly where predicted."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import pytest

from forestnav.config.documents import dump_yaml
from forestnav.config.profile import profile_to_dict
from forestnav.control.nonlinear import NonlinearConfig
from forestnav.core.types import EStop, Measurement
from forestnav.record.replay import RecordedRun, load_run, replay, replay_run
from forestnav.record.sim import SimRecording
from forestnav.record.writer import RecordError, RunRecorder
from forestnav.sim.runner import RunResult, run_profile, simulate
from forestnav.sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
SQUARE = ROOT / "scenarios" / "square.yaml"


@pytest.fixture(scope="module")
def square(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, RunResult, RecordedRun]:
    path = tmp_path_factory.mktemp("replay") / "square.mcap"
    sc = load_scenario(SQUARE)
    rec = SimRecording(sc, str(path))
    result = None
    try:
        result = simulate(sc, on_tick=rec.on_tick, on_measurements=rec.on_measurements)
    finally:
        rec.close(result.summary if result is not None else None)
    return path, result, load_run(path)


def test_the_recorded_setup_is_what_the_run_assembled_its_navigator_from(square: Any) -> None:
    _, result, run = square
    sc = result.scenario
    # the YAML texts compare NaN fields of the calibration too (NaN != NaN as floats)
    assert dump_yaml(profile_to_dict(run.profile)) == dump_yaml(profile_to_dict(result.profile))
    assert run.profile.magnetometer is not None  # the calibration installed on the simulated box
    assert run.mission.declination_rad == sc.mission.declination_rad  # exact: recorded in radians
    assert run.mission.waypoints == ((8.0, 0.0), (8.0, 8.0), (0.0, 8.0), (0.0, 0.0))
    assert run.start_xy == (0.0, 0.0)
    n = len(result.trace.t_s)
    assert len(run.inputs) == len(run.decisions) == n > 1000
    assert [t for t, _ in run.inputs] == result.trace.t_s


def test_replaying_with_the_recorded_setup_gives_every_tick_the_same_decision(square: Any) -> None:
    path, result, _ = square
    r = replay(path)
    n = len(result.trace.t_s)
    assert (r.ticks, r.compared, r.differing) == (n, n, 0)
    assert r.first_difference is None and r.error is None and r.differing_fields == {}
    assert (r.controller, r.planner, r.estimator, r.mission) == ("nonlinear", "straight", "ekf", "square")


def test_a_stronger_heading_gain_first_differs_where_the_controller_first_drives(square: Any) -> None:
    _, _, run = square
    driving = [k for k, d in enumerate(run.decisions) if d.phase == "track" and d.action != "stop"]
    moving = [k for k, d in enumerate(run.decisions) if d.v_mps or d.w_radps]
    k = driving[0]
    assert k == moving[0] > 0  # before it the machine stands (no state yet, or aligning with zero wanted speed)
    assert all(d.phase != "track" or d.action == "stop" for d in run.decisions[:k])
    cfg = run.profile.controllers.get("nonlinear", NonlinearConfig())
    stronger = dataclasses.replace(cfg, heading_kp_per_s=1.1 * cfg.heading_kp_per_s)
    r = replay_run(run, profile=dataclasses.replace(run.profile, controllers={"nonlinear": stronger}))
    d = r.first_difference
    assert d is not None and d.tick == k and d.t_s == run.inputs[k][0]
    assert "w_radps" in d.fields  # the heading gain acts on the yaw rate first
    recorded, replayed = d.fields["w_radps"]
    assert recorded == run.decisions[k].w_radps and abs(replayed) > abs(recorded)
    assert r.compared == len(run.decisions) and r.differing > len(run.decisions) // 2


def test_raised_track_levels_change_the_levels_of_every_moving_tick_and_nothing_else(square: Any) -> None:
    _, _, run = square
    dr = run.profile.drive
    raised = dataclasses.replace(
        dr, linear_min_level=dr.linear_min_level + 1, linear_max_level=dr.linear_max_level + 1,
        angular_min_level=dr.angular_min_level + 1, angular_max_level=dr.angular_max_level + 1,
    )  # fmt: skip
    r = replay_run(run, profile=dataclasses.replace(run.profile, drive=raised))
    left = [k for k, d in enumerate(run.decisions) if d.left_level]
    right = [k for k, d in enumerate(run.decisions) if d.right_level]
    first = min(left[0], right[0])
    d = r.first_difference
    assert d is not None and d.tick == first
    was = run.decisions[first]
    expected = {name: (v, v + (1 if v > 0 else -1)) for name, v in (("left_level", was.left_level),
                                                                       ("right_level", was.right_level)) if v}
    assert d.fields == expected  # one level more, away from zero
    # levels do not feed back into the navigator: each non-zero level moves by one, every other field stays
    assert r.differing_fields == {"left_level": len(left), "right_level": len(right)}
    assert r.differing == len(set(left) | set(right)) > len(run.decisions) // 2


def test_a_run_that_died_inside_a_tick_replays_the_ticks_it_decided(tmp_path: Path) -> None:
    path = tmp_path / "died.mcap"
    sc = load_scenario(SQUARE)
    rec = SimRecording(sc, str(path))
    seen = 0

    def on_measurements(t_s: float, ms: list[Measurement]) -> None:
        nonlocal seen
        rec.on_measurements(t_s, ms)
        seen += 1
        if seen == 301:
            raise RuntimeError("sensor box unplugged")  # after tick 300's inputs, before its decision

    with pytest.raises(RuntimeError) as err:
        try:
            simulate(sc, on_tick=rec.on_tick, on_measurements=on_measurements)  # type: ignore[arg-type]
        except BaseException as e:
            rec.close(e.partial_result.summary, e)  # type: ignore[attr-defined]
            raise
    assert "unplugged" in str(err.value)
    r = replay(path)
    assert (r.ticks, r.compared, r.differing, r.error) == (301, 300, 0, None)


def test_a_start_from_the_estimate_is_recorded_as_none(tmp_path: Path) -> None:
    path = tmp_path / "machine.mcap"
    sc = load_scenario(SQUARE)
    with RunRecorder(path, background=False) as rec:
        rec.setup(profile=run_profile(sc, "stanley"), mission=sc.mission, start_xy=None)
        rec.measurements(0.0, [EStop(0.0, False)])
        with pytest.raises(RecordError, match="recorded once"):
            rec.setup(profile=run_profile(sc), mission=sc.mission, start_xy=None)
    run = load_run(path)
    assert run.start_xy is None and run.profile.controller == "stanley"
    assert run.inputs == ((0.0, (EStop(0.0, False, False),)),) and run.decisions == ()
    r = replay_run(run)
    assert (r.ticks, r.compared, r.first_difference) == (1, 0, None)
