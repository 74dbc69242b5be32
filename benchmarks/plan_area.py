"""Cost of `plan-area` on a 5 ha stand with two holes and 200 trees, and of its angle search against a peer.

The stand: an irregular 5.3 ha polygon (a concave side), two holes, 200 trees from a seeded generator.
Times, best of `--repeat`:

- `plan_ms`: the whole plan (`forestnav.coverage.plan.plan_coverage`, angle auto, headland auto, the
  default machine with its 1.2 m tool): rings, swaths, cells, turns, transits and the predicted coverage;
- `fixed_angle_plan_ms`: the same with the angle given (what the search costs on top);
- `search_ms`: the angle search alone (`best_angle_deg`: 180 + 21 + 21 angles costed by the numpy
  scan-line count) and, as the peer, `search_shapely_ms`: the same angles costed the naive way, each swath
  line clipped to the region by shapely (`intersection`, vectorised) and its pieces counted and measured.

Prints one JSON object; `search_ratio` = peer / ours. Both searches must pick the same angle.

    .venv/bin/python benchmarks/plan_area.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import shapely
from shapely.geometry import Point, Polygon

from forestnav.config.profile import MachineProfile
from forestnav.coverage import plan as P

BOUNDARY = [(0, 0), (250, -15), (280, 90), (240, 215), (150, 200), (120, 140), (80, 205), (-10, 190)]
HOLES = [[(40, 40), (80, 40), (80, 70), (40, 70)], [(170, 60), (215, 50), (200, 105)]]


def stand(rng: np.random.Generator, n_trees: int = 200) -> tuple[Polygon, list[tuple[float, float, float]]]:
    poly = Polygon(BOUNDARY, HOLES)
    trees: list[tuple[float, float, float]] = []
    minx, miny, maxx, maxy = poly.bounds
    while len(trees) < n_trees:
        x, y = rng.uniform(minx, maxx), rng.uniform(miny, maxy)
        if poly.contains(Point(x, y)) and all(math.hypot(x - a, y - b) > 3.0 for a, b, _ in trees):
            trees.append((float(x), float(y), float(rng.uniform(0.15, 0.3))))
    return poly, trees


def best_ms(fn: Callable[[], Any], repeat: int) -> tuple[float, Any]:
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return 1e3 * best, out


def shapely_angle_search(region: Any, w: float) -> float:
    """best_angle_deg's search with each angle costed by clipping every swath line with shapely (the peer)."""

    def cost(a_deg: float) -> tuple[float, float]:
        rot = shapely.affinity.rotate(region, -a_deg, origin=(0.0, 0.0))
        minx, miny, maxx, maxy = rot.bounds
        ys = P._line_offsets(miny, maxy, w)
        lines = shapely.linestrings([[(minx - 1, y), (maxx + 1, y)] for y in ys])
        cuts = shapely.intersection(lines, rot)
        pieces = shapely.get_num_geometries(cuts)
        per_line = np.where(shapely.get_type_id(cuts) == 1, 1, pieces)  # a LineString is one piece
        per_line = np.where(shapely.is_empty(cuts), 0, per_line)
        d = np.diff(per_line)
        cells = int(per_line[0] + 2 * np.maximum(d, 0).sum() + np.maximum(-d, 0).sum())
        return float(per_line.sum()) + P.CELL_TURNS * max(cells - 1, 0), maxy - miny

    best = min(np.arange(0.0, 180.0, 1.0), key=lambda a: cost(float(a)))
    for step in (0.1, 0.01):
        best = min(best + np.arange(-10, 11) * step, key=lambda a: cost(float(a)))
    return float(best) % 180.0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    poly, trees = stand(np.random.default_rng(15))
    cfg = P.config_for(MachineProfile())
    plan_ms, plan = best_ms(lambda: P.plan_coverage(poly, cfg, trees=trees, start_xy=(5.0, 5.0)), args.repeat)
    fixed = P.config_for(MachineProfile(), angle_deg=plan.angle_deg)
    fixed_ms, _ = best_ms(lambda: P.plan_coverage(poly, fixed, trees=trees, start_xy=(5.0, 5.0)), args.repeat)
    inner = poly.buffer(-plan.headland_m, join_style="mitre", mitre_limit=P.MITRE_LIMIT)
    step = cfg.tool_width_m - cfg.overlap_m
    search_ms, angle = best_ms(lambda: P.best_angle_deg(inner, step, "turns"), args.repeat)
    peer_ms, peer_angle = best_ms(lambda: shapely_angle_search(inner, step), args.repeat)
    s = plan.summary
    out = {
        "area_ha": round(poly.area / 1e4, 3),
        "trees": len(trees),
        "holes": len(HOLES),
        "plan_ms": round(plan_ms, 1),
        "fixed_angle_plan_ms": round(fixed_ms, 1),
        "search_ms": round(search_ms, 1),
        "search_shapely_ms": round(peer_ms, 1),
        "search_ratio": round(peer_ms / search_ms, 2),
        "same_angle": abs(math.remainder(angle - peer_angle, 180.0)) < 1e-6,
        "angle_deg": s["angle_deg"],
        "swaths": s["swaths"],
        "cells": s["cells"],
        "turn_count": s["turn_count"],
        "total_length_m": s["total_length_m"],
        "predicted_coverage_pct": s["predicted_coverage_pct"],
        "within_2_s": plan_ms <= 2000.0,
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
