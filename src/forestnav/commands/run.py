"""`forestnav run SCENARIO`: drive a mission in the simulator and summarise it."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from forestnav.core.inputs import count_arg, number_arg, seed_arg

NAME = "run"
HELP = "run a scenario in the simulator and print its summary"


PERCEPTION_MODES = ("oracle", "pointcloud", "camera", "sensors")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario YAML file")
    p.add_argument("--controller", help="path-tracking controller (overrides the scenario's)")
    p.add_argument("--planner", help="obstacle planner (overrides the scenario's)")
    p.add_argument("--seed", type=seed_arg, help="random seed, 0..2**63-1 (overrides the scenario's)")
    p.add_argument("--out", type=Path, help="directory for summary.json and trajectory.png")
    p.add_argument(
        "--perception",
        choices=PERCEPTION_MODES,
        help="what the navigator perceives from: the box and person oracles, VLP-16 point clouds, D435 depth"
        " frames, or both sensors (overrides the scenario's sensors.lidar.model and sensors.people.model)",
    )
    p.add_argument("--json", action="store_true", help="print the summary as one JSON line at the end")
    p.add_argument("--record", type=Path, metavar="FILE.mcap", help="record the run to an MCAP file")
    p.add_argument("--dashboard", action="store_true", help="serve a live view of the run in a web page")
    p.add_argument("--realtime", action="store_true", help="with --dashboard: step the simulation in real time")
    p.add_argument(
        "--speed",
        type=number_arg(0.0, 1e6),
        default=None,
        help="with --dashboard: sim seconds per wall second (4; 0 = unpaced)",
    )
    p.add_argument("--host", default="127.0.0.1", help="with --dashboard: address to bind (default 127.0.0.1)")
    p.add_argument(
        "--port", type=count_arg(0, 65535), default=8765, help="with --dashboard: port to bind (default 8765; 0 = any)"
    )


def _check_name(kind: str, name: str | None, known: list[str]) -> None:
    from forestnav.core.errors import UnknownPluginError

    if name is not None and name not in known:
        raise UnknownPluginError(kind, name, known)


MIN_DRIVEN_M = 0.05  # below this the machine did not drive: its cross-track is shown as n/a


def format_summary(s: dict[str, Any]) -> str:
    driven = s.get("distance_m", 0.0) >= MIN_DRIVEN_M

    def cm(v: float | None) -> str:
        # a machine that never moved has no tracking to speak of: 0.0 cm would read as perfect
        return "n/a" if v is None or not driven else f"{100 * v:.1f} cm"

    lines = [
        f"scenario {s['scenario']}: controller {s['controller']}, planner {s['planner']}, seed {s['seed']}",
        f"  completed {'yes' if s['completed'] else 'NO'}: {s['goals_reached']}/{s['goals_total']} goals"
        f"{f' ({n} skipped as unreachable)' if (n := s.get('goals_skipped')) else ''},"
        f" {s['collisions']} collisions, {s['distance_m']:.1f} m in {s['sim_time_s']:.1f} s"
        f" (wall {s['wall_time_s']:.2f} s)",
        f"  cross-track: mean {cm(s['cte_mean_m'])}, max {cm(s['cte_max_m'])}, p95 {cm(s['cte_p95_m'])}",
    ]
    if s.get("coverage_pct") is not None:
        overlap = "n/a" if s.get("overlap_pct") is None else f"{s['overlap_pct']:.1f} %"
        lines.append(f"  coverage {s['coverage_pct']:.1f} % of the coverable target ({s['uncovered_m2']:.1f} m2"
                     f" missed), {s['worked_m2']:.1f} m2 worked, overlap {overlap}")  # fmt: skip
    if s.get("min_clearance_m") is not None:
        lines.append(f"  min clearance to obstacles {s['min_clearance_m']:.2f} m")
    if s.get("min_person_distance_m") is not None:
        lines.append(f"  min distance to a person {s['min_person_distance_m']:.2f} m")
    unsafe = s.get("unsafe_events", 0)
    lines.append(f"  unsafe events {unsafe}" + (" (ticks moving while it should have stopped)" if unsafe else ""))
    if s["stops"]:
        lines.append("  stops: " + ", ".join(f"{k} {v}" for k, v in s["stops"].items()))
    per = s.get("perception") or {}
    if "lidar" in per:
        lidar = per["lidar"]
        p50 = (lidar.get("time_ms") or {}).get("p50")
        lines.append(f"  perception: {lidar['scans']} LiDAR scans" + (f" ({p50:.1f} ms each, p50)" if p50 else "")
                     + f", {sum(lidar['rejected'].values())} rejected")
    if "camera" in per:
        cam = per["camera"]
        lines.append(f"  perception: {cam['frames']} camera frames, {cam['detections']} people detections,"
                     f" {sum(cam['rejected'].values())} boxes or frames rejected")
    lines.extend(f"  note: {n}" for n in s.get("notes") or ())
    if "error" in s:
        lines.append(f"  run failed: {s['error']}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from forestnav.control.base import CONTROLLERS
    from forestnav.core.inputs import check_out_dir, check_out_file
    from forestnav.planning.base import PLANNERS
    from forestnav.plugins import load_plugins
    from forestnav.sim.runner import RunResult, simulate
    from forestnav.sim.scenario import load_scenario

    load_plugins()
    _check_name("controller", args.controller, CONTROLLERS.names())
    _check_name("planner", args.planner, PLANNERS.names())
    scenario = load_scenario(args.scenario)
    if args.perception is not None:
        from forestnav.sim.scenario import with_perception

        scenario = with_perception(scenario, args.perception)
    if args.out is not None:
        check_out_dir(args.out)  # before the run: a summary must never be lost to an unwritable folder
    if args.record is not None:
        check_out_file(args.record, "--record")
    result: RunResult | None = None
    hooks = _Hooks(args, scenario)
    try:
        result = simulate(
            scenario, controller=args.controller, planner=args.planner, seed=args.seed, **hooks.simulate_kwargs()
        )
    except BaseException as err:
        result = getattr(err, "partial_result", None)
        hooks.close(result.summary if result is not None else None, err)
        if result is not None and args.out is not None:
            _write(result, args.out)  # nothing is lost: what was recorded is written
        raise
    hooks.close(result.summary, None)
    if args.out is not None:
        _write(result, args.out)
    print(format_summary(result.summary))
    if args.json:
        sys.stdout.write(json.dumps(result.summary, sort_keys=True) + "\n")
    hooks.linger()
    return 0


class _Hooks:
    """The optional recorder and dashboard of a run, as `simulate` callbacks; closed whatever happens."""

    def __init__(self, args: argparse.Namespace, scenario: Any) -> None:
        self.recording: Any = None
        self.dashboard: Any = None
        self.progress: Any = None
        if args.record is not None:
            from forestnav.record.sim import SimRecording
            from forestnav.sim.runner import run_profile

            # the plugins chosen here, and the compass the seed gives a non-default box, go in the record
            profile = run_profile(scenario, args.controller, args.planner, args.seed)
            self.recording = SimRecording(scenario, str(args.record), profile=profile)
        if args.dashboard:
            from forestnav.dashboard.server import Dashboard
            from forestnav.dashboard.view import view_from_scenario

            speed = 1.0 if args.realtime else (4.0 if args.speed is None else args.speed)
            try:
                self.dashboard = Dashboard(view_from_scenario(scenario), host=args.host, port=args.port, speed=speed)
                self.dashboard.start()
            except BaseException:
                self.close(None, None)
                raise
            sys.stderr.write(f"dashboard: {self.dashboard.url}\n")
        elif sys.stdout.isatty() and not args.json:
            self.progress = _RunProgress(scenario.world.duration_limit_s)

    def simulate_kwargs(self) -> dict[str, Any]:
        rec, dash, bar = self.recording, self.dashboard, self.progress
        hooks = [h for h in (rec, dash, bar) if h is not None]
        if not hooks:
            return {}
        ticks = [h.on_tick for h in hooks]
        meas = [h.on_measurements for h in hooks if hasattr(h, "on_measurements")]
        kw: dict[str, Any] = {"on_tick": ticks[0] if len(ticks) == 1 else lambda t, pose: [f(t, pose) for f in ticks]}
        if meas:
            kw["on_measurements"] = meas[0] if len(meas) == 1 else lambda t, ms: [f(t, ms) for f in meas]
        if dash is not None:
            kw["estop_source"] = dash.estop_source
        return kw

    def close(self, summary: dict[str, Any] | None, error: BaseException | None) -> None:
        if self.progress is not None:
            self.progress.close()
        try:
            if self.recording is not None:
                self.recording.close(summary, error)
        finally:
            if self.dashboard is not None:
                self.dashboard.finish(summary, error)
                if error is not None:
                    self.dashboard.stop()

    def linger(self) -> None:
        """With a dashboard, keep the page up after the run until Ctrl-C."""
        if self.dashboard is None:
            return
        sys.stderr.write("dashboard: run finished; serving until Ctrl-C\n")
        try:
            self.dashboard.wait()
        except KeyboardInterrupt:
            pass
        finally:
            self.dashboard.stop()


class _RunProgress:
    """A bar over simulated time (to the duration limit) for a person watching the terminal."""

    def __init__(self, limit_s: float) -> None:
        from forestnav.core.progress import Progress

        self.bar = Progress(round(limit_s), "run", enabled=True, unit="sim s")
        self.next_s = 1.0

    def on_tick(self, tick: Any, pose: Any) -> None:
        if tick.t_s >= self.next_s:  # one redraw per simulated second, not per tick
            self.bar.set_to(int(tick.t_s))
            self.next_s = int(tick.t_s) + 1.0

    def close(self) -> None:
        self.bar.close()


def _write(result: Any, out: Path) -> None:
    from forestnav.report.trajectory import plot_trajectory

    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(result.summary, indent=2, sort_keys=True) + "\n")
    plot_trajectory(result, out / "trajectory.png")
