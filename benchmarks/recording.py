"""Recording overhead: the square mission's wall time with `--record` against without, in one process.

Runs the mission alternately without and with the MCAP recorder (the same callbacks that
`forestnav run --record` installs), `--repeats` times each, and prints one JSON object with
the median wall times and their ratio. The issue's bound is ratio <= 1.3.

    .venv/bin/python benchmarks/recording.py [--scenario scenarios/square.yaml] [--repeats 7]
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

from forestnav.core.progress import Progress, wanted
from forestnav.record.sim import SimRecording
from forestnav.sim.runner import simulate
from forestnav.sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


def _cpu() -> float:
    """CPU seconds of this process and its finished children (the writer process)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "square.yaml"))
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    scenario = load_scenario(args.scenario)
    simulate(scenario, seed=args.seed)  # warm-up: imports, plugin loading, numba compilation
    plain: list[float] = []
    recorded: list[float] = []
    cpu_plain: list[float] = []
    cpu_recorded: list[float] = []
    sizes: list[int] = []
    bar = Progress(args.repeats, "plain + recorded", enabled=wanted())  # stderr on a terminal only
    with tempfile.TemporaryDirectory() as tmp, bar:
        for k in range(args.repeats):
            t0, c0 = time.perf_counter(), _cpu()
            simulate(scenario, seed=args.seed)
            plain.append(time.perf_counter() - t0)
            cpu_plain.append(_cpu() - c0)
            path = Path(tmp) / f"run{k}.mcap"
            t0, c0 = time.perf_counter(), _cpu()
            rec = SimRecording(scenario, str(path))
            result = None
            try:
                result = simulate(scenario, seed=args.seed, on_tick=rec.on_tick, on_measurements=rec.on_measurements)
            finally:
                rec.close(result.summary if result is not None else None)
            recorded.append(time.perf_counter() - t0)
            cpu_recorded.append(_cpu() - c0)
            sizes.append(path.stat().st_size)
            bar.update()
    out = {
        "scenario": scenario.name,
        "repeats": args.repeats,
        "wall_plain_s": statistics.median(plain),
        "wall_record_s": statistics.median(recorded),
        "ratio": statistics.median(recorded) / statistics.median(plain),
        "ratio_of_mins": min(recorded) / min(plain),
        "cpu_plain_s": statistics.median(cpu_plain),
        "cpu_record_s": statistics.median(cpu_recorded),  # this process and the writer process together
        "record_bytes": statistics.median(sizes),
        "bound": 1.3,
    }
    sys.stdout.write(json.dumps(out, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
