"""Cost of measuring a run's coverage: the raster kernels against shapely's exact union of the per-step quads.

Simulates the scenario once (its true-path trace), then times, best of `--repeat`, the whole measurement
the runner makes at the end of every run (`forestnav.sim.runner.trace_coverage`: target, keep-outs, sweep,
areas) and, as the peer, shapely's `unary_union` of the same per-step quads
(`forestnav.coverage.measure.swept_region`) with the intersection with the same target. Both give the
worked area; the raster also counts passes. Prints one JSON object: ms per measured run for each, their
ratio, and the two worked areas (their relative difference is the raster's error on this path).

    .venv/bin/python benchmarks/coverage_measure.py [--scenario scenarios/complex.yaml] [--repeat 5]
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from forestnav.coverage import measure
from forestnav.sim import runner
from forestnav.sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


def best_ms(fn: Callable[[], Any], repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return 1e3 * best


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "complex.yaml"))
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    measure.warm_up()
    sc = load_scenario(args.scenario)
    result = runner.simulate(sc)
    profile = result.profile or sc.profile
    tr = result.trace
    geo = profile.geometry
    start = sc.world.start

    def ours() -> measure.Coverage:
        return runner.trace_coverage(sc, profile, tr)

    def peer() -> float:
        import shapely

        region = measure.swept_region(tr.x_m, tr.y_m, tr.yaw_rad, tool_width_m=geo.tool_width_m,
                                      tool_offset_m=geo.tool_offset_m)  # fmt: skip
        line = [(start.x_m, start.y_m), *sc.mission.waypoints]
        if sc.mission.area is not None:
            target = sc.mission.area.polygon()
        else:
            target = shapely.unary_union([shapely.Polygon(r[0]) for r in measure.swath_rings(line, geo.tool_width_m)])
        return float(region.intersection(target).area)

    cov = ours()
    exact_worked_m2 = peer()
    raster_ms = best_ms(ours, args.repeat)
    shapely_ms = best_ms(peer, max(1, min(args.repeat, 3)))
    out = {
        "scenario": sc.name,
        "ticks": len(tr.t_s),
        "sim_time_s": result.summary["sim_time_s"],
        "cell_m": cov.map.cell_m,
        "cells": int(cov.map.passes.size),
        "raster_ms": round(raster_ms, 3),
        "shapely_union_ms": round(shapely_ms, 3),
        "shapely_over_raster": round(shapely_ms / raster_ms, 1),
        "worked_m2_raster": round(cov.worked_m2, 4),
        "worked_m2_shapely": round(exact_worked_m2, 4),
        "worked_rel_error": float(np.float64(cov.worked_m2 / exact_worked_m2 - 1.0)) if exact_worked_m2 else None,
        "coverage": cov.keys(),
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
