"""`forestnav compare SCENARIO --controllers all|a,b --seeds 1-10`: every controller on every
seed, a table of mean ± sd over seeds of the cross-track indices, completion and mission time."""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path
from typing import Any

from forestnav.core.errors import ForestnavError
from forestnav.core.inputs import check_out_dir, count_arg, seed_ok

NAME = "compare"
HELP = "run several controllers on several seeds of a scenario and tabulate their tracking"
MAX_SEEDS = 1000
_SEED_PART = re.compile(r"(\d+)(?:\s*-\s*(\d+))?")


class CompareArgumentError(ForestnavError):
    """A --controllers, --seeds, --set or --jobs value does not parse."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario YAML file")
    p.add_argument("--controllers", default="all", help="'all' or a comma-separated list of controller names")
    p.add_argument("--seeds", default="1-10", help="seeds: A-B and/or a list, e.g. 1-10 or 1,3,5 (default 1-10)")
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario key, dotted for nested ones (e.g. tractor.terrain_gain=0.7); repeatable",
    )
    p.add_argument("--jobs", type=count_arg(1, 64), default=1, help="runs in parallel (processes; default 1)")
    p.add_argument("--out", type=Path, help="directory for compare.csv, indices.png and the trajectory plots")
    p.add_argument("--json", action="store_true", help="print the table as one JSON object on the last line")


def parse_seeds(text: str) -> list[int]:
    """'1-10', '1,3,5' or a mix ('1-3,7'); each seed once, in the order given."""
    seeds: list[int] = []
    for part in text.split(","):
        m = _SEED_PART.fullmatch(part.strip())
        if m is None:
            raise CompareArgumentError(f"--seeds must be A-B or a comma-separated list of integers >= 0, got {text!r}")
        a = int(m.group(1))
        b = a if m.group(2) is None else int(m.group(2))
        if b < a:
            raise CompareArgumentError(f"--seeds range {part.strip()!r} runs backwards")
        if not (seed_ok(a) and seed_ok(b)):
            raise CompareArgumentError(f"--seeds: a seed is an integer in 0..2**63-1, got {part.strip()!r}")
        if b - a >= MAX_SEEDS:
            raise CompareArgumentError(f"--seeds asks for more than {MAX_SEEDS} seeds")
        seeds.extend(range(a, b + 1))
        if len(seeds) > MAX_SEEDS:
            raise CompareArgumentError(f"--seeds asks for more than {MAX_SEEDS} seeds")
    return list(dict.fromkeys(seeds))


def parse_controllers(text: str, known: list[str]) -> list[str]:
    from forestnav.core.errors import UnknownPluginError

    if text.strip() == "all":
        return list(known)
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise CompareArgumentError("--controllers must be 'all' or a comma-separated list of names")
    for n in names:
        if n not in known:
            raise UnknownPluginError("controller", n, known)
    return list(dict.fromkeys(names))


def parse_overrides(items: list[str]) -> list[tuple[list[str], Any]]:
    from forestnav.config.documents import parse_yaml
    from forestnav.core.errors import ScenarioError

    out = []
    for item in items:
        key, sep, value = item.partition("=")
        path = [k.strip() for k in key.split(".")]
        if not sep or not all(path):
            raise CompareArgumentError(f"--set expects KEY=VALUE with a dotted KEY, got {item!r}")
        try:
            out.append((path, parse_yaml(value, f"--set {key}")))
        except ScenarioError:
            raise CompareArgumentError(f"--set {key}: the value {value!r} is not valid YAML") from None
    return out


def load_with_overrides(path: str, overrides: list[tuple[list[str], Any]]) -> Any:
    """Load the scenario; with overrides, set them in the parsed YAML and validate the result as usual."""
    from forestnav.config.documents import dump_yaml, parse_yaml, read_text
    from forestnav.sim.scenario import load_scenario, parse_scenario

    scenario = load_scenario(path)  # file and schema problems are reported against the file itself
    if not overrides:
        return scenario
    data = parse_yaml(read_text(path), path)
    for keys, value in overrides:
        node = data
        for depth, k in enumerate(keys[:-1]):
            child = node.get(k)
            if child is None:
                child = node[k] = {}
            if not isinstance(child, dict):
                raise CompareArgumentError(f"--set {'.'.join(keys)}: {'.'.join(keys[: depth + 1])} is not a mapping")
            node = child
        node[keys[-1]] = value
    return parse_scenario(dump_yaml(data), f"{path} (with --set)")


class _Progress:
    """A bar over the runs on stderr (a terminal only, and not with --json), labelled with the last run."""

    def __init__(self, total: int, enabled: bool) -> None:
        from forestnav.core.progress import Progress

        self.bar = Progress(total, "compare", enabled=enabled, unit="run")

    def __call__(self, done: int, total: int, summary: dict[str, Any]) -> None:
        self.bar.set_to(done)
        if done == total:
            self.bar.close()


def run(args: argparse.Namespace) -> int:
    from forestnav.control.base import CONTROLLERS
    from forestnav.core.progress import wanted
    from forestnav.plugins import load_plugins
    from forestnav.report.compare import aggregate, format_table, run_comparison

    load_plugins()
    controllers = parse_controllers(args.controllers, CONTROLLERS.names())
    seeds = parse_seeds(args.seeds)
    scenario = load_with_overrides(args.scenario, parse_overrides(args.overrides))
    if args.out is not None:
        check_out_dir(args.out)  # before the runs, not after them
    progress = _Progress(len(controllers) * len(seeds), wanted(args.json))
    summaries, kept = run_comparison(
        scenario, controllers, seeds, jobs=args.jobs, keep_traces=args.out is not None, on_done=progress
    )
    rows = aggregate(summaries, controllers)
    for s in summaries:
        if "error" in s:
            sys.stderr.write(f"forestnav: warning: {s['controller']} seed {s['seed']} failed: {s['error']}\n")
    n = f"{len(controllers)} controllers x {len(seeds)} seeds ({args.seeds})"
    print(f"scenario {scenario.name}: {n}, mean ± sd over seeds")
    print(format_table(rows))
    if args.out is not None:
        _write(args.out, scenario.name, rows, kept, seeds)
    if args.json:
        obj = {
            "scenario": scenario.name,
            "seeds": seeds,
            "controllers": {r.controller: r.as_dict() for r in rows},
            "runs": [{k: s.get(k) for k in _RUN_KEYS} for s in summaries],
        }
        sys.stdout.write(json.dumps(obj, sort_keys=True) + "\n")
    return 0


_RUN_KEYS = (
    "controller",
    "error",
    "seed",
    "completed",
    "collisions",
    "goals_reached",
    "goals_total",
    "cte_mean_m",
    "cte_max_m",
    "cte_var_m2",
    "cte_p95_m",
    "sim_time_s",
)


def _write(out: Path, name: str, rows: Any, kept: dict[str, Any], seeds: list[int]) -> None:
    from forestnav.report.compare import plot_indices, plot_overlay, write_csv
    from forestnav.report.trajectory import plot_trajectory

    out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, out / "compare.csv")
    plot_indices(rows, out / "indices.png", f"{name}: distance from the reference line, seeds {seeds[0]}..{seeds[-1]}")
    for controller, result in kept.items():
        plot_trajectory(result, out / f"trajectory_{controller}.png", title=f"{name} — {controller}")
    if kept:
        plot_overlay(kept, out / "trajectories.png", f"{name}: every controller, seed {seeds[0]}")
