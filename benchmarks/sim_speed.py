"""How much faster than real time a mission simulates, start-up included.

Runs `forestnav run SCENARIO --json` as a fresh process several times and reports, per
run, the simulated time over the process's wall time (the peer is the real clock: a
ratio of 1 would be real time). Prints one JSON object. The sources are byte-compiled
first, as an install (or `make demo`) does, so that the figure is not a compiler's.

    .venv/bin/python benchmarks/sim_speed.py [--scenario scenarios/square.yaml] [--repeat 5]
"""

from __future__ import annotations

import argparse
import compileall
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

from forestnav.core.progress import track, wanted

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "square.yaml"))
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    compileall.compile_dir(str(ROOT / "src"), quiet=1)
    exe = Path(sys.executable).with_name("forestnav")
    ratios, walls, in_process = [], [], []
    sim_time = 0.0
    for _ in track(range(args.repeat), "forestnav run", enabled=wanted()):  # a bar on a terminal's stderr only
        t0 = time.perf_counter()
        out = subprocess.run([str(exe), "run", args.scenario, "--json"], check=True, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        summary = json.loads(out.stdout.strip().splitlines()[-1])
        sim_time = summary["sim_time_s"]
        walls.append(wall)
        ratios.append(sim_time / wall)
        in_process.append(sim_time / summary["wall_time_s"])
    print(
        json.dumps(
            {
                "scenario": args.scenario,
                "sim_time_s": sim_time,
                "process_wall_s_median": statistics.median(walls),
                "speedup_with_startup_median": statistics.median(ratios),
                "speedup_with_startup_min": min(ratios),
                "speedup_simulation_only_median": statistics.median(in_process),
                "repeat": args.repeat,
            }
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
