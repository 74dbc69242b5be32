"""`forestnav export FILE.mcap --to ros1|ros2 OUT [--json]`: a record as a ROS bag of standard messages."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

NAME = "export"
HELP = (
    "write a record (MCAP) as a ROS 1 bag (OUT.bag) or a ROS 2 bag directory (OUT, MCAP storage): NavSatFix, Imu,"
    " MagneticField, Odometry, Twist, the true pose, and the forestnav topics that make the bag replay"
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("record", type=Path, help="an MCAP file that `forestnav run --record` (or drive --record) wrote")
    p.add_argument("--to", required=True, choices=("ros1", "ros2"), help="the bag's ROS version")
    p.add_argument("out", type=Path, help="the bag to write (ros1: OUT.bag; ros2: the directory OUT); must not exist")
    p.add_argument("--json", action="store_true", help="print the topics and message counts as one JSON line")


def format_result(r: Any) -> str:
    kind = "ROS 1 bag" if r.format == "ros1" else f"ROS 2 bag ({r.storage} storage)"
    lines = [f"export {r.record} -> {r.out}: {kind}, {r.ticks} ticks"]
    width = max((len(t) for t in r.topics), default=0)
    for topic, (msgtype, n) in sorted(r.topics.items()):
        lines.append(f"  {topic:<{width}}  {n:>7}  {msgtype}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from forestnav.bags.export import check_out, export_record
    from forestnav.core.inputs import check_input_file
    from forestnav.core.progress import Progress, wanted
    from forestnav.record.reader import open_record

    check_input_file(args.record, "record")
    check_out(args.to, args.out)  # before the work: an existing OUT is refused, never overwritten
    with open_record(args.record) as (reader, _meta):
        summary = reader.get_summary()
        total = None
        if summary is not None and summary.statistics is not None:
            ids = [cid for cid, ch in summary.channels.items() if ch.topic == "/navigator/inputs"]
            total = sum(summary.statistics.channel_message_counts.get(cid, 0) for cid in ids)
    with Progress(total, "export", enabled=wanted(args.json), unit="tick") as bar:
        result = export_record(args.record, args.to, args.out, on_tick=lambda n: bar.set_to(n))
    print(format_result(result))
    if args.json:
        sys.stdout.write(json.dumps(result.to_json(), sort_keys=True) + "\n")
    return 0
