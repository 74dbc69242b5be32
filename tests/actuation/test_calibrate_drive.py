"""Drive calibration on the simulator recovers the machine's dead bands and saturation."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from forestnav.actuation.calibrate_drive import RampConfig, RampSample, calibrate_drive, fit_ramp
from forestnav.cli import main
from forestnav.core.errors import CalibrationError
from forestnav.sim.drive_backend import SimDriveBackend
from forestnav.sim.scenario import load_scenario
from forestnav.sim.tractor import TractorConfig

SQUARE = Path(__file__).resolve().parents[2] / "scenarios" / "square.yaml"


@pytest.mark.parametrize(("straight", "turn"), [(66.0, 82.0), (58.0, 90.0)])
def test_stationary_calibration_recovers_the_minimum_levels_within_3(straight: float, turn: float) -> None:
    sc = load_scenario(SQUARE)
    sc = sc.with_world(
        tractor=TractorConfig(deadband_straight_level=straight, deadband_turn_level=turn, saturation_level=110.0)
    )
    result = calibrate_drive(SimDriveBackend(sc, seed=3), RampConfig(step_level=2))
    assert abs(result.straight.min_level - straight) <= 3
    assert abs(result.turning.min_level - turn) <= 3
    assert abs(result.straight.max_level - 110) <= 3
    # the fitted slope is the machine's: 1.3 m/s over (110 - dead band) levels
    assert result.straight.slope_per_level == pytest.approx(1.3 / (110 - straight), rel=0.1)


def test_fit_ramp_on_known_samples() -> None:
    samples = [RampSample(lv, max(0.0, min(lv, 100) - 70) * 0.04) for lv in range(60, 111)]
    fit = fit_ramp(samples, moving=0.05, saturation_gain=0.02)
    assert fit.dead_band == pytest.approx(70.0, abs=1e-6)
    assert (fit.min_level, fit.max_level) == (71, 100)


def test_a_machine_that_never_moves_is_a_calibration_error() -> None:
    with pytest.raises(CalibrationError, match="moved at only 0"):
        fit_ramp([RampSample(lv, 0.0) for lv in range(40, 130)], moving=0.05, saturation_gain=0.02)


def test_cli_prints_the_table_as_json(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out = tmp_path / "drive.yaml"
    assert main(["calibrate-drive", str(SQUARE), "--step", "2", "--json", "--out", str(out)]) == 0
    table = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert abs(table["linear_min_level"] - 66) <= 3 and abs(table["angular_min_level"] - 82) <= 3
    assert "linear_min_level" in out.read_text()


def test_cli_bad_step_is_one_line_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["calibrate-drive", str(SQUARE), "--step", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--step" in err[0]


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        ([], "give SCENARIO to calibrate the simulator, or --port and --gnss"),
        ([str(SQUARE), "--port", "/dev/ttyACM0"], "not both"),
        (["--port", "/dev/ttyACM0", "--yes-the-area-is-clear"], "--port needs --gnss URL"),
        ([str(SQUARE), "--gnss", "tcp://127.0.0.1:1", "--datum", "40,-8"], "--gnss, --datum only apply to the machine"),
        ([str(SQUARE), "--yes-the-area-is-clear"], "--yes-the-area-is-clear only apply to the machine"),
        (["--port", "/dev/ttyACM0", "--gnss", "tcp://127.0.0.1:1", "--seed", "2"], "--seed only applies"),
        (["--port", "/dev/ttyACM0", "--gnss", "tcp://127.0.0.1:1"],
         "clear the area, then pass --yes-the-area-is-clear"),
        (["--port", "/dev/ttyACM0", "--gnss", "tcp://127.0.0.1:1", "--datum", "40.2", "--yes-the-area-is-clear"],
         "--datum must be two numbers"),
        (["--port", "/dev/ttyACM0", "--gnss", "tcp://127.0.0.1:1", "--datum", "140,-8", "--yes-the-area-is-clear"],
         "is not a latitude,longitude"),
        (["--port", "/nonexistent/ttyACM9", "--gnss", "tcp://127.0.0.1:1", "--yes-the-area-is-clear"],
         "cannot open serial port '/nonexistent/ttyACM9'"),
    ],
)
def test_cli_bad_machine_combinations_are_one_line_exit_2(
        capsys: pytest.CaptureFixture[str], argv: list[str], fragment: str) -> None:
    assert main(["calibrate-drive", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and fragment in err[0], err


def test_cli_without_the_clear_flag_opens_nothing(capsys: pytest.CaptureFixture[str]) -> None:
    # the port does not exist: refusing on the flag first proves nothing was opened (or moved)
    assert main(["calibrate-drive", "--port", "/nonexistent/ttyACM9", "--gnss", "tcp://127.0.0.1:1"]) == 2
    assert "cannot open" not in capsys.readouterr().err
