"""`forestnav compare`: seed and controller parsing, bad input (exit 2, one line), the
aggregation's numbers, and a small real comparison with its JSON, CSV and plots."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from forestnav.cli import main
from forestnav.commands.compare import CompareArgumentError, parse_controllers, parse_seeds
from forestnav.core.errors import UnknownPluginError
from forestnav.report.compare import aggregate, mean_sd

ROOT = Path(__file__).resolve().parents[2]
SQUARE = str(ROOT / "scenarios" / "square.yaml")


def one_line_error(capsys: pytest.CaptureFixture[str], *argv: str) -> str:
    assert main(list(argv)) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


@pytest.mark.parametrize(
    ("text", "seeds"),
    [("1-10", list(range(1, 11))), ("1,3,5", [1, 3, 5]), ("1-3,7", [1, 2, 3, 7]), ("4", [4]), ("2, 2,1", [2, 1])],
)
def test_seed_ranges_and_lists(text: str, seeds: list[int]) -> None:
    assert parse_seeds(text) == seeds


@pytest.mark.parametrize("text", ["", "a-b", "5-1", "1-", "1,,2", "-3", "1.5", "0-5000"])
def test_bad_seeds_are_refused(text: str) -> None:
    with pytest.raises(CompareArgumentError, match="--seeds"):
        parse_seeds(text)


def test_controllers_all_and_lists() -> None:
    known = ["a", "b", "c"]
    assert parse_controllers("all", known) == known
    assert parse_controllers("c, a", known) == ["c", "a"]
    with pytest.raises(UnknownPluginError, match="unknown controller 'd'; known: a, b, c"):
        parse_controllers("a,d", known)
    with pytest.raises(CompareArgumentError):
        parse_controllers(" , ", known)


def test_unknown_controller_is_one_line_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    line = one_line_error(capsys, "compare", SQUARE, "--controllers", "nonlinear,magic")
    assert "unknown controller 'magic'" in line and "pure_pursuit" in line


def test_bad_seed_range_is_one_line_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    line = one_line_error(capsys, "compare", SQUARE, "--seeds", "10-1")
    assert "--seeds" in line and "backwards" in line


def test_missing_scenario_is_one_line_exit_2(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    line = one_line_error(capsys, "compare", str(tmp_path / "nope.yaml"), "--seeds", "1")
    assert "nope.yaml" in line and "file not found" in line


def test_bad_override_is_one_line_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    line = one_line_error(capsys, "compare", SQUARE, "--seeds", "1", "--set", "tractor.terain_gain=0.7")
    assert "tractor.terain_gain" in line and "terrain_gain" in line
    line = one_line_error(capsys, "compare", SQUARE, "--seeds", "1", "--set", "novalue")
    assert "KEY=VALUE" in line
    line = one_line_error(capsys, "compare", SQUARE, "--seeds", "1", "--set", "name.x=1")
    assert "not a mapping" in line


def test_bad_jobs_is_one_line_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert "--jobs" in one_line_error(capsys, "compare", SQUARE, "--seeds", "1", "--jobs", "0")


def test_mean_and_sample_sd() -> None:
    s = mean_sd([1.0, 2.0, None, 3.0])
    assert (s.mean, s.sd, s.n) == pytest.approx((2.0, 1.0, 3))
    assert mean_sd([5.0]).sd == 0.0
    assert mean_sd([None]).mean is None


def test_aggregate_counts_completions_and_collisions() -> None:
    runs = [
        {"controller": "a", "completed": True, "collisions": 0, "cte_mean_m": 0.01, "sim_time_s": 10.0},
        {"controller": "a", "completed": False, "collisions": 2, "cte_mean_m": 0.03, "sim_time_s": 20.0},
        {"controller": "b", "completed": True, "collisions": 0, "cte_mean_m": None, "sim_time_s": 5.0},
    ]
    a, b = aggregate(runs, ["a", "b"])
    assert (a.runs, a.completed, a.completion_rate, a.collisions) == (2, 1, 0.5, 2)
    assert a.stats["cte_mean_m"].mean == pytest.approx(0.02)
    assert a.stats["sim_time_s"].sd == pytest.approx(7.0710678)
    assert b.stats["cte_mean_m"].n == 0 and b.stats["cte_max_m"].mean is None


def test_a_small_comparison_prints_the_table_and_json_and_writes_csv_and_plots(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    out = tmp_path / "cmp"
    argv = ["compare", SQUARE, "--controllers", "nonlinear,pure_pursuit", "--seeds", "1-2", "--json", "--out", str(out)]
    assert main(argv) == 0
    captured = capsys.readouterr()
    stdout = captured.out.strip().splitlines()
    assert any(line.startswith("pure_pursuit") and "2/2" in line for line in stdout)
    obj = json.loads(stdout[-1])
    assert obj["seeds"] == [1, 2] and set(obj["controllers"]) == {"nonlinear", "pure_pursuit"}
    nl = obj["controllers"]["nonlinear"]
    assert nl["completion_rate"] == 1.0 and nl["collisions"] == 0
    runs = [r for r in obj["runs"] if r["controller"] == "nonlinear"]
    assert nl["cte_mean_m"]["mean"] == pytest.approx(sum(r["cte_mean_m"] for r in runs) / 2)
    assert 0.0 < nl["cte_mean_m"]["mean"] <= 0.03
    assert captured.err == ""  # no progress bar when stderr is not a terminal
    with (out / "compare.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [r["controller"] for r in rows] == ["nonlinear", "pure_pursuit"]
    assert float(rows[0]["cte_mean_m_mean"]) == pytest.approx(nl["cte_mean_m"]["mean"], rel=1e-5)
    for name in ("indices.png", "trajectories.png", "trajectory_nonlinear.png", "trajectory_pure_pursuit.png"):
        assert (out / name).stat().st_size > 10_000, name


def test_set_overrides_a_nested_scenario_key(capsys: pytest.CaptureFixture[str]) -> None:
    def time_s(*extra: str) -> float:
        assert main(["compare", SQUARE, "--controllers", "nonlinear", "--seeds", "1", "--json", *extra]) == 0
        return float(json.loads(capsys.readouterr().out.strip().splitlines()[-1])["runs"][0]["sim_time_s"])

    base = time_s()
    slow = time_s("--set", "tractor.terrain_gain=0.7")
    assert slow > 1.2 * base  # the tracks give 70 % of their speed: the mission takes longer
