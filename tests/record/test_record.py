"""Run records: read back message by message against the simulator's trace; failed and interrupted runs."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader

from forestnav.core.types import GnssFix, Measurement
from forestnav.record import sink as S
from forestnav.record.reader import read_record
from forestnav.record.sim import SimRecording
from forestnav.sim.runner import RunResult, simulate
from forestnav.sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
SQUARE = ROOT / "scenarios" / "square.yaml"


def record_run(
    path: Path, scenario_path: Path = SQUARE, background: bool = True, **kw: Any
) -> tuple[RunResult, list[GnssFix]]:
    sc = load_scenario(scenario_path)
    rec = SimRecording(sc, str(path), background=background)
    fixes: list[GnssFix] = []

    def on_measurements(t: float, ms: list[Measurement]) -> None:
        fixes.extend(m for m in ms if isinstance(m, GnssFix))
        rec.on_measurements(t, ms)

    result = None
    try:
        result = simulate(sc, on_tick=rec.on_tick, on_measurements=on_measurements, **kw)  # type: ignore[arg-type]
    finally:
        rec.close(result.summary if result is not None else None)
    return result, fixes


@pytest.fixture(scope="module")
def square(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, RunResult, list[GnssFix]]:
    path = tmp_path_factory.mktemp("rec") / "square.mcap"
    result, fixes = record_run(path)
    return path, result, fixes


def test_every_tick_topic_has_one_message_per_tick_and_values_equal_the_trace(square: Any) -> None:
    path, result, _ = square
    rec = read_record(path)
    tr = result.trace
    n = len(tr.t_s)
    assert n > 1000
    for topic in (*S.TICK_TOPICS, S.T_TRUE_POSE):
        assert rec.counts[topic] == n, topic
    tk = rec.ticks
    np.testing.assert_array_equal(tk["t_s"], tr.t_s)  # JSON keeps a float's repr: the round trip is exact
    np.testing.assert_array_equal(tk["true_x_m"], tr.x_m)
    np.testing.assert_array_equal(tk["true_y_m"], tr.y_m)
    np.testing.assert_array_equal(tk["est_x_m"], tr.est_x_m)
    np.testing.assert_array_equal(tk["est_y_m"], tr.est_y_m)
    np.testing.assert_array_equal(tk["filtered_yaw_rad"], tr.est_yaw_rad)
    np.testing.assert_array_equal(tk["true_yaw_rad"], tr.yaw_rad)
    np.testing.assert_array_equal(tk["cmd_v_mps"], tr.v_cmd_mps)
    np.testing.assert_array_equal(tk["cmd_w_radps"], tr.w_cmd_radps)
    np.testing.assert_array_equal(tk["cmd_left_level"], tr.left_level)
    np.testing.assert_array_equal(tk["cmd_right_level"], tr.right_level)
    np.testing.assert_array_equal(tk["goal_index"], tr.goal_index)
    assert tk["action"] == tr.action and tk["reason"] == tr.reason and tk["phase"] == tr.phase
    fix_names = {0: "none", 1: "single", 2: "dgps", 3: "rtk_float", 4: "rtk_fixed"}
    assert tk["fix_mode"] == [fix_names[m] for m in tr.fix_mode]
    # the pose's quaternion carries the yaw
    with path.open("rb") as f:
        for k, (_, _, msg) in enumerate(make_reader(f).iter_messages(topics=[S.T_POSE])):
            q = __import__("json").loads(msg.data)["pose"]["orientation"]
            assert 2 * math.atan2(q["z"], q["w"]) == pytest.approx(tr.est_yaw_rad[k], abs=1e-12)
            assert msg.log_time == round(tr.t_s[k] * 1e9)


def test_cross_track_indices_from_the_record_equal_the_run_summary(square: Any) -> None:
    path, result, _ = square
    rec = read_record(path)
    cte = rec.ticks["cte_m"]
    scored = cte[~np.isnan(cte)]
    s = result.summary
    assert scored.size > 800
    assert scored.mean() == pytest.approx(s["cte_mean_m"], rel=1e-12)
    assert scored.max() == pytest.approx(s["cte_max_m"], rel=1e-12)
    assert scored.var() == pytest.approx(s["cte_var_m2"], rel=1e-9)
    assert np.percentile(scored, 95) == pytest.approx(s["cte_p95_m"], rel=1e-12)
    assert rec.summary is not None and rec.summary["goals_reached"] == 4 and rec.error is None


def test_gnss_fixes_and_fix_modes_are_recorded_one_for_one(square: Any) -> None:
    path, _, fixes = square
    rec = read_record(path)
    assert rec.counts[S.T_GNSS] == rec.counts[S.T_GNSS_STATUS] == len(fixes) > 600
    np.testing.assert_array_equal(rec.gnss["lat"], [f.lat_deg for f in fixes])
    np.testing.assert_array_equal(rec.gnss["lon"], [f.lon_deg for f in fixes])
    np.testing.assert_array_equal(rec.gnss["h_sigma_m"], [f.h_sigma_m for f in fixes])
    assert rec.gnss["mode"] == [f.mode.label for f in fixes]


def test_references_mission_and_goal_events_are_recorded(square: Any) -> None:
    path, result, _ = square
    rec = read_record(path)
    assert rec.mission is not None and rec.mission["waypoints"] == [[8, 0], [8, 8], [0, 8], [0, 0]]
    assert [r["goal_index"] for r in rec.references] == [0, 1, 2, 3]
    assert rec.references[1]["segment"] == {"x0_m": 8, "y0_m": 0, "x1_m": 8, "y1_m": 8}
    reached = [lg for lg in rec.logs if lg["message"].startswith("goal ")]
    assert [lg["message"] for lg in reached] == [f"goal {k} reached" for k in range(1, 5)]  # counted from 1
    first_goal1 = result.trace.goal_index.index(1)
    assert reached[0]["t_s"] == pytest.approx(result.trace.t_s[first_goal1])
    with path.open("rb") as f:
        reader = make_reader(f)
        schemas = {
            c.topic: reader.get_summary().schemas[c.schema_id].name for c in reader.get_summary().channels.values()
        }
    assert schemas[S.T_POSE] == "foxglove.PoseInFrame" and schemas[S.T_GNSS] == "foxglove.LocationFix"
    assert schemas[S.T_LOG] == "foxglove.Log" and schemas[S.T_PATH] == "foxglove.SceneUpdate"


def test_the_writer_process_and_the_inline_writer_write_the_same_messages(square: Any, tmp_path: Path) -> None:
    path, _, _ = square
    inline = tmp_path / "inline.mcap"
    record_run(inline, background=False)

    def messages(p: Path) -> list[tuple[str, int, bytes]]:
        with p.open("rb") as f:
            return [(c.topic, m.log_time, m.data) for _, c, m in make_reader(f).iter_messages()]

    a, b = messages(path), messages(inline)
    summary_topic = [k for k, (topic, _, _) in enumerate(a) if topic == S.T_SUMMARY]
    for k in summary_topic:  # the summaries differ by wall time only
        a[k] = b[k] = (a[k][0], a[k][1], b"")
    assert len(a) == len(b) and a == b


def test_an_estop_scenario_records_the_stop_and_its_reason(tmp_path: Path) -> None:
    path = tmp_path / "estop.mcap"
    result, _ = record_run(path, ROOT / "scenarios" / "square_estop.yaml")
    rec = read_record(path)
    tk = rec.ticks
    pressed = np.array(tk["estop_pressed"])
    t = tk["t_s"]
    assert pressed[(t >= 12.0) & (t < 17.0)].all() and not pressed[t < 12.0].any()
    in_stop = [r for r, tt in zip(tk["reason"], t, strict=True) if 12.0 <= tt < 17.0]
    assert set(in_stop) == {"estop"}
    assert any(lg["message"] == "stop: estop" and lg["t_s"] == pytest.approx(12.0) for lg in rec.logs)
    assert result.summary["stops"].get("estop") == 1


def test_a_run_that_fails_halfway_still_leaves_a_readable_record(tmp_path: Path) -> None:
    path = tmp_path / "failed.mcap"

    class Boom(RuntimeError):
        pass

    sc = load_scenario(SQUARE)
    rec = SimRecording(sc, str(path))
    ticks = 0

    def on_tick(tick: Any, pose: Any) -> None:
        nonlocal ticks
        rec.on_tick(tick, pose)
        ticks += 1
        if ticks == 300:
            raise Boom("controller exploded")

    with pytest.raises(Boom) as err:
        try:
            simulate(sc, on_tick=on_tick, on_measurements=rec.on_measurements)
        except BaseException as e:
            rec.close(e.partial_result.summary, e)  # type: ignore[attr-defined]
            raise
    assert err.value.partial_result is not None  # type: ignore[attr-defined]
    back = read_record(path)
    assert back.n_ticks == 300 and back.counts[S.T_COMMAND] == 300
    assert back.error == "Boom: controller exploded" and not back.interrupted
    assert back.summary is not None and back.summary["sim_time_s"] == pytest.approx(299 * 0.05)


def _start_cli(tmp_path: Path, out: Path) -> subprocess.Popen[bytes]:
    # complex.yaml without a planner waits at its first obstacle until its 600 s limit, paced by the dashboard at
    # 40x real time (15 s), so the signal always finds the run going
    scenario = str(ROOT / "scenarios" / "complex.yaml")
    return subprocess.Popen(
        [sys.executable, "-m", "forestnav.cli", "run", scenario, "--planner", "straight", "--record", str(out),
         "--dashboard", "--port", "0", "--speed", "40"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        cwd=tmp_path,
        # a test run started in the background by a script inherits SIGINT ignored, and Python then never turns
        # it into KeyboardInterrupt: the child gets the default back, as a terminal's Ctrl-C would find it
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def _wait_for_ticks(out: Path, proc: subprocess.Popen[bytes]) -> None:
    deadline = time.monotonic() + 60
    while out.stat().st_size < 64 * 1024 if out.exists() else True:  # the first chunk reached the disk
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else b""
        assert time.monotonic() < deadline
        time.sleep(0.05)


def test_ctrl_c_leaves_a_valid_record_marked_interrupted(tmp_path: Path) -> None:
    out = tmp_path / "ctrl_c.mcap"
    proc = _start_cli(tmp_path, out)
    _wait_for_ticks(out, proc)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    rec = read_record(out)
    assert rec.interrupted and rec.error == "KeyboardInterrupt"
    assert 0 < rec.n_ticks < 12001 and rec.counts[S.T_STATE] == rec.n_ticks
    assert rec.summary is not None and rec.summary["sim_time_s"] == pytest.approx(rec.ticks["t_s"][-1], abs=0.06)


def test_a_killed_run_still_leaves_a_readable_record(tmp_path: Path) -> None:
    out = tmp_path / "killed.mcap"
    proc = _start_cli(tmp_path, out)
    _wait_for_ticks(out, proc)
    os.kill(proc.pid, signal.SIGKILL)  # no finally runs: the writer process finishes the file on end of input
    proc.communicate(timeout=60)
    deadline = time.monotonic() + 30
    while True:
        try:
            rec = read_record(out)
            break
        except Exception:
            assert time.monotonic() < deadline
            time.sleep(0.1)
    assert rec.error is not None and "input ended" in rec.error
    assert rec.n_ticks > 100 and rec.counts[S.T_POSE] == rec.n_ticks
