"""`forestnav replay FILE [--json]`: re-run a recorded navigator on its recorded inputs and compare.

FILE is a forestnav MCAP record, a ROS 1 `.bag`, a ROS 2 bag directory or a ROS 2 `.mcap` (forestnav.bags.replay):
a record or a bag with the forestnav topics replays tick for tick; a foreign bag (NavSatFix, Imu, MagneticField
only) replays with --machine and --mission and reports what the navigator did on it.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

NAME = "replay"
HELP = (
    "re-run the navigator of a record (MCAP) or a ROS bag on its recorded inputs; report the first tick whose"
    " decision differs (a bag without forestnav topics: what the navigator did on its GNSS, IMU and magnetometer)"
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "record",
        type=Path,
        help="an MCAP file that `forestnav run --record` (or drive --record) wrote, a ROS 1 .bag, a ROS 2 bag"
        " directory or a ROS 2 .mcap",
    )
    p.add_argument("--json", action="store_true", help="print the result as one JSON line at the end")
    p.add_argument(
        "--machine",
        type=Path,
        help="machine profile: needed for a bag without forestnav topics, else replaces the recorded one (what-if)",
    )
    p.add_argument(
        "--mission",
        type=Path,
        help="mission: needed for a bag without forestnav topics, else replaces the recorded one",
    )
    p.add_argument(
        "--fix-topic", help="a foreign bag's sensor_msgs/NavSatFix topic (default /gps/fix, or the only one)"
    )
    p.add_argument("--imu-topic", help="a foreign bag's sensor_msgs/Imu topic (default /imu/data, or the only one)")
    p.add_argument(
        "--mag-topic", help="a foreign bag's sensor_msgs/MagneticField topic (default /imu/mag, or the only one)"
    )
    p.add_argument(
        "--assume-clear",
        action="store_true",
        help="a foreign bag: hand every tick an empty obstacle and"
        " person detection, so that the safety gate does not stop for stale_obstacles (what-if)",
    )


def _value(v: Any) -> str:
    return "null" if v is None else repr(v)


def format_result(r: Any) -> str:
    lines = [
        f"replay {r.path}: profile {r.profile}, mission {r.mission}"
        f" (controller {r.controller}, planner {r.planner}, estimator {r.estimator})",
        f"  {r.ticks} ticks recorded, {r.compared} compared",
    ]
    d = r.first_difference
    if d is None:
        lines.append("  no tick's decision differs from the record")
    else:
        fields = "; ".join(f"{k} recorded {_value(a)}, replayed {_value(b)}" for k, (a, b) in d.fields.items())
        lines.append(f"  first difference at tick {d.tick} (t {d.t_s:.3f} s): {fields}")
        counts = ", ".join(f"{k} {n}" for k, n in r.differing_fields.items())
        lines.append(f"  {r.differing} of {r.compared} compared ticks differ ({counts})")
    if r.error is not None:
        lines.append(f"  the replay stopped: the navigator raised at {r.error}")
    return "\n".join(lines)


def _counts(d: dict[str, int]) -> str:
    return ", ".join(f"{k} {n}" for k, n in sorted(d.items())) or "none"


def format_bag_result(r: Any) -> str:
    """A foreign bag's replay, readable: its topics, the ticks, the stops, the estimate's travel, what was skipped."""
    topics = ", ".join(f"{k} {t}" for k, t in r.topics.items() if t is not None)
    lines = [
        f"replay {r.path} ({r.bag} bag, no forestnav topics): profile {r.profile}, mission {r.mission}"
        f" (controller {r.controller}, planner {r.planner}, estimator {r.estimator})",
        f"  inputs: {topics}; {_counts(r.messages)} messages used",
        f"  {r.ticks} ticks at {r.control_rate_hz:g} Hz over {r.duration_s:.2f} s; nothing recorded to compare",
        f"  actions: {_counts(r.actions)}; stops: {_counts(r.stops)}",
        f"  fixes by mode: {_counts(r.fixes_by_mode)}",
    ]
    moved = r.moved_xy_m
    if moved is None:
        lines.append("  the estimate never became valid")
    else:
        (x0, y0), (x1, y1) = r.estimate_start_xy, r.estimate_end_xy
        lines.append(
            f"  estimate moved {moved[0]:+.2f} m east, {moved[1]:+.2f} m north:"
            f" ({x0:.2f}, {y0:.2f}) -> ({x1:.2f}, {y1:.2f}) m; last phase {r.phase}, goal {r.goal_index}"
        )
    lines.append(f"  rejected: {_counts(r.rejected)}; stamped 0 (binned by receive time): {r.receive_time_stamps}")
    lines += [f"  note: {n}" for n in r.notes]
    if r.error is not None:
        lines.append(f"  the replay stopped: the navigator raised at {r.error}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from forestnav.bags.replay import BagReplayResult, replay_source

    result = replay_source(
        args.record, machine=args.machine, mission=args.mission, fix_topic=args.fix_topic,
        imu_topic=args.imu_topic, mag_topic=args.mag_topic, assume_clear=args.assume_clear,
    )  # fmt: skip
    print(format_bag_result(result) if isinstance(result, BagReplayResult) else format_result(result))
    if args.json:
        sys.stdout.write(json.dumps(result.to_json(), sort_keys=True) + "\n")
    return 0
