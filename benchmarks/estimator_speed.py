"""Per-tick cost of the estimators on one recorded measurement stream.

Simulates a mission once, recording every navigator tick's inputs (time, measurements,
last command), then replays that same stream through each estimator alone and reports
the mean time per ``update()`` call, both wall clock and the thread's CPU time (steadier
on a shared machine). The ``gnss_compass`` estimator is the peer: the
ratio ekf / gnss_compass is what to compare across machines. With ``--reference`` (on by
default when the file exists) the frozen numpy EKF of the equivalence test is timed too,
so "before" and "after" come from the same run. Prints one JSON object.

    .venv/bin/python benchmarks/estimator_speed.py [--scenario scenarios/square.yaml] [--repeat 7]
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from forestnav.assembly import build_estimator
from forestnav.core.progress import track, wanted
from forestnav.core.types import Measurement, Twist
from forestnav.navigator import Navigator
from forestnav.sim import runner
from forestnav.sim.scenario import Scenario, load_scenario

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "tests" / "estimation" / "ekf_reference.py"
Call = tuple[float, list[Measurement], Twist]


def record(scenario: Scenario) -> list[Call]:
    """The navigator's estimator inputs, tick by tick, from one simulated run."""
    calls: list[Call] = []
    orig = Navigator.step

    def rec(self: Navigator, now: float, ms: Any) -> Any:
        calls.append((now, list(ms), self._last_cmd))
        return orig(self, now, ms)

    Navigator.step = rec  # type: ignore[method-assign]
    try:
        runner.simulate(scenario)
    finally:
        Navigator.step = orig  # type: ignore[method-assign]
    return calls


def time_per_tick_us(
    makers: dict[str, Callable[[], Any]], calls: list[Call], repeat: int, *, progress: bool = False
) -> tuple[dict[str, float], dict[str, float]]:
    """Best-of-``repeat`` mean µs per update() for each estimator: (wall clock, thread CPU time).

    A fresh estimator per pass (the same work each time); the estimators take turns within
    each round, so a busy machine slows them alike. CPU time leaves out the time the process
    waits for a core, which on a loaded machine is most of the wall-clock noise.
    """
    wall = dict.fromkeys(makers, float("inf"))
    cpu = dict.fromkeys(makers, float("inf"))
    for _ in track(range(repeat), "rounds", enabled=progress):
        for name, make in makers.items():
            est = make()
            c0, t0 = time.thread_time(), time.perf_counter()
            for now, ms, cmd in calls:
                est.update(now, ms, cmd)
            wall[name] = min(wall[name], time.perf_counter() - t0)
            cpu[name] = min(cpu[name], time.thread_time() - c0)
    n = len(calls)
    return {k: 1e6 * v / n for k, v in wall.items()}, {k: 1e6 * v / n for k, v in cpu.items()}


def load_reference(scenario: Scenario) -> Callable[[], Any]:
    spec = importlib.util.spec_from_file_location("ekf_reference", REFERENCE)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules["ekf_reference"] = mod
    spec.loader.exec_module(mod)
    ekf = build_estimator(runner.run_profile(scenario), scenario.mission, "ekf")
    cfg = mod.EkfConfig(**{k: getattr(ekf.config, k) for k in mod.EkfConfig.__dataclass_fields__})  # type: ignore[attr-defined]

    def make() -> Any:
        return mod.ReferenceEkf(ekf.frame, ekf.lever_fwd_m, ekf.lever_left_m, ekf.mag_calibration, cfg)  # type: ignore[attr-defined]

    return make


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "square.yaml"))
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--no-reference", action="store_true", help="skip the frozen numpy EKF")
    args = ap.parse_args()
    scenario = load_scenario(args.scenario)
    calls = record(scenario)
    makers: dict[str, Callable[[], Any]] = {
        name: (lambda name=name: build_estimator(runner.run_profile(scenario), scenario.mission, name))
        for name in ("gnss_compass", "ekf")
    }
    if not args.no_reference and REFERENCE.exists():
        makers["ekf_reference"] = load_reference(scenario)
    us, cpu = time_per_tick_us(makers, calls, args.repeat, progress=wanted())  # a bar on a terminal's stderr
    out: dict[str, Any] = {
        "scenario": args.scenario,
        "ticks": len(calls),
        "repeat": args.repeat,
        "ekf_us_per_tick": round(us["ekf"], 2),
        "gnss_compass_us_per_tick": round(us["gnss_compass"], 2),
        "ekf_over_gnss_compass": round(us["ekf"] / us["gnss_compass"], 2),
        "cpu_ekf_us_per_tick": round(cpu["ekf"], 2),
        "cpu_gnss_compass_us_per_tick": round(cpu["gnss_compass"], 2),
        "cpu_ekf_over_gnss_compass": round(cpu["ekf"] / cpu["gnss_compass"], 2),
    }
    if "ekf_reference" in us:
        out["ekf_reference_us_per_tick"] = round(us["ekf_reference"], 2)
        out["ekf_speedup_over_reference"] = round(us["ekf_reference"] / us["ekf"], 2)
        out["cpu_ekf_reference_us_per_tick"] = round(cpu["ekf_reference"], 2)
        out["cpu_ekf_speedup_over_reference"] = round(cpu["ekf_reference"] / cpu["ekf"], 2)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
