"""`forestnav report` on big records: peak memory (max RSS) and time, against a record ten times smaller.

Builds (or takes) records of two sizes, runs `forestnav report` on each in a fresh process, and prints
one JSON object: per record its size, ticks, peak RSS and wall time, and the ratios of the big one to
the small one. Memory that does not grow with the record gives an RSS ratio near 1 while the size
ratio is about 10; time per MB says whether the time grows linearly.

    .venv/bin/python benchmarks/report_memory.py                      # builds ~100 MB and ~1 GB records in /tmp
    .venv/bin/python benchmarks/report_memory.py --records SMALL.mcap BIG.mcap
    .venv/bin/python benchmarks/report_memory.py --sizes-mb 5 50 --keep --workdir /tmp/rm

Building runs `forestnav run` on a long mission (a goal 40 km away, then back) for a duration limit
chosen from the size wanted (about 64 s of simulated run per MB of record: 6 minutes for 1 GB).
`--source DIR` measures another checkout's `src` (e.g. the code before a change) on the same records.
The built records are deleted at the end unless `--keep`.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SIM_S_PER_MB = 64.0  # simulated seconds of the far mission per MB of record (zstd level 1, 20 Hz ticks)
SCENARIO = """name: far_goal
description: a goal 40 km east and back, for big records (benchmarks/report_memory.py)
seed: 1
duration_limit_s: {duration_s}
datum: {{lat: 40.2033, lon: -8.4103}}
start: {{x: 0.0, y: 0.0, yaw_deg: 0.0}}
waypoints:
  - [40000, 0]
  - [0, 50]
gnss:
  mode: rtk_fixed
controller: nonlinear
"""
# run in a fresh interpreter so that its peak RSS is the report's alone
PROBE = """
import json, resource, sys, time
t0 = time.perf_counter()
from forestnav.cli import main
code = main(["report", sys.argv[1], "--out", sys.argv[2]])
wall = time.perf_counter() - t0
rss_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # kilobytes on Linux
print(json.dumps({"exit": code, "time_s": wall, "peak_rss_mb": rss_kb / 1024.0}))
"""


def build(path: Path, size_mb: float) -> float:
    """Record the far mission to `path`, about `size_mb` MB; returns the wall time it took."""
    scenario = path.with_suffix(".yaml")
    scenario.write_text(SCENARIO.format(duration_s=round(size_mb * SIM_S_PER_MB)), encoding="utf-8")
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "forestnav.cli", "run", str(scenario), "--record", str(path)],
        check=True, stdout=subprocess.DEVNULL,
    )  # fmt: skip
    return time.perf_counter() - t0


def measure(record: Path, out: Path, source: Path | None) -> dict[str, float]:
    env = dict(os.environ)
    if source is not None:
        env["PYTHONPATH"] = str(source)
    proc = subprocess.run(
        [sys.executable, "-c", PROBE, str(record), str(out)], env=env, capture_output=True, text=True, check=False
    )
    lines = proc.stdout.strip().splitlines()
    if proc.returncode != 0 or not lines:
        raise SystemExit(f"report_memory: the report on {record} failed: {proc.stderr.strip().splitlines()[-1:]}")
    result: dict[str, float] = json.loads(lines[-1])
    return result


def ticks_of(record: Path) -> int | None:
    from mcap.reader import make_reader

    with record.open("rb") as f:
        summary = make_reader(f).get_summary()
    if summary is None or summary.statistics is None:
        return None
    by_topic = {ch.topic: cid for cid, ch in summary.channels.items()}
    cid = by_topic.get("/tractor/state")
    return None if cid is None else summary.statistics.channel_message_counts.get(cid)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--records", nargs=2, type=Path, metavar=("SMALL", "BIG"), help="existing records to measure")
    ap.add_argument("--sizes-mb", nargs=2, type=float, default=(100.0, 1000.0), metavar=("SMALL", "BIG"),
                    help="sizes of the records to build (default 100 1000)")  # fmt: skip
    ap.add_argument("--workdir", type=Path, help="where to build the records (default: a new folder in /tmp)")
    ap.add_argument("--keep", action="store_true", help="keep the built records")
    ap.add_argument("--source", type=Path, help="a src folder to import forestnav from instead of the installed one")
    args = ap.parse_args(argv)
    work = args.workdir or Path(tempfile.mkdtemp(prefix="report_memory_", dir="/tmp"))
    work.mkdir(parents=True, exist_ok=True)
    built: list[Path] = []
    out: dict[str, object] = {"source": str(args.source) if args.source else "installed"}
    try:
        if args.records:
            records = list(args.records)
        else:
            records = []
            for size in args.sizes_mb:
                path = work / f"far_{round(size)}mb.mcap"
                out[f"build_{round(size)}mb_s"] = round(build(path, size), 1)
                built.append(path)
                records.append(path)
        rows: list[dict[str, str | float | int | None]] = []
        for rec in records:
            m = measure(rec, work / (rec.stem + "_report"), args.source)
            size_mb = rec.stat().st_size / 1e6
            rows.append({
                "record": str(rec), "size_mb": round(size_mb, 1), "ticks": ticks_of(rec),
                "peak_rss_mb": round(m["peak_rss_mb"], 1), "time_s": round(m["time_s"], 1),
                "time_per_mb_s": round(m["time_s"] / size_mb, 3),
            })  # fmt: skip
        small, big = rows
        out["records"] = rows

        def ratio(key: str) -> float:
            return round(float(big[key] or 0.0) / float(small[key] or 1.0), 3)

        out |= {"size_ratio": ratio("size_mb"), "peak_rss_ratio": ratio("peak_rss_mb"),
                "time_per_mb_ratio": ratio("time_per_mb_s")}  # fmt: skip
    finally:
        for path in built:
            if not args.keep:
                path.unlink(missing_ok=True)
                path.with_suffix(".yaml").unlink(missing_ok=True)
        for rec in work.glob("*_report"):
            shutil.rmtree(rec, ignore_errors=True)
        if args.workdir is None and not args.keep:
            shutil.rmtree(work, ignore_errors=True)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
