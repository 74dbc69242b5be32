"""`forestnav replay FILE.mcap [--json]`: re-run a recorded navigator on its recorded inputs and compare."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

NAME = "replay"
HELP = "re-run the navigator of a record (MCAP) on its recorded inputs; report the first tick whose decision differs"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("record", type=Path, help="an MCAP file that `forestnav run --record` (or drive --record) wrote")
    p.add_argument("--json", action="store_true", help="print the result as one JSON line at the end")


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


def run(args: argparse.Namespace) -> int:
    from forestnav.record.replay import replay

    result = replay(args.record)
    print(format_result(result))
    if args.json:
        sys.stdout.write(json.dumps(result.to_json(), sort_keys=True) + "\n")
    return 0
