"""Planner benchmark: the thesis's A* timing study, a head to head with C++/C planners, D* Lite replanning.

    .venv/bin/python benchmarks/planning.py [--json] [--out DIR] [--seed N] [--grids N] [--scenarios N]

(a) thesis §5.2.2.1 study: random scenarios (200 by default) on the occupancy grid, the `astar`
    planner with the thesis weights: planning time against path length and against the number of
    obstacles, plus reference-vs-real length; plots (PNG) in --out. On the same scenarios, interleaved,
    the `line` weight set (the default: the line cost in g): its time and the ratio line / thesis.
(b) head to head on the same 400 x 400 grids with 25 % random obstacles, start and goal in opposite
    corners: forestnav `astar` with weights (1, 0, 0) (exact 8-connected, no corner cutting, checked
    against scipy's Dijkstra) against `pyastar2d` (C++, diagonal steps charged 1, corners cut) and
    scikit-image's `graph.route_through_array` (geometric MCP, corners cut). Median times and ratios.
(c) replanning: the tractor has moved 20 cells along the current path, then one new obstacle
    (3 x 3 cells) appears on the path. Within LiDAR range (~15 m = 60 cells at 0.25 m), the case a
    tractor meets: 10, 20, 40 and 60 cells ahead (2.5 m to 15 m). Beyond it, reported but not a case
    the sensor produces: middle (halfway to the goal) and far (90 % of the way), where D* Lite's
    backward search re-expands about as much as A* from scratch. Timed: `dstar_lite`
    `update_cells(changed cells)` + `plan()` against `astar` from scratch; per placement, over the
    within-range cases and over all cases (medians, ratio of medians, per-case speedups).

Timing uses time.perf_counter; peers are interleaved round by round in one process after an untimed
warm-up; per grid (or case) the median of --repeats rounds, then the median over grids. (a) times
single calls.
Needs pyastar2d and scikit-image for (b); they are optional and reported missing if absent.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import json
import math
import sys
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from forestnav.core.errors import ForestnavError
from forestnav.core.progress import Progress, track, wanted
from forestnav.core.types import ObstacleBox, Pose2D, Segment
from forestnav.mapping.grid import OccupancyGrid
from forestnav.planning.astar import (
    EXACT_WEIGHTS,
    LINE_WEIGHTS,
    THESIS_WEIGHTS,
    AStarPlanner,
    astar,
    is_valid_path,
    warm_up,
)
from forestnav.planning.dstar_lite import DStarLite


def dijkstra_cost(blocked: npt.NDArray[np.bool_], start: tuple[int, int], goal: tuple[int, int]) -> float:
    """Independent check: scipy Dijkstra on the same 8-connected graph with no corner cutting."""
    rows, cols = blocked.shape
    idx = np.arange(rows * cols).reshape(rows, cols)
    src, dst, wts = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        r0 = np.arange(0, rows - dr)
        c0 = np.arange(max(0, -dc), cols - max(0, dc))
        rr, cc = np.meshgrid(r0, c0, indexing="ij")
        ok = ~blocked[rr, cc] & ~blocked[rr + dr, cc + dc]
        if dr and dc:
            ok &= ~blocked[rr + dr, cc] & ~blocked[rr, cc + dc]
        src.append(idx[rr, cc][ok])
        dst.append(idx[rr + dr, cc + dc][ok])
        wts.append(np.full(int(ok.sum()), math.sqrt(2.0) if dr and dc else 1.0))
    g = coo_matrix((np.concatenate(wts), (np.concatenate(src), np.concatenate(dst))), shape=(rows * cols,) * 2)
    d = dijkstra(g.tocsr(), directed=False, indices=start[0] * cols + start[1])
    return float(d[goal[0] * cols + goal[1]])


# --------------------------------------------------------------------------- (a) thesis study
def thesis_study(rng: np.random.Generator, n: int, out_dir: Path | None, *, progress: bool = False) -> dict[str, Any]:
    rows: list[dict[str, float]] = []
    planner = AStarPlanner(THESIS_WEIGHTS)
    line_planner = AStarPlanner(LINE_WEIGHTS)
    line_ms: list[float] = []
    failures = 0
    bar = Progress(n, "(a) thesis study", enabled=progress, unit="scenario")  # stderr, on a terminal only
    while len(rows) + failures < n:
        grid = OccupancyGrid()
        n_obs = int(rng.integers(1, 41))
        boxes = [
            ObstacleBox(float(rng.uniform(-30, 30)), float(rng.uniform(-30, 30)),
                        float(rng.uniform(0.5, 3.0)), float(rng.uniform(0.5, 3.0)), float(rng.uniform(0, math.pi)))
            for _ in range(n_obs)
        ]  # fmt: skip
        for _ in range(2):
            grid.add_boxes(Pose2D(0.0, 0.0, 0.0), boxes)
        while True:
            s = (float(rng.uniform(-35, 35)), float(rng.uniform(-35, 35)))
            g = (float(rng.uniform(-35, 35)), float(rng.uniform(-35, 35)))
            if math.dist(s, g) > 10 and not grid.is_blocked_xy(*s) and not grid.is_blocked_xy(*g):
                break
        seg = Segment(*s, *g)
        line_first = (len(rows) + failures) % 2 == 1  # alternate the order: neither gets the warmer cache
        if line_first:
            t_line = _plan_ms(line_planner, s, seg, grid)
        t0 = time.perf_counter()
        try:
            path = planner.plan(s, seg, grid)
        except ForestnavError:
            failures += 1
            bar.update()
            continue
        ms = 1e3 * (time.perf_counter() - t0)
        if not line_first:
            t_line = _plan_ms(line_planner, s, seg, grid)
        line_ms.append(t_line)
        length = float(np.sum(np.hypot(*np.diff(np.asarray(path), axis=0).T)))
        rows.append({"time_ms": ms, "path_m": length, "reference_m": seg.length_m, "obstacles": n_obs})
        bar.update()
    bar.close()
    times = np.array([r["time_ms"] for r in rows])
    line = np.array(line_ms)
    plots = _thesis_plots(rows, out_dir) if out_dir is not None else []
    return {
        "scenarios": n,
        "planned": len(rows),
        "no_path": failures,
        "time_ms_median": float(np.median(times)),
        "time_ms_p95": float(np.percentile(times, 95)),
        "time_ms_max": float(times.max()),
        "path_over_reference_median": float(np.median([r["path_m"] / r["reference_m"] for r in rows])),
        "line_time_ms_median": float(np.median(line)),
        "line_time_ms_p95": float(np.percentile(line, 95)),
        "ratio_line_over_thesis": float(np.median(line) / np.median(times)),
        "ratio_line_over_thesis_per_scenario_median": float(np.median(line / times)),
        "plots": plots,
    }


def _plan_ms(planner: AStarPlanner, s: tuple[float, float], seg: Segment, grid: OccupancyGrid) -> float:
    """One timed plan (ms); a failure (no path) is timed too: it searched as far as a success would."""
    t0 = time.perf_counter()
    with contextlib.suppress(ForestnavError):
        planner.plan(s, seg, grid)
    return 1e3 * (time.perf_counter() - t0)


def _thesis_plots(rows: list[dict[str, float]], out_dir: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    t = np.array([r["time_ms"] for r in rows])
    written = []
    specs = [
        ("astar_time_vs_path_length.png", [r["path_m"] for r in rows], "path length [m]"),
        ("astar_time_vs_obstacles.png", [r["obstacles"] for r in rows], "number of obstacles"),
    ]
    for name, x, label in specs:
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.scatter(x, t, s=10)
        ax.set_xlabel(label)
        ax.set_ylabel("planning time [ms]")
        ax.set_title(f"A* (thesis weights), {len(rows)} random scenarios")
        ax.grid(True, alpha=0.3)
        fig.tight_layout()
        fig.savefig(out_dir / name, dpi=110)
        plt.close(fig)
        written.append(str(out_dir / name))
    fig, ax = plt.subplots(figsize=(6, 4))
    ref = [r["reference_m"] for r in rows]
    ax.scatter(ref, [r["path_m"] for r in rows], s=10)
    ax.plot([0, max(ref)], [0, max(ref)], "k--", lw=0.8)
    ax.set_xlabel("reference (straight) length [m]")
    ax.set_ylabel("planned length [m]")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(out_dir / "astar_reference_vs_real_length.png", dpi=110)
    plt.close(fig)
    written.append(str(out_dir / "astar_reference_vs_real_length.png"))
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.hist(t, bins=30)
    ax.set_xlabel("planning time [ms]")
    ax.set_ylabel("scenarios")
    fig.tight_layout()
    fig.savefig(out_dir / "astar_time_histogram.png", dpi=110)
    plt.close(fig)
    written.append(str(out_dir / "astar_time_histogram.png"))
    return written


# --------------------------------------------------------------------------- (b) head to head
def random_grids(
    rng: np.random.Generator, n: int, size: int = 400, density: float = 0.25
) -> list[npt.NDArray[np.bool_]]:
    """Grids whose opposite corners are connected under the no-corner-cutting rule."""
    grids: list[npt.NDArray[np.bool_]] = []
    while len(grids) < n:
        m = rng.random((size, size)) < density
        m[0, 0] = m[-1, -1] = False
        if astar(m, (0, 0), (size - 1, size - 1), EXACT_WEIGHTS).found:
            grids.append(m)
    return grids


def _time_ms(fn: Callable[[], Any]) -> tuple[float, Any]:
    t0 = time.perf_counter()
    out = fn()
    return 1e3 * (time.perf_counter() - t0), out


def head_to_head(grids: list[npt.NDArray[np.bool_]], repeats: int, *, progress: bool = False) -> dict[str, Any]:
    """forestnav astar (1, 0, 0) against pyastar2d and scikit-image on the same grids, interleaved.

    Each peer gets its grid in its own input form, built before the clock starts (forestnav: the
    bool mask; pyastar2d: float32 weights with inf on obstacles; scikit-image: float64 costs), and
    is timed through its public call, which includes its own set-up of the search arrays. Per grid
    the peers run in turn, `repeats` rounds, the order rotating each round, after one untimed
    warm-up call each; the per-grid figure is the median of the rounds, the reported one the median
    over grids, and the ratio both as the ratio of those medians and as the median of the per-grid
    ratios (the machine is shared, so only figures from the same run are compared).
    """
    size = grids[0].shape[0]
    start, goal = (0, 0), (size - 1, size - 1)
    missing = []
    import importlib

    peers: dict[str, Callable[[npt.NDArray[np.bool_]], Callable[[], Any]]] = {
        "forestnav": lambda m: partial(astar, m, start, goal, EXACT_WEIGHTS)
    }
    try:
        pyastar2d: Any = importlib.import_module("pyastar2d")

        def _py(m: npt.NDArray[np.bool_]) -> Callable[[], Any]:
            w = np.where(m, np.inf, 1.0).astype(np.float32)
            return partial(pyastar2d.astar_path, w, start, goal, allow_diagonal=True)

        peers["pyastar2d"] = _py
    except ImportError:
        missing.append("pyastar2d")
    try:
        route_through_array: Any = importlib.import_module("skimage.graph").route_through_array

        def _sk(m: npt.NDArray[np.bool_]) -> Callable[[], Any]:
            c = np.where(m, np.inf, 1.0)
            return partial(route_through_array, c, start, goal, fully_connected=True, geometric=True)

        peers["skimage"] = _sk
    except ImportError:
        missing.append("scikit-image")
    names = list(peers)
    per_grid: dict[str, list[float]] = {k: [] for k in names}
    exact, exp = 0, []
    for m in track(grids, "(b) head to head", enabled=progress):
        calls = {k: make(m) for k, make in peers.items()}
        for k in names:
            calls[k]()  # warm-up, untimed
        times: dict[str, list[float]] = {k: [] for k in names}
        res = None
        for r in range(repeats):
            for k in names[r % len(names) :] + names[: r % len(names)]:
                if k == "skimage" and times[k]:
                    continue  # ~100 ms a call: one timed run per grid is enough to place it
                ms, out = _time_ms(calls[k])
                times[k].append(ms)
                if k == "forestnav":
                    res = out
        for k in names:
            per_grid[k].append(float(np.median(times[k])))
        assert res is not None
        exp.append(res.expansions)
        ref = dijkstra_cost(m, start, goal)
        if res.found and abs(res.cost - ref) < 1e-9 and is_valid_path(m, res.cells):
            exact += 1
    ours = np.array(per_grid["forestnav"])
    out: dict[str, Any] = {
        "grids": len(grids),
        "size": [size, size],
        "density": 0.25,
        "repeats": repeats,
        "forestnav_astar_ms_median": float(np.median(ours)),
        "forestnav_expansions_median": float(np.median(exp)),
        "forestnav_optimal": f"{exact}/{len(grids)} equal to scipy Dijkstra (8-connected, no corner cutting)",
        "missing": missing,
    }
    if "pyastar2d" in per_grid:
        py = np.array(per_grid["pyastar2d"])
        out["pyastar2d_ms_median"] = float(np.median(py))
        out["ratio_forestnav_over_pyastar2d"] = float(np.median(ours) / np.median(py))
        out["ratio_forestnav_over_pyastar2d_per_grid_median"] = float(np.median(ours / py))
    if "skimage" in per_grid:
        sk = np.array(per_grid["skimage"])
        out["skimage_route_through_array_ms_median"] = float(np.median(sk))
        out["ratio_forestnav_over_skimage"] = float(np.median(ours) / np.median(sk))
    return out


# --------------------------------------------------------------------------- (c) replanning
MOVED_CELLS = 20  # the tractor has driven this far along the first path when the obstacle appears
LIDAR_RANGE_CELLS = 60  # ~15 m LiDAR range at 0.25 m cells: how far ahead a new obstacle is detected
# Where the new 3 x 3 obstacle appears: an int is cells ahead of the tractor along its current path (the
# LiDAR case, 2.5 m to 15 m), a float the fraction of the rest of the path (beyond the sensor's range:
# reported, since D* Lite's repair is slow there, but not a case a LiDAR produces).
PLACEMENTS: dict[str, int | float] = {
    "ahead_10": 10, "ahead_20": 20, "ahead_40": 40, "ahead_60": 60, "middle": 0.5, "far": 0.9,
}  # fmt: skip


def _update(ds: DStarLite, cells: npt.NDArray[np.int64]) -> Any:
    ds.update_cells(cells, True)
    return ds.plan()


def obstacle_on_path(
    m: npt.NDArray[np.bool_], path: npt.NDArray[np.int64], where: int | float
) -> tuple[tuple[int, int], npt.NDArray[np.bool_], npt.NDArray[np.int64], int]:
    """The tractor MOVED_CELLS along `path`, and a 3 x 3 obstacle centred on the path `where` ahead of it.

    Returns (tractor cell, new mask, the cells that became blocked (K, 2), cells ahead of the tractor).
    The tractor's and the goal's cells stay free.
    """
    goal = (int(path[-1][0]), int(path[-1][1]))
    moved = (int(path[MOVED_CELLS][0]), int(path[MOVED_CELLS][1]))
    rest = len(path) - 1 - MOVED_CELLS
    k = MOVED_CELLS + (where if isinstance(where, int) else int(where * rest))
    k = min(k, len(path) - 3)
    r, c = int(path[k][0]), int(path[k][1])
    m2 = m.copy()
    m2[max(r - 1, 0) : r + 2, max(c - 1, 0) : c + 2] = True
    m2[moved] = m2[goal] = False
    return moved, m2, np.argwhere(m2 & ~m).astype(np.int64), k - MOVED_CELLS


def _summary(upd: list[float], fresh: list[float], speedups: list[float]) -> dict[str, Any]:
    sp = np.asarray(speedups)
    return {
        "cases": len(speedups),
        "dstar_lite_update_ms_median": float(np.median(upd)),
        "astar_from_scratch_ms_median": float(np.median(fresh)),
        "speedup_ratio_of_medians": float(np.median(fresh) / np.median(upd)),
        "speedup_per_case_median": float(np.median(sp)),
        "speedup_per_case_min": float(sp.min()),
        "cases_at_least_10x": f"{int(np.sum(sp >= 10))}/{len(sp)}",
        "cases_at_least_20x": f"{int(np.sum(sp >= 20))}/{len(sp)}",
    }


def replanning(grids: list[npt.NDArray[np.bool_]], repeats: int, *, progress: bool = False) -> dict[str, Any]:
    """One new 3 x 3 obstacle on the current path, after the tractor has moved MOVED_CELLS along it.

    For each grid the first path is planned by D* Lite from the corner (untimed). Per placement (see
    PLACEMENTS) the obstacle's cells that changed are known, as a robot's map reports them. D* Lite:
    the planned search is copied (untimed), `move_start` is given the tractor's cell, and the timed
    update is `update_cells(the changed cells, True)` + `plan()`. A*: `astar` from scratch on the new
    mask. The two are interleaved, their order alternating by round, after one warm-up round; per
    case the median of the rounds. Reported per placement, for the placements within LiDAR range
    (<= LIDAR_RANGE_CELLS ahead) and over all cases: medians, the ratio of the medians, the median
    and minimum of the per-case speedups and how many cases reach 10x and 20x.
    """
    size = grids[0].shape[0]
    goal = (size - 1, size - 1)
    out: dict[str, Any] = {
        "moved_cells": MOVED_CELLS,
        "obstacle_cells": 9,
        "lidar_range_cells": LIDAR_RANGE_CELLS,
        "timed_update": "update_cells(changed cells, True) + plan()",
        "placements": {},
    }
    pools: dict[str, tuple[list[float], list[float], list[float]]] = {"within": ([], [], []), "all": ([], [], [])}
    plans = []
    for m in grids:
        planned = DStarLite(m, (0, 0), goal)
        plans.append((planned, planned.plan()))
    bar = Progress(len(PLACEMENTS) * len(grids), "(c) replanning", enabled=progress, unit="case")
    for label, where in PLACEMENTS.items():
        upd, fresh, speedups, ahead = [], [], [], []
        agree = valid = 0
        exp_d, exp_a = [], []
        for m, (planned, base) in zip(grids, plans, strict=True):
            moved, m2, cells, n_ahead = obstacle_on_path(m, base.cells, where)
            ahead.append(n_ahead)
            t_d: list[float] = []
            t_a: list[float] = []
            res = a = None
            for r in range(repeats + 1):
                ds = copy.deepcopy(planned)
                ds.move_start(moved)
                first_d = r % 2 == 0
                if first_d:
                    ms_d, res = _time_ms(partial(_update, ds, cells))
                ms_a, a = _time_ms(partial(astar, m2, moved, goal, EXACT_WEIGHTS))
                if not first_d:
                    ms_d, res = _time_ms(partial(_update, ds, cells))
                if r:  # round 0 is the warm-up
                    t_d.append(ms_d)
                    t_a.append(ms_a)
            assert res is not None and a is not None
            md, ma = float(np.median(t_d)), float(np.median(t_a))
            upd.append(md)
            fresh.append(ma)
            speedups.append(ma / md)
            exp_d.append(res.expansions)
            exp_a.append(a.expansions)
            if a.found == res.found and (not a.found or abs(a.cost - res.cost) < 1e-9):
                agree += 1
            if not res.found or is_valid_path(m2, res.cells):
                valid += 1
            bar.update()
        beyond = not isinstance(where, int) or where > LIDAR_RANGE_CELLS
        where_txt = f"{where} cells ahead" if isinstance(where, int) else f"{where:.0%} of the way to the goal"
        out["placements"][label] = {
            "where": where_txt,
            "cells_ahead_median": float(np.median(ahead)),
            "beyond_lidar_range": beyond,
            "dstar_lite_update_ms_median": float(np.median(upd)),
            "astar_from_scratch_ms_median": float(np.median(fresh)),
            "speedup_ratio_of_medians": float(np.median(fresh) / np.median(upd)),
            "speedup_per_grid_median": float(np.median(speedups)),
            "speedup_per_grid_min": float(np.min(speedups)),
            "dstar_lite_expansions_median": float(np.median(exp_d)),
            "astar_expansions_median": float(np.median(exp_a)),
            "same_cost": f"{agree}/{len(grids)}",
            "valid_paths": f"{valid}/{len(grids)}",
        }
        for key in ("all",) if beyond else ("within", "all"):
            for pool, vals in zip(pools[key], (upd, fresh, speedups), strict=True):
                pool.extend(vals)
    bar.close()
    out["within_lidar_range"] = _summary(*pools["within"])
    out["overall"] = _summary(*pools["all"])
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--json", action="store_true", help="print only the JSON result")
    ap.add_argument("--out", type=Path, default=Path("out/benchmarks/planning"), help="directory for the plots")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--scenarios", type=int, default=200, help="random scenarios for (a)")
    ap.add_argument("--grids", type=int, default=20, help="400 x 400 grids for (b) and (c)")
    ap.add_argument("--repeats", type=int, default=5, help="timed rounds per grid (median kept)")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    t0 = time.perf_counter()
    warm_up()
    warm_ms = 1e3 * (time.perf_counter() - t0)
    result: dict[str, Any] = {"warm_up_ms": warm_ms}
    bars = wanted(args.json)  # on stderr, and only on a terminal: stdout's JSON is unchanged
    result["thesis_study"] = thesis_study(rng, args.scenarios, args.out, progress=bars)
    grids = random_grids(rng, args.grids)
    result["head_to_head"] = head_to_head(grids, args.repeats, progress=bars)
    result["replanning"] = replanning(grids, args.repeats, progress=bars)
    if not args.json:
        h = result["head_to_head"]
        a = result["thesis_study"]
        print(f"(a) {a['planned']} scenarios: median {a['time_ms_median']:.2f} ms; line weights "
              f"{a['line_time_ms_median']:.2f} ms, ratio line/thesis {a['ratio_line_over_thesis']:.2f}")
        print(f"(b) forestnav astar {h['forestnav_astar_ms_median']:.2f} ms, {h['forestnav_optimal']}")
        if "pyastar2d_ms_median" in h:
            print(f"    pyastar2d {h['pyastar2d_ms_median']:.2f} ms, ratio {h['ratio_forestnav_over_pyastar2d']:.2f}")
        if "skimage_route_through_array_ms_median" in h:
            print(f"    skimage {h['skimage_route_through_array_ms_median']:.2f} ms")
        for name in h["missing"]:
            print(f"    {name} is not installed: `.venv/bin/pip install {name}` to compare against it", file=sys.stderr)
        if "ratio_forestnav_over_pyastar2d_per_grid_median" in h:
            print(f"    per-grid ratio median {h['ratio_forestnav_over_pyastar2d_per_grid_median']:.2f}, "
                  f"expansions median {h['forestnav_expansions_median']:.0f}")  # fmt: skip
        rp = result["replanning"]
        for k, r in rp["placements"].items():
            rng_txt = "beyond LiDAR range" if r["beyond_lidar_range"] else "within LiDAR range"
            ahead = "" if r["where"].endswith("cells ahead") else f", ~{r['cells_ahead_median']:.0f} cells ahead"
            print(f"(c) {k} ({r['where']}{ahead}, {rng_txt}): "
                  f"D* Lite {r['dstar_lite_update_ms_median']:.3f} ms ({r['dstar_lite_expansions_median']:.0f} exp) "
                  f"vs A* {r['astar_from_scratch_ms_median']:.2f} ms ({r['astar_expansions_median']:.0f} exp): "
                  f"x{r['speedup_ratio_of_medians']:.1f} (per-grid median x{r['speedup_per_grid_median']:.1f}, "
                  f"min x{r['speedup_per_grid_min']:.1f}), same cost {r['same_cost']}")  # fmt: skip
        for name, o in (("within LiDAR range", rp["within_lidar_range"]), ("all placements", rp["overall"])):
            print(f"(c) {name}: median speedup x{o['speedup_per_case_median']:.1f} over {o['cases']} cases "
                  f"(ratio of medians x{o['speedup_ratio_of_medians']:.1f}, min x{o['speedup_per_case_min']:.1f}), "
                  f">= 10x in {o['cases_at_least_10x']}, >= 20x in {o['cases_at_least_20x']}")  # fmt: skip
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
