"""`forestnav plan-area AREA --tool-width W`: coverage passes over an area, written as a mission.

AREA is GeoJSON or KML in lat/lon (converted with `--datum`), or a YAML polygon in local metres
(`boundary`, `holes`, optional `trees`, `keep_out`, `datum`); see docs/coverage.md. The mission written
with `--out` holds the passes as waypoints, the geofence and the `area:` that `forestnav run` and the
coverage measurement read. With `--json` the last stdout line is the plan's summary.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from forestnav.core.inputs import count_arg, number_arg

NAME = "plan-area"
HELP = "plan coverage passes over an area (GeoJSON, KML or a YAML polygon) and write them as a mission"

ORDERS = ("boustrophedon", "snake")  # forestnav.coverage.plan.ORDERS (not imported: it loads shapely)
OBJECTIVES = ("turns", "length")
FLAGS = {"tool_width_m": "--tool-width", "headland_m": "--headland", "keep_out": "--keep-out", "area": ""}


def _auto_or_number(minimum: float | None) -> Any:
    """An argparse type: `auto` (None) or a finite number, at least `minimum`."""
    parse_number: Any = number_arg(minimum)

    def parse(text: str) -> float | None:
        return None if text.strip().lower() == "auto" else float(parse_number(text))

    parse.__name__ = "auto or number"
    return parse


def _datum(text: str) -> tuple[float, float]:
    from forestnav.coverage.area import parse_datum_arg

    try:
        return parse_datum_arg(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


_datum.__name__ = "LAT,LON"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("area", help="the area: GeoJSON or KML (lat/lon), or YAML in local metres (boundary, holes, ...)")
    p.add_argument("--tool-width", type=number_arg(positive=True), required=True, metavar="W",
                   help="the tool's working width, m")  # fmt: skip
    p.add_argument("--machine", type=Path, metavar="M.yaml",
                   help="machine profile: footprint, tool offset, obstacle clearance, speeds (default: the defaults)")
    p.add_argument("--datum", type=_datum, metavar="LAT,LON",
                   help="origin of the local frame (needed for lat/lon; default: the area file's datum)")
    p.add_argument("--headland", type=_auto_or_number(0.0), default=None, metavar="auto|METRES",
                   help="headland width: auto (as wide as the turns need, default) or metres")
    p.add_argument("--angle", type=_auto_or_number(None), default=None, metavar="auto|DEG",
                   help="swath direction, degrees CCW from east: auto (default) or degrees")
    p.add_argument("--order", choices=ORDERS, default="boustrophedon", help="the order of the swaths in a cell")
    p.add_argument("--objective", choices=OBJECTIVES, default="turns",
                   help="--angle auto: the fewest turns (default) or the shortest path")
    p.add_argument("--turn-radius", type=number_arg(0.0), default=0.0, metavar="M",
                   help="0 (default): pivot turns; > 0: U or loop turns of this radius")
    p.add_argument("--keep-out", type=Path, action="append", default=[], metavar="FILE",
                   help="polygons not to work (GeoJSON, KML, or YAML keep_out: [...]); repeatable")
    p.add_argument("--part", type=count_arg(0), metavar="N", help="the polygon to plan when the file holds several")
    p.add_argument("--name", help="the mission's name (default: the area's)")
    p.add_argument("--out", type=Path, metavar="mission.yaml", help="write the mission here")
    p.add_argument("--json", action="store_true", help="print the plan's summary as one JSON line at the end")


def run(args: argparse.Namespace) -> int:
    from forestnav.config.documents import dump_yaml
    from forestnav.config.mission import DEFAULT_DATUM, mission_to_dict
    from forestnav.config.profile import MachineProfile, load_profile
    from forestnav.core.errors import ConfigError
    from forestnav.core.inputs import check_input_file, check_out_file, write_out_file
    from forestnav.coverage.area import load_area, load_keep_out
    from forestnav.coverage.plan import PlanError, config_for, plan_coverage, to_mission

    check_input_file(args.area, "AREA")
    if args.out is not None:
        check_out_file(args.out)  # before the work: a plan must never be lost to an unwritable path
    profile = load_profile(args.machine) if args.machine is not None else MachineProfile()
    spec = load_area(args.area, datum=args.datum, part=args.part)
    datum = args.datum if args.datum is not None else spec.datum
    keep_out = [ring for f in args.keep_out for ring in load_keep_out(check_input_file(f, "--keep-out"),
                                                                      datum=datum)]  # fmt: skip
    try:
        cfg = config_for(profile, args.tool_width, headland_m=args.headland, angle_deg=args.angle,
                         order=args.order, objective=args.objective, turn_radius_m=args.turn_radius)  # fmt: skip
    except ValueError as err:
        raise ConfigError(f"{args.area}: {err}") from None
    trees = [(t.x_m, t.y_m, t.radius_m) for t in spec.trees]
    try:
        plan = plan_coverage(spec.area, cfg, keep_out=keep_out, trees=trees)
    except PlanError as err:
        flag = FLAGS.get(err.key, "")
        value = {"--tool-width": args.tool_width, "--headland": args.headland}.get(flag)
        what = f"{flag} {value:g}" if value is not None else flag
        raise ConfigError(f"{args.area}: {what + ': ' if what else ''}{err.problem}") from None
    mission = to_mission(
        plan, name=args.name or spec.name or Path(args.area).stem, datum=datum or DEFAULT_DATUM,
        has_datum=datum is not None, description=f"coverage passes planned by forestnav plan-area from {args.area}",
        source=str(args.out or "<plan-area>"),
    )  # fmt: skip
    summary = {"area": str(args.area), **plan.summary}
    if args.out is not None:
        write_out_file(args.out, dump_yaml(mission_to_dict(mission)))
        summary["out"] = str(args.out)
    print(format_summary(summary))
    if args.json:
        sys.stdout.write(json.dumps(summary, sort_keys=True) + "\n")
    return 0


def format_summary(s: dict[str, Any]) -> str:
    lines = [
        f"area {s['area']}: {s['area_m2']:.0f} m2 ({s['coverable_m2']:.0f} m2 coverable), tool {s['tool_width_m']:g} m",
        f"  headland {s['headland_m']:.2f} m ({s['headland_rings']} rings, {s['ring_passes']} ring passes),"
        f" {s['swaths']} swaths at {s['angle_deg']:.2f} deg in {s['cells']} cells, {s['order']} order",
        f"  path {s['total_length_m']:.0f} m ({s['work_length_m']:.0f} m of passes), {s['turn_count']} turns,"
        f" {s['transits']} transits, {s['pivots']} pivots, {s['waypoints']} waypoints",
        f"  predicted coverage {s['predicted_coverage_pct']:.1f} % of the coverable area,"
        f" about {s['estimated_time_s'] / 60:.0f} min",
    ]
    if s.get("out"):
        lines.append(f"  wrote {s['out']}")
    return "\n".join(lines)
