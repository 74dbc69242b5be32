"""Detours before and after the line cost: the thesis's A* weights against the `line` weight set, in the simulator.

    .venv/bin/python benchmarks/detours.py [--json] [--seed N] [--no-dstar] [SCENARIO ...]

Each scenario (default: the thesis's three obstacle runs and the forest pass) is run with the `astar` planner
and weight set `thesis` (before: the heuristic (0.5, 8, 0.5), no line cost) and `line` (after: the default, a
step charged for its distance from the reference line), and, as a third peer, `dstar_lite` (the exact shortest
path, no line cost). Same seed, same controller (the scenario's), same everything else. Per run:

- `off_line_m`: length of the true trace (the reference point) farther than OFF_LINE_BAND_M from the line it is
  driving (the line from the previous waypoint, or the start, to the goal of the tick), the "detour length";
- `extra_distance_m`: distance driven minus the total length of the waypoint lines;
- `max_offset_m`: the largest distance of the true trace from its line;
- from the run summary: `cte_mean_m`, `min_clearance_m`, `collisions`, `completed`, `goals_reached`,
  `goals_skipped`, `coverage_pct` (null when the summary has none), `sim_time_s`.

`ratio_line_over_thesis` divides the `line` run's figure by the `thesis` run's for the first three and
`cte_mean_m`. Prints one JSON object (with --json, only that). Deterministic for a given seed.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from forestnav.planning.base import AStarConfig
from forestnav.sim.runner import RunResult, simulate
from forestnav.sim.scenario import Scenario, load_scenario

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = [
    "scenarios/three_obstacles_right.yaml",
    "scenarios/three_obstacles_left.yaml",
    "scenarios/complex.yaml",
    "scenarios/coverage/forest_pass.yaml",
]
OFF_LINE_BAND_M = 0.3  # farther than this from the line the tool leaves strips unworked (half a 1.2 m tool is 0.6)
SUMMARY_KEYS = ("completed", "goals_reached", "goals_skipped", "goals_total", "collisions", "min_clearance_m",
                "cte_mean_m", "cte_max_m", "coverage_pct", "distance_m", "sim_time_s", "replans")  # fmt: skip
RATIO_KEYS = ("off_line_m", "extra_distance_m", "max_offset_m", "cte_mean_m")


def line_offsets_m(result: RunResult) -> tuple[np.ndarray, float]:
    """Per tick, the true position's distance from the waypoint line of the goal being driven to (NaN once
    done), and the total length of the lines."""
    sc = result.scenario
    s = sc.world.start
    pts = [(s.x_m, s.y_m), *sc.mission.waypoints]
    tr = result.trace
    x, y, goal = np.asarray(tr.x_m), np.asarray(tr.y_m), np.asarray(tr.goal_index)
    off = np.full(len(x), np.nan)
    total = 0.0
    for k in range(len(pts) - 1):
        (x0, y0), (x1, y1) = pts[k], pts[k + 1]
        length = math.hypot(x1 - x0, y1 - y0)
        total += length
        m = goal == k
        if length == 0.0:
            off[m] = np.hypot(x[m] - x0, y[m] - y0)
            continue
        off[m] = np.abs((x[m] - x0) * (y1 - y0) - (y[m] - y0) * (x1 - x0)) / length
    return off, total


def detour_figures(result: RunResult) -> dict[str, Any]:
    """The run's detour figures (module docstring) and its summary's keys."""
    off, total = line_offsets_m(result)
    tr = result.trace
    step = np.hypot(np.diff(tr.x_m), np.diff(tr.y_m))
    far = (off[1:] > OFF_LINE_BAND_M) & (off[:-1] > OFF_LINE_BAND_M)  # both ends of the step off the line
    s = result.summary
    out: dict[str, Any] = {
        "off_line_m": float(step[far].sum()),
        "extra_distance_m": float(s["distance_m"] - total),
        "max_offset_m": float(np.nanmax(off)) if np.isfinite(off).any() else None,
    }
    out.update({k: s.get(k) for k in SUMMARY_KEYS})
    return out


def with_planner(scenario: Scenario, variant: str) -> tuple[Scenario, str]:
    """The scenario with the variant's planner: `thesis` / `line` (astar weight sets) or `dstar_lite`."""
    if variant == "dstar_lite":
        return scenario, "dstar_lite"
    planners = {**scenario.profile.planners, "astar": AStarConfig(weight_set=variant)}
    return scenario.with_profile(planners=planners), "astar"


def run_one(scenario: Scenario, variant: str, seed: int) -> dict[str, Any]:
    sc, planner = with_planner(scenario, variant)
    t0 = time.perf_counter()
    result = simulate(sc, planner=planner, seed=seed)
    out = detour_figures(result)
    out["wall_s"] = time.perf_counter() - t0
    return out


def _ratio(a: Any, b: Any) -> float | None:
    if a is None or b is None or not b:
        return None
    return float(a) / float(b)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("scenarios", nargs="*", default=SCENARIOS, help="scenario files (default: the four of the study)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--no-dstar", action="store_true", help="leave the dstar_lite peer out")
    ap.add_argument("--json", action="store_true", help="print only the JSON result")
    args = ap.parse_args(argv)
    variants = ["thesis", "line"] + ([] if args.no_dstar else ["dstar_lite"])
    result: dict[str, Any] = {"seed": args.seed, "off_line_band_m": OFF_LINE_BAND_M, "scenarios": {}}
    for path in args.scenarios:
        sc = load_scenario(ROOT / path if not Path(path).is_absolute() else path)
        runs = {v: run_one(sc, v, args.seed) for v in variants}
        row: dict[str, Any] = {"runs": runs}
        row["ratio_line_over_thesis"] = {k: _ratio(runs["line"][k], runs["thesis"][k]) for k in RATIO_KEYS}
        result["scenarios"][sc.name] = row
        if not args.json:
            for v, r in runs.items():
                cov = "n/a" if r["coverage_pct"] is None else f"{r['coverage_pct']:.1f} %"
                clr = "n/a" if r["min_clearance_m"] is None else f"{r['min_clearance_m']:.2f} m"
                print(f"{sc.name:24s} {v:10s} off line {r['off_line_m']:5.1f} m, extra {r['extra_distance_m']:5.1f} m,"
                      f" max offset {r['max_offset_m']:.2f} m, cte mean {r['cte_mean_m']:.3f} m, clearance {clr},"
                      f" collisions {r['collisions']}, completed {r['completed']}, coverage {cov}",
                      file=sys.stderr)  # fmt: skip
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
