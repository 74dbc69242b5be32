"""`forestnav ros --machine M.yaml --mission MI.yaml`: the navigator as a ROS 1 node."""

from __future__ import annotations

import argparse
import sys

from forestnav.core.inputs import number_arg, seed_arg

NAME = "ros"
HELP = "run the navigator as a ROS 1 node (same assembly and loop as drive; topics in forestnav.ros.node)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--machine", metavar="M.yaml", help="machine profile")
    p.add_argument("--mission", metavar="MI.yaml", help="mission (its datum: the map's origin)")
    p.add_argument("--scenario", metavar="S.yaml", help="instead of --machine/--mission: a scenario's (for ros-sim)")
    p.add_argument("--seed", type=seed_arg, help="with --scenario: the seed ros-sim runs (its box's compass)")
    p.add_argument("--autostart", action="store_true", help="start as soon as every input is ready (no ~start call)")
    p.add_argument("--exit-when-done", action="store_true", help="end the node when the mission is done")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON line at the end")
    p.add_argument("--wait-for-recorder", type=number_arg(0.0, 600.0), default=0.0, metavar="S",
                   help="hold the first tick up to S s until a recorder (rosbag) hears the /forestnav topics")
    p.add_argument("remap", nargs="*", metavar="FROM:=TO", help="ROS remappings, e.g. gps/fix:=/duro/fix")


def run(args: argparse.Namespace) -> int:
    import threading

    from forestnav.config.mission import load_mission
    from forestnav.config.profile import load_profile
    from forestnav.core.errors import ConfigError
    from forestnav.ros.env import import_rospy, init_node

    if args.scenario is not None:
        if args.machine or args.mission:
            raise ConfigError("give --scenario, or --machine and --mission, not both")
        from forestnav.sim.runner import run_profile
        from forestnav.sim.scenario import load_scenario

        scenario = load_scenario(args.scenario)
        profile, mission = run_profile(scenario, None, None, args.seed), scenario.mission
    elif args.machine and args.mission:
        profile, mission = load_profile(args.machine), load_mission(args.mission)
    else:
        raise ConfigError("give --machine and --mission (or --scenario)")
    if not mission.has_datum:
        raise ConfigError(f"{mission.source}: datum: required on the machine (the map frame's origin)")
    rospy = import_rospy()
    from forestnav.ros.node import ForestnavNode, NodeOptions, summary_line

    init_node(rospy, "forestnav", args.remap)
    options = NodeOptions(
        autostart=args.autostart, wait_for_recorder_s=args.wait_for_recorder
    )
    node = ForestnavNode(rospy, profile, mission, options)
    stop = threading.Event()
    try:
        while not rospy.is_shutdown() and not stop.is_set():
            if args.exit_when_done and node.done.wait(0.1):
                break
            stop.wait(0.1)
    finally:  # Ctrl-C and SIGTERM arrive here as exceptions: the tracks are zeroed and the summary written
        node.shutdown()
        summary = node.summary()
        print(f"ros: {summary['goals_reached']}/{summary['goals_total']} goals, state {summary['state']},"
              f" {summary['ticks']} ticks, stops {summary['stops']}")  # fmt: skip
        if args.json:
            sys.stdout.write(summary_line(summary) + "\n")
        sys.stdout.flush()
        rospy.signal_shutdown("forestnav ros ended")
    return 0
