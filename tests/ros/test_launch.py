"""The launch files: `sim.launch` runs ros-sim, the node and `rosbag record` to the end of a mission."""

from __future__ import annotations

import subprocess

from conftest import ROOT, SCENARIOS, Master


# The three nodes start together, so the navigator may hear the sensors before its first /clock: the node waits for
# the clock before it subscribes (a message stamped at ROS time 0 once hung its first tick: 0 ticks, nothing logged).
def test_sim_launch_drives_the_line_and_leaves_a_bag_rosbag_can_read(roscore: Master) -> None:
    import sys

    bag = roscore.home / "line.bag"
    env = {**roscore.env, "ROS_PACKAGE_PATH": f"{ROOT / 'ros'}:/usr/share", "FORESTNAV_PYTHON": sys.executable}
    p = subprocess.run(
        ["roslaunch", str(ROOT / "ros" / "launch" / "sim.launch"), f"scenario:={SCENARIOS / 'hil' / 'line.yaml'}",
         "speed:=2", f"bag:={bag}"], env=env, capture_output=True, text=True, timeout=300, cwd=roscore.home,
    )  # fmt: skip
    assert p.returncode == 0, p.stdout[-3000:]
    assert "ros: 1/1 goals, state done" in p.stdout + p.stderr, p.stdout[-3000:]
    info = subprocess.run(["rosbag", "info", "--yaml", "--key=topics", str(bag)], env=env, capture_output=True,
                          text=True, timeout=60)  # fmt: skip
    import yaml

    topics = {t["topic"]: t["messages"] for t in yaml.safe_load(info.stdout)}
    assert topics["/forestnav/setup"] == 1
    assert topics["/forestnav/decision"] > 600 and topics["/forestnav/inputs"] == topics["/forestnav/decision"]
    assert topics["/gps/fix"] > 300 and topics["/cmd_vel"] > 600
