"""`calibrate-drive` shows a progress bar over its ramp levels on a terminal; none with --json or when piped."""

from __future__ import annotations

import io
import sys
from pathlib import Path
from typing import ClassVar

import pytest

import forestnav.core.progress as progress
from forestnav.actuation.calibrate_drive import RampConfig, calibrate_drive, ramp_steps
from forestnav.cli import main
from forestnav.commands.calibrate_drive import calibrate_on
from forestnav.core.types import TrackLevels

SQUARE = str(Path(__file__).resolve().parents[2] / "scenarios" / "square.yaml")


class LinearMachine:
    """A drive backend whose speed grows linearly past a dead band of 60 and saturates at 100."""

    def __init__(self) -> None:
        self.held: list[TrackLevels] = []
        self.stopped = 0

    def hold(self, levels: TrackLevels, duration_s: float, measure_s: float) -> tuple[float, float]:
        self.held.append(levels)
        lv = abs(levels.right)
        v = 0.02 * max(0.0, min(lv, 100) - 60)
        return (0.0, v) if levels.left != levels.right else (v, 0.0)

    def rest(self, duration_s: float) -> None:
        pass

    def stop(self) -> None:
        self.stopped += 1


class Recorder:
    """Stands in for progress.Progress: records what the command asks of its bar."""

    made: ClassVar[list[Recorder]] = []

    def __init__(self, total: float | None, desc: str, *, enabled: bool, unit: str = "it") -> None:
        self.total, self.desc, self.enabled, self.unit, self.ticks, self.closed = total, desc, enabled, unit, 0, False
        Recorder.made.append(self)

    def update(self, n: float = 1) -> None:
        self.ticks += int(n)

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.closed = True


@pytest.mark.parametrize(("step", "levels"), [(1, 91), (2, 46), (5, 19)])
def test_calibrate_drive_ticks_once_per_held_level(step: int, levels: int) -> None:
    cfg = RampConfig(step_level=step)
    ticks: list[int] = []
    machine = LinearMachine()
    calibrate_drive(machine, cfg, on_level=lambda: ticks.append(len(machine.held)))
    assert ramp_steps(cfg) == 2 * levels
    assert ticks == list(range(1, 2 * levels + 1))  # one tick after each hold, straight then turning


def test_calibrate_on_the_machine_ticks_and_still_stops_the_machine() -> None:
    ticks: list[None] = []
    machine = LinearMachine()
    result = calibrate_on(machine, RampConfig(step_level=2), lambda: ticks.append(None))
    assert len(ticks) == 92 and machine.stopped == 1
    assert (result.straight.min_level, result.straight.max_level) == (61, 100)


@pytest.mark.parametrize(("json_flag", "enabled"), [(False, True), (True, False)])
def test_the_command_sizes_the_bar_to_the_ramps_and_turns_it_off_with_json(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], json_flag: bool, enabled: bool
) -> None:
    Recorder.made = []
    monkeypatch.setattr(progress, "Progress", Recorder)
    monkeypatch.setattr(progress, "wanted", lambda json_output=False, stream=None: not json_output)
    argv = ["calibrate-drive", SQUARE, "--step", "3"] + (["--json"] if json_flag else [])
    assert main(argv) == 0
    (bar,) = Recorder.made
    assert (bar.total, bar.ticks, bar.enabled, bar.closed) == (62, 62, enabled, True)  # 31 levels, twice
    assert bar.desc == "calibrate-drive" and bar.unit == "level"
    capsys.readouterr()


class FakeTerminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_a_terminal_gets_a_tqdm_bar_on_stderr_and_a_pipe_gets_none(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    tty = FakeTerminal()
    monkeypatch.setattr(sys, "stderr", tty)
    assert main(["calibrate-drive", SQUARE, "--step", "3"]) == 0
    assert "calibrate-drive:   0%" in tty.getvalue() and "0/62" in tty.getvalue()
    assert "straight: moves from level" in capsys.readouterr().out  # the table stays on stdout
    quiet = FakeTerminal()
    monkeypatch.setattr(sys, "stderr", quiet)
    assert main(["calibrate-drive", SQUARE, "--step", "3", "--json"]) == 0
    assert quiet.getvalue() == ""
    monkeypatch.undo()
    assert main(["calibrate-drive", SQUARE, "--step", "3"]) == 0
    assert capsys.readouterr().err == ""  # not a terminal: no bar
