"""`forestnav ros-sim SCENARIO`: the simulated machine as a ROS 1 node (sensor topics out, commands in)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from forestnav.core.inputs import number_arg, seed_arg

NAME = "ros-sim"
HELP = "the simulated machine as a ROS 1 node; prints the truth summary JSON as its last line"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario YAML file")
    p.add_argument("--seed", type=seed_arg, help="random seed, 0..2**63-1 (overrides the scenario's)")
    p.add_argument("--drive", choices=("levels", "cmd_vel"), default="levels",
                   help="drive from /forestnav/levels (the node's bridge topic, default) or from cmd_vel")
    p.add_argument("--speed", type=number_arg(0.1, 20.0), default=1.0, help="times real time (default 1)")
    p.add_argument("--out-dir", type=Path, help="where to write machine.yaml and mission.yaml for the node")
    p.add_argument("remap", nargs="*", metavar="FROM:=TO", help="ROS remappings (anywhere on the line)")


def run(args: argparse.Namespace) -> int:
    from forestnav.core.inputs import check_out_dir
    from forestnav.ros.env import import_rospy, init_node
    from forestnav.sim.scenario import load_scenario, require_oracles

    scenario = load_scenario(args.scenario)
    require_oracles(scenario, "ros-sim")
    if args.out_dir is not None:
        check_out_dir(args.out_dir, "--out-dir")
    rospy = import_rospy()
    from forestnav.ros.sim_node import run_ros_sim

    init_node(rospy, "forestnav_sim", args.remap)
    summary = run_ros_sim(rospy, scenario, args.seed, args.drive, sys.stdout, args.out_dir, args.speed)
    sys.stdout.write(json.dumps(summary, sort_keys=True) + "\n")
    sys.stdout.flush()
    rospy.signal_shutdown("forestnav ros-sim ended")
    return 0
