"""`forestnav sim-machine SCENARIO`: the simulated machine in real time, behind the real interfaces.

First stdout line: {"port", "gnss", "gnss_format", "imu", "obstacles", "people", "machine", "mission"},
where machine and mission are a profile and a mission file written for `forestnav drive`. Last
line: the run summary (the keys of `forestnav run --json`) scored against the simulated truth,
printed once the machine has stood still for 10 s after the last goal, at the scenario's duration
limit, or on SIGINT/SIGTERM.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from forestnav.core.inputs import seed_arg

NAME = "sim-machine"
HELP = "run a scenario's simulated machine in real time behind a pty (microcontroller) and loopback TCP ports"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario YAML file")
    p.add_argument("--seed", type=seed_arg, help="random seed, 0..2**63-1 (overrides the scenario's)")
    p.add_argument("--gnss-format", choices=("nmea", "sbp"), default="sbp", help="receiver protocol (default sbp)")
    p.add_argument("--out-dir", type=Path, help="where to write machine.yaml and mission.yaml (default: a temp dir)")


def run(args: argparse.Namespace) -> int:
    from forestnav.core.inputs import check_out_dir, check_out_file
    from forestnav.sim.machine import run_sim_machine
    from forestnav.sim.scenario import load_scenario, require_oracles

    scenario = load_scenario(args.scenario)
    require_oracles(scenario, "sim-machine")
    if args.out_dir is not None:  # checked before the pty and the ports open: the documents are drive's way in
        check_out_dir(args.out_dir, "--out-dir")
        for name in ("machine.yaml", "mission.yaml"):
            check_out_file(args.out_dir / name, "--out-dir")
    summary = run_sim_machine(scenario, args.seed, args.gnss_format, sys.stdout, args.out_dir)
    sys.stdout.write(json.dumps(summary, sort_keys=True) + "\n")
    return 0
