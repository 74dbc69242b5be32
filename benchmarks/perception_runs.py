"""Navigation from the simulated sensors against the oracles, on the thesis scenarios: one JSON object.

Each scenario and seed runs twice in process: with `--perception sensors` (VLP-16 point clouds through
ground removal, clustering and tracking; D435 frames through depth ranging and the person tracker) and
with the box and person oracles (the peer). It reports, per run and in total: completion, collisions,
unsafe events, minimum clearance and person distance, and how much faster than real time each ran
(simulated seconds per wall second of the run loop), with the ratio of the two modes.

    .venv/bin/python benchmarks/perception_runs.py [--seeds 1-5] [--workers 2] [SCENARIO ...]
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ["scenarios/three_obstacles_right.yaml", "scenarios/three_obstacles_left.yaml",
             "scenarios/complex.yaml", "scenarios/faults/people_crossing.yaml"]  # fmt: skip
KEYS = ("completed", "collisions", "unsafe_events", "min_clearance_m", "min_person_distance_m", "goals_reached",
        "goals_total", "sim_time_s", "wall_time_s", "cte_mean_m", "stops")  # fmt: skip


def _one(job: tuple[str, int, str]) -> dict[str, Any]:
    from forestnav.sim.runner import simulate
    from forestnav.sim.scenario import load_scenario, with_perception

    path, seed, mode = job
    scenario = with_perception(load_scenario(ROOT / path), mode)
    s = simulate(scenario, seed=seed).summary
    out = {"scenario": Path(path).stem, "seed": seed, "mode": mode, **{k: s.get(k) for k in KEYS}}
    out["x_real_time"] = round(s["sim_time_s"] / s["wall_time_s"], 1)
    cam = s.get("perception", {}).get("camera", {})
    lidar = s.get("perception", {}).get("lidar", {})
    out["scan_p50_ms"] = lidar.get("time_ms", {}).get("p50")
    out["frames_rejected"] = sum(cam.get("rejected", {}).values()) if cam else None
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenarios", nargs="*", default=SCENARIOS)
    p.add_argument("--seeds", default="1-5", help="a range A-B (inclusive)")
    p.add_argument("--workers", type=int, default=2)
    args = p.parse_args()
    a, _, b = args.seeds.partition("-")
    seeds = range(int(a), int(b or a) + 1)
    from forestnav.perception import lidar
    from forestnav.sim import raycast

    raycast.warm_up()  # fill numba's cache once, before the workers load it
    lidar.warm_up()
    jobs = [(sc, seed, mode) for sc in args.scenarios for seed in seeds for mode in ("sensors", "oracle")]
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        runs = list(pool.map(_one, jobs))
    sensors = [r for r in runs if r["mode"] == "sensors"]
    oracle = {(r["scenario"], r["seed"]): r for r in runs if r["mode"] == "oracle"}
    for r in sensors:
        peer = oracle[(r["scenario"], r["seed"])]
        r["speed_ratio_to_oracle"] = round(r["x_real_time"] / peer["x_real_time"], 3)
    total = {
        "runs": len(sensors),
        "completed": sum(1 for r in sensors if r["completed"]),
        "collisions": sum(r["collisions"] for r in sensors),
        "unsafe_events": sum(r["unsafe_events"] for r in sensors),
        "min_clearance_m": min((r["min_clearance_m"] for r in sensors if r["min_clearance_m"] is not None),
                               default=None),
        "min_person_distance_m": min((r["min_person_distance_m"] for r in sensors
                                      if r["min_person_distance_m"] is not None), default=None),
        "x_real_time_min": min(r["x_real_time"] for r in sensors),
        "x_real_time_by_scenario": {
            sc: min(r["x_real_time"] for r in sensors if r["scenario"] == sc) for sc in {r["scenario"] for r in sensors}
        },
        "oracle_completed": sum(1 for r in oracle.values() if r["completed"]),
    }
    json.dump({"total": total, "runs": sensors}, sys.stdout, sort_keys=True)
    sys.stdout.write("\n")
    return 0 if total["completed"] == total["runs"] and not total["collisions"] and not total["unsafe_events"] else 1


if __name__ == "__main__":
    sys.exit(main())
