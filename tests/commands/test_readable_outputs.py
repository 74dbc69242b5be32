"""What a newcomer reads: the text summary, plan's path and exit codes, YAML 1.2 numbers, SIGTERM, dashboard URLs."""

from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from forestnav.cli import main
from forestnav.commands.plan import NO_PATH_EXIT
from forestnav.commands.run import format_summary
from forestnav.core.progress import Progress, wanted
from forestnav.dashboard.server import reachable_hosts
from forestnav.sim.scenario import parse_scenario

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"


def _summary(**over: object) -> dict[str, object]:
    s: dict[str, object] = {
        "scenario": "t", "controller": "c", "planner": "p", "seed": 1, "completed": False, "goals_reached": 0,
        "goals_total": 1, "collisions": 0, "distance_m": 12.0, "sim_time_s": 10.0, "wall_time_s": 0.1,
        "cte_mean_m": 0.012, "cte_max_m": 0.05, "cte_p95_m": 0.04, "stops": {"no_state": 1}, "unsafe_events": 0,
        "notes": [],
    }  # fmt: skip
    s.update(over)
    return s


def test_the_text_summary_shows_unsafe_events_and_notes() -> None:
    text = format_summary(_summary(unsafe_events=1201, notes=["goal 1: no path (closed)"]))
    assert "unsafe events 1201 (ticks moving while it should have stopped)" in text
    assert "  note: goal 1: no path (closed)" in text
    assert "cross-track: mean 1.2 cm, max 5.0 cm, p95 4.0 cm" in text


def test_a_completed_mission_with_a_skipped_goal_says_so() -> None:
    text = format_summary(_summary(completed=True, goals_reached=2, goals_total=3, goals_skipped=1))
    assert "completed yes: 2/3 goals (1 skipped as unreachable), 0 collisions" in text
    assert "skipped" not in format_summary(_summary(goals_skipped=0))


def test_cross_track_is_n_a_when_nothing_was_driven() -> None:
    text = format_summary(_summary(distance_m=0.008, cte_mean_m=0.0, cte_max_m=0.0, cte_p95_m=0.0))
    assert "cross-track: mean n/a, max n/a, p95 n/a" in text


def test_a_blocked_run_prints_its_note_and_no_cross_track(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", str(SCENARIOS / "planning" / "blocked_segment.yaml")]) == 0
    out = capsys.readouterr().out
    assert "note: goal 1: no path" in out
    assert "cross-track: mean n/a" in out


def test_yaml_1_2_exponents_are_numbers() -> None:
    sc = parse_scenario(
        textwrap.dedent("""
        name: t
        duration_limit_s: 1e2
        start: {x: 0, y: 0, yaw_deg: 0}
        waypoints: [[1.0e1, 0], [1e1, 5]]
        """)
    )
    assert sc.world.duration_limit_s == 100.0
    assert sc.mission.waypoints == ((10.0, 0.0), (10.0, 5.0))


def test_plan_prints_its_path_and_no_path_has_its_own_exit_code(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    grid = np.zeros((3, 4), np.uint8)
    np.save(tmp_path / "g.npy", grid)
    assert main(["plan", "--grid", str(tmp_path / "g.npy"), "--start", "0,0", "--goal", "2,3"]) == 0
    out = capsys.readouterr().out
    assert "path (row,col): 0,0 0,1 1,2 2,3" in out  # one straight step and two diagonals: 1 + 2 sqrt 2
    grid[:, 1] = 100
    np.save(tmp_path / "wall.npy", grid)
    assert main(["plan", "--grid", str(tmp_path / "wall.npy"), "--start", "0,0", "--goal", "2,3"]) == NO_PATH_EXIT == 3
    assert "no path from (0, 0) to (2, 3)" in capsys.readouterr().out


def test_argparse_errors_name_the_command_once(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", str(SCENARIOS / "square.yaml"), "--seed", "-1"]) == 2
    assert capsys.readouterr().err.startswith("forestnav run: error: argument --seed:")


def test_a_dashboard_on_every_interface_prints_reachable_addresses() -> None:
    hosts = reachable_hosts("0.0.0.0")
    assert "0.0.0.0" not in hosts and hosts[-1] == "127.0.0.1"
    assert reachable_hosts("192.168.1.7") == ["192.168.1.7"]


def test_progress_is_off_unless_stderr_is_a_terminal() -> None:
    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    assert wanted(stream=Tty()) and not wanted(json_output=True, stream=Tty()) and not wanted(stream=io.StringIO())
    bar = Progress(10, "x", enabled=False)
    bar.update(3)
    bar.close()  # a disabled bar is a no-op, and never imports tqdm's output into a pipe


@pytest.mark.timeout(120)
def test_sigterm_writes_the_summary_like_ctrl_c(tmp_path: Path) -> None:
    far = tmp_path / "far.yaml"
    far.write_text("name: far\nduration_limit_s: 80000\nstart: {x: 0, y: 0, yaw_deg: 0}\nwaypoints: [[40000, 0]]\n")
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "forestnav.cli", "run", str(far), "--out", str(out), "--json"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )  # fmt: skip
    deadline = time.monotonic() + 60
    while not out.is_dir() and time.monotonic() < deadline:  # --out is created before the run starts
        time.sleep(0.05)
    time.sleep(1.5)  # some way into the run
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert err.strip().splitlines() == ["forestnav: terminated"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is False and summary["distance_m"] > 1.0
    assert summary["error"].startswith("Terminated")
    assert (out / "trajectory.png").stat().st_size > 0


def test_run_shows_a_bar_on_a_terminal_and_none_with_json(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(sys.stdout, "isatty", lambda: True)
    monkeypatch.setenv("COLUMNS", "100")  # tqdm draws nothing on a terminal zero columns wide
    assert main(["run", str(SCENARIOS / "square.yaml")]) == 0
    err = capsys.readouterr().err
    assert "run:" in err and "sim s" in err  # a bar over simulated seconds
    assert main(["run", str(SCENARIOS / "square.yaml"), "--json"]) == 0
    assert capsys.readouterr().err == ""
