"""`forestnav plan --grid FILE.npy --start R,C --goal R,C`: plan on a saved occupancy grid.

The grid is a 2-D uint8 array of cell values 0..100 (cells >= 50 blocked, no inflation:
the array is taken as the configuration space). Cells are (row, col) indices. With
`--weights 1,0,0` the cost is the exact length of the shortest 8-connected path in cells
(side steps 1, diagonal steps sqrt(2), no corner cutting). D* Lite always plans that exact
shortest path, so `--weights` is refused with it.

Exit codes: 0 a path was found, 3 no path exists (NO_PATH_EXIT), 2 bad input.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np
import numpy.typing as npt

from forestnav.core.errors import ForestnavError

NAME = "plan"
HELP = "plan a path on a saved occupancy grid (.npy) and print it"
PLANNER_NAMES = ("astar", "dstar_lite")
NO_PATH_EXIT = 3  # a planner's honest answer, not a usage error: scripts can tell the two apart
DEFAULT_WEIGHTS = "0.5,8,0.5"
_NPY_MAGIC = b"\x93NUMPY"


class GridFileError(ForestnavError):
    """The --grid file is missing, unreadable, not 2-D or not uint8."""


class PlanArgumentError(ForestnavError):
    """A --start/--goal/--weights value does not parse."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--grid", required=True, type=Path, help="2-D uint8 .npy array of cell values 0..100")
    p.add_argument("--start", required=True, help="start cell as ROW,COL")
    p.add_argument("--goal", required=True, help="goal cell as ROW,COL")
    p.add_argument("--planner", default="astar", choices=PLANNER_NAMES, help="grid planner (default astar)")
    p.add_argument(
        "--weights",
        default=None,
        help=f"A* heuristic weights We,Wo,Wl (astar only; default the thesis's {DEFAULT_WEIGHTS};"
        " 1,0,0 = exact shortest path)",
    )
    p.add_argument("--json", action="store_true", help="print the result as one JSON line")
    p.epilog = f"exit status: 0 path found, {NO_PATH_EXIT} no path, 2 bad input"


def parse_cell(text: str, what: str) -> tuple[int, int]:
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        return (int(parts[0]), int(parts[1]))
    except ValueError:
        raise PlanArgumentError(f"--{what} must be ROW,COL (two integers), got {text!r}") from None


def parse_weights(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    try:
        if len(parts) != 3:
            raise ValueError
        we, wo, wl = (float(x) for x in parts)
    except ValueError:
        raise PlanArgumentError(f"--weights must be We,Wo,Wl (three numbers), got {text!r}") from None
    if not all(math.isfinite(v) and v >= 0 for v in (we, wo, wl)):
        raise PlanArgumentError(f"--weights must be finite and >= 0, got {text!r}")
    return (we, wo, wl)


def load_grid(path: Path) -> npt.NDArray[np.uint8]:
    from forestnav.core.inputs import check_input_file

    check_input_file(path, "--grid")
    try:
        with open(path, "rb") as f:
            head = f.read(len(_NPY_MAGIC))
    except OSError as err:
        raise GridFileError(f"{path}: cannot read: {err.strerror or err}") from None
    if head != _NPY_MAGIC:
        raise GridFileError(f"{path}: not a .npy file (no NumPy header); save the grid with numpy.save(path, grid)")
    try:
        arr = np.load(path, allow_pickle=False)
    except ValueError as err:
        if "pickle" in str(err):
            raise GridFileError(f"{path}: holds Python objects, not a uint8 grid; save a uint8 array") from None
        raise GridFileError(f"{path}: a damaged .npy file ({err})") from None
    except (OSError, EOFError) as err:
        raise GridFileError(f"{path}: a damaged or truncated .npy file ({err})") from None
    if not isinstance(arr, np.ndarray):
        raise GridFileError(f"{path}: holds several arrays, expected one 2-D uint8 array")
    if arr.ndim != 2:
        raise GridFileError(f"{path}: grid must be 2-D, got shape {arr.shape}")
    if arr.dtype != np.uint8:
        raise GridFileError(f"{path}: grid must be uint8 cell values 0..100, got dtype {arr.dtype}")
    if arr.size == 0:
        raise GridFileError(f"{path}: grid is empty")
    return arr


def run(args: argparse.Namespace) -> int:
    from forestnav.planning.astar import HeuristicWeights, astar, check_cell, warm_up
    from forestnav.planning.dstar_lite import DStarLite

    if args.weights is not None and args.planner != "astar":
        raise PlanArgumentError(
            f"--weights applies to astar only: {args.planner} always plans the exact shortest path"
        )
    grid = load_grid(args.grid)
    start = parse_cell(args.start, "start")
    goal = parse_cell(args.goal, "goal")
    weights = HeuristicWeights(*parse_weights(args.weights or DEFAULT_WEIGHTS))
    blocked = grid >= 50
    check_cell(blocked, start, "start")
    check_cell(blocked, goal, "goal")
    warm_up()  # compile/load the kernels before the clock starts
    t0 = time.perf_counter()
    if args.planner == "dstar_lite":
        result = DStarLite(blocked, start, goal).plan()
    else:
        result = astar(blocked, start, goal, weights)
    time_ms = 1e3 * (time.perf_counter() - t0)
    out = {
        "planner": args.planner,
        "weights": [weights.goal, weights.obstacle, weights.line] if args.planner == "astar" else [1.0, 0.0, 0.0],
        "found": result.found,
        "path": result.cells.tolist(),
        "cost": result.cost if result.found else None,
        "expansions": result.expansions,
        "time_ms": round(time_ms, 3),
    }
    if args.json:
        print(json.dumps(out))
    elif result.found:
        print(
            f"{args.planner}: path of {len(result.cells)} cells, cost {result.cost:.6f} cells, "
            f"{result.expansions} expansions, {time_ms:.2f} ms"
        )
        print("path (row,col): " + " ".join(f"{r},{c}" for r, c in result.cells.tolist()))
    else:
        print(f"{args.planner}: no path from {start} to {goal} ({result.expansions} expansions, {time_ms:.2f} ms)")
    return 0 if result.found else NO_PATH_EXIT
