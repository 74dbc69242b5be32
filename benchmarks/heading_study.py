"""Heading RMSE of each compass stage on the multipath over rough ground (thesis §4.1.3.3). Prints JSON.

    .venv/bin/python benchmarks/heading_study.py [--tilt-deg 4] [--seed 1]
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from forestnav.sim.heading_study import heading_study
from forestnav.sim.scenario import load_scenario
from forestnav.sim.world import TerrainConfig

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "multipath.yaml"))
    ap.add_argument("--tilt-deg", type=float, default=4.0, help="roll and pitch amplitude of the ground")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    tilt = math.radians(args.tilt_deg)
    sc = load_scenario(args.scenario).with_world(terrain=TerrainConfig(tilt, tilt))
    print(json.dumps({"tilt_deg": args.tilt_deg, **heading_study(sc, args.seed)}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
