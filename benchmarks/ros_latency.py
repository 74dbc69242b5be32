"""The ROS node's timing against `drive`'s loop, in the same run, on the same simulated line.

Both run the mission in real time against a simulated machine: `forestnav ros` with `forestnav
ros-sim` on a roscore of its own (127.0.0.1, a free port), and `forestnav drive` with `forestnav
sim-machine` over TCP and a pty. Each reports, on its own clock, the median time from a GNSS fix's
arrival to the command its tick sent (`fix_to_command_p50_ms`) and the 99th percentile of how late
a tick started (`period_jitter_p99_ms`); the JSON gives both and their ratios (ROS / drive).

Run it with the ROS venv's Python (`.venv-ros/bin/python benchmarks/ros_latency.py`, see `make ros`).
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
KEYS = ("fix_to_command_p50_ms", "period_jitter_p99_ms", "tick_p50_ms", "tick_p99_ms", "overruns", "ticks")


def _last_json(text: str) -> dict[str, Any]:
    for line in reversed(text.strip().splitlines()):
        if line.startswith("{"):
            return dict(json.loads(line))
    raise SystemExit(f"no JSON line in: {text[-1500:]}")


def _cli(*argv: str) -> list[str]:
    return [sys.executable, "-m", "forestnav.cli", *argv]


def run_ros(scenario: Path, work: Path) -> dict[str, Any]:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = {**os.environ, "ROS_MASTER_URI": f"http://127.0.0.1:{port}", "ROS_IP": "127.0.0.1",
           "ROS_HOME": str(work / "ros_home")}  # fmt: skip
    core = subprocess.Popen(["roscore", "-p", str(port)], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)  # fmt: skip
    try:
        time.sleep(3.0)
        sim = subprocess.Popen(_cli("ros-sim", str(scenario), "--out-dir", str(work / "ros")), env=env,
                               stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)  # fmt: skip
        assert sim.stdout is not None
        sim.stdout.readline()
        node = subprocess.run(_cli("ros", "--machine", str(work / "ros" / "machine.yaml"), "--mission",
                                   str(work / "ros" / "mission.yaml"), "--autostart", "--exit-when-done", "--json"),
                              env=env, capture_output=True, text=True, timeout=600)  # fmt: skip
        sim.communicate(timeout=60)
        return _last_json(node.stdout)
    finally:
        os.killpg(core.pid, 15)
        core.wait(15)


def run_drive(scenario: Path, work: Path) -> dict[str, Any]:
    sim = subprocess.Popen(_cli("sim-machine", str(scenario), "--out-dir", str(work / "drive")),
                           stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)  # fmt: skip
    assert sim.stdout is not None
    docs = json.loads(sim.stdout.readline())
    drive = subprocess.run(_cli("drive", "--machine", docs["machine"], "--mission", docs["mission"], "--autostart",
                                "--json", "--yes-the-area-is-clear"), capture_output=True, text=True, timeout=600)
    sim.communicate(timeout=60)
    return _last_json(drive.stdout)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "hil" / "line.yaml")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="forestnav-ros-latency-") as tmp:
        work = Path(tmp)
        ros, drive = run_ros(args.scenario, work), run_drive(args.scenario, work)
    out: dict[str, Any] = {
        "scenario": args.scenario.name,
        "ros": {k: ros.get(k) for k in KEYS} | {"completed": ros.get("completed")},
        "drive": {k: drive.get(k) for k in KEYS} | {"completed": drive.get("completed")},
    }
    out["ratio_ros_to_drive"] = {
        k: (ros[k] / drive[k] if ros.get(k) and drive.get(k) else None)
        for k in ("fix_to_command_p50_ms", "period_jitter_p99_ms", "tick_p50_ms")
    }
    print(json.dumps(out, sort_keys=True))


if __name__ == "__main__":
    main()
