"""`forestnav plan`: exact cost with --weights 1,0,0, JSON shape, and every bad input -> exit 2, one line."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from forestnav.cli import main
from forestnav.commands.plan import NO_PATH_EXIT

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "planning"))
from planning_oracle import grid_graph_distances


def run_cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def save(tmp_path: Path, arr: np.ndarray, name: str = "g.npy") -> str:
    p = tmp_path / name
    np.save(p, arr)
    return str(p)


@pytest.mark.parametrize("seed", range(3))
def test_exact_weights_return_the_shortest_path_cost(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], seed: int
) -> None:
    rng = np.random.default_rng(seed)
    grid = np.where(rng.random((60, 70)) < 0.25, 100, rng.integers(0, 50, (60, 70))).astype(np.uint8)
    grid[0, 0] = grid[59, 69] = 0
    blocked = grid >= 50
    ref = grid_graph_distances(blocked, (0, 0))[59, 69]
    code, out, _ = run_cli(capsys, "plan", "--grid", save(tmp_path, grid), "--start", "0,0", "--goal", "59,69",
                           "--weights", "1,0,0", "--json")  # fmt: skip
    res = json.loads(out.strip().splitlines()[-1])
    assert set(res) >= {"found", "path", "cost", "expansions", "time_ms"}
    assert res["found"] == bool(np.isfinite(ref))
    assert code == (0 if res["found"] else NO_PATH_EXIT)
    if res["found"]:
        assert res["cost"] == pytest.approx(ref, abs=1e-9)
        assert res["path"][0] == [0, 0] and res["path"][-1] == [59, 69]
        assert not blocked[tuple(np.array(res["path"]).T)].any()
    else:
        assert res["cost"] is None and res["path"] == []


def test_dstar_lite_gives_the_same_cost(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    grid = np.zeros((30, 30), dtype=np.uint8)
    grid[5:25, 15] = 100
    path = save(tmp_path, grid)
    costs = []
    for planner, weights in (("astar", ["--weights", "1,0,0"]), ("dstar_lite", [])):
        code, out, _ = run_cli(capsys, "plan", "--grid", path, "--start", "15,0", "--goal", "15,29",
                               "--planner", planner, *weights, "--json")  # fmt: skip
        assert code == 0
        costs.append(json.loads(out)["cost"])
    assert costs[0] == pytest.approx(costs[1])
    assert costs[0] == pytest.approx(9 + 20 * math.sqrt(2))  # round the bottom end of the wall


def test_default_thesis_weights_find_a_path(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    grid = np.zeros((40, 40), dtype=np.uint8)
    grid[10:30, 20] = 100
    code, out, _ = run_cli(capsys, "plan", "--grid", save(tmp_path, grid), "--start", "20,2", "--goal", "20,37")
    assert code == 0 and "astar: path of" in out


def _bad_cases(tmp_path: Path) -> list[tuple[list[str], str]]:
    good = np.zeros((10, 12), dtype=np.uint8)
    good[3, 3] = 80
    g = save(tmp_path, good)
    return [
        (["--grid", str(tmp_path / "missing.npy"), "--start", "0,0", "--goal", "1,1"], "file not found"),
        (["--grid", save(tmp_path, good.astype(np.float32), "f.npy"), "--start", "0,0", "--goal", "1,1"], "uint8"),
        (["--grid", save(tmp_path, good[None], "3d.npy"), "--start", "0,0", "--goal", "1,1"], "2-D"),
        (["--grid", save(tmp_path, good[0], "1d.npy"), "--start", "0,0", "--goal", "1,1"], "2-D"),
        (["--grid", g, "--start", "10,0", "--goal", "1,1"], "outside"),
        (["--grid", g, "--start", "0,0", "--goal", "1,-1"], "outside"),
        (["--grid", g, "--start", "3,3", "--goal", "1,1"], "start cell (3, 3) is blocked"),
        (["--grid", g, "--start", "0,0", "--goal", "3,3"], "goal cell (3, 3) is blocked"),
        (["--grid", g, "--start", "0;0", "--goal", "1,1"], "ROW,COL"),
        (["--grid", g, "--start", "0,0", "--goal", "1,1", "--weights", "1,0"], "We,Wo,Wl"),
        (["--grid", g, "--start", "0,0", "--goal", "1,1", "--weights", "1,-1,0"], ">= 0"),
    ]


def test_every_bad_input_exits_2_with_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "junk.npy").write_bytes(b"not an array")
    cases = [*_bad_cases(tmp_path),
             (["--grid", str(tmp_path / "junk.npy"), "--start", "0,0", "--goal", "1,1"], "not a .npy")]  # fmt: skip
    for argv, fragment in cases:
        code, out, err = run_cli(capsys, "plan", *argv)
        assert code == 2, argv
        assert out == ""
        lines = err.strip().splitlines()
        assert len(lines) == 1, (argv, err)
        assert fragment in lines[0], (argv, lines[0])
        assert "Traceback" not in err
