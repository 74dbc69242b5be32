"""Every bad-input case of `forestnav run`: exit code 2 and one line naming the problem."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from forestnav.cli import main

GOOD = """
name: t
start: {x: 0, y: 0, yaw_deg: 0}
waypoints: [[5, 0]]
"""


def run_cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str]:
    code = main(list(argv))
    return code, capsys.readouterr().err


def write(tmp_path: Path, text: str) -> str:
    p = tmp_path / "s.yaml"
    p.write_text(textwrap.dedent(text))
    return str(p)


def assert_one_line(err: str, *fragments: str) -> None:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for f in fragments:
        assert f in lines[0], (f, lines[0])


def test_missing_file_is_one_line_exit_2(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, err = run_cli(capsys, "run", str(tmp_path / "nope.yaml"))
    assert code == 2
    assert_one_line(err, "nope.yaml", "file not found")


def test_not_yaml_names_line_and_column(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, err = run_cli(capsys, "run", write(tmp_path, "name: [unclosed\nstart: {x: 0\n"))
    assert code == 2
    assert_one_line(err, "s.yaml", "not valid YAML at line")


def test_yaml_that_is_not_a_mapping(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, err = run_cli(capsys, "run", write(tmp_path, "- 1\n- 2\n"))
    assert code == 2
    assert_one_line(err, "must be a YAML mapping")


def test_misspelt_top_level_key_suggests_the_known_one(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, err = run_cli(capsys, "run", write(tmp_path, GOOD + "waypionts: []\n"))
    assert code == 2
    assert_one_line(err, "waypionts", "did you mean 'waypoints'")


def test_misspelt_nested_key_names_its_path(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, err = run_cli(capsys, "run", write(tmp_path, GOOD + "tractor: {lag_sec: 0.3}\n"))
    assert code == 2
    assert_one_line(err, "tractor.lag_sec", "did you mean 'lag_s'")


def test_misspelt_obstacle_key(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, err = run_cli(
        capsys, "run", write(tmp_path, GOOD + "obstacles: [{shape: circle, x: 1, y: 1, radius: 1, raduis: 2}]\n")
    )
    assert code == 2
    assert_one_line(err, "obstacles[0].raduis", "did you mean 'radius'")


def test_missing_required_key(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, err = run_cli(capsys, "run", write(tmp_path, "name: t\nstart: {x: 0, y: 0}\n"))
    assert code == 2
    assert_one_line(err, "waypoints", "required key is missing")


def test_wrong_type_names_path_and_expected_form(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, err = run_cli(capsys, "run", write(tmp_path, GOOD.replace("x: 0,", "x: east,")))
    assert code == 2
    assert_one_line(err, "start.x", "expected a number", "'east'")


def test_waypoint_of_wrong_shape(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, err = run_cli(capsys, "run", write(tmp_path, GOOD.replace("[[5, 0]]", "[[5, 0], [1, 2, 3]]")))
    assert code == 2
    assert_one_line(err, "waypoints[1]", "expected a point [x, y]")


def test_unknown_obstacle_shape_lists_known(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, err = run_cli(capsys, "run", write(tmp_path, GOOD + "obstacles: [{shape: cirlce, x: 1, y: 1}]\n"))
    assert code == 2
    assert_one_line(err, "obstacles[0].shape", "circle, box, polygon", "did you mean 'circle'")


def test_unknown_gnss_mode(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, err = run_cli(capsys, "run", write(tmp_path, GOOD + "gnss: {events: [{t_s: 3, mode: rtk_fix}]}\n"))
    assert code == 2
    assert_one_line(err, "gnss.events[0].mode", "rtk_fixed")


def test_latlon_waypoint_without_datum(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, err = run_cli(capsys, "run", write(tmp_path, GOOD.replace("[[5, 0]]", "[{lat: 40.2, lon: -8.4}]")))
    assert code == 2
    assert_one_line(err, "waypoints[0]", "needs a 'datum'")


def test_negative_duration(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, err = run_cli(capsys, "run", write(tmp_path, GOOD + "duration_limit_s: -1\n"))
    assert code == 2
    assert_one_line(err, "duration_limit_s", "positive")


def test_inconsistent_drive_train(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, err = run_cli(capsys, "run", write(tmp_path, GOOD + "tractor: {deadband_straight_level: 120}\n"))
    assert code == 2
    assert_one_line(err, "tractor", "deadband_straight_level must be below saturation_level")


def test_unknown_controller_in_scenario_lists_known(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, err = run_cli(capsys, "run", write(tmp_path, GOOD + "controller: nonlinearr\n"))
    assert code == 2
    assert_one_line(err, "controller", "unknown controller 'nonlinearr'", "nonlinear")


def test_unknown_controller_on_cli(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, err = run_cli(capsys, "run", write(tmp_path, GOOD), "--controller", "magic")
    assert code == 2
    assert_one_line(err, "unknown controller 'magic'")


def test_bad_cli_argument_is_one_line_exit_2(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    assert main(["run", write(tmp_path, GOOD), "--seed", "one"]) == 2
    assert_one_line(capsys.readouterr().err, "--seed", "a seed is an integer")


def test_empty_file(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, err = run_cli(capsys, "run", write(tmp_path, ""))
    assert code == 2
    assert_one_line(err, "empty")


def test_deg_and_rad_both_given(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, err = run_cli(
        capsys, "run", write(tmp_path, GOOD + "motion: {align_tolerance_deg: 4, align_tolerance_rad: 0.1}\n")
    )
    assert code == 2
    assert_one_line(err, "motion.align_tolerance_deg", "not both")
