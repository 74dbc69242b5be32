"""`forestnav ros` against `forestnav ros-sim` on a real roscore: missions, the e-stop, bad messages, a bag.

Each test starts its own master on a free port of 127.0.0.1. The simulated machine publishes
`/clock` (`/use_sim_time` is set), so the node ticks on simulated time and the runs go at twice
real time without changing what the navigator sees.
"""

from __future__ import annotations

import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from conftest import SCENARIOS, Master, last_json

SPEED = 2.0
GNSS_TIMEOUT_S = 1.0  # SafetyConfig.gnss_timeout_s


@dataclass
class RosRun:
    sim: dict[str, Any]
    node: dict[str, Any]
    node_err: str
    workdir: Path


def ros_run(
    master: Master, scenario: Path, *, during: Callable[[Master], None] | None = None, record: bool = False,
    timeout_s: float = 240.0,
) -> RosRun:  # fmt: skip
    """ros-sim and the node side by side until the mission is over; both summaries."""
    master.set_param("/use_sim_time", True)
    docs = master.home / "docs"
    sim = master.start("ros-sim", str(scenario), "--speed", str(SPEED), "--out-dir", str(docs))
    assert sim.stdout is not None
    first = sim.stdout.readline()
    assert first.startswith("{"), sim.stderr.read() if sim.stderr else first
    bag = None
    if record:
        bag = master.start("rosbag", "record", "-O", str(master.home / "run.bag"), "/gps/fix", "/imu/data", "/imu/mag",
                           "/obstacles", "/people", "/cmd_vel", "/forestnav/setup", "/forestnav/inputs",
                           "/forestnav/decision", "/forestnav/levels", stdout=subprocess.DEVNULL)  # fmt: skip
        time.sleep(2.0)  # rosbag subscribes before the node publishes its first tick
    node = master.start("ros", "--machine", str(docs / "machine.yaml"), "--mission", str(docs / "mission.yaml"),
                        "--autostart", "--exit-when-done", "--json",
                        *(["--wait-for-recorder", "20"] if record else []))  # fmt: skip
    if during is not None:
        during(master)
    node_out, node_err = node.communicate(timeout=timeout_s)
    sim_out, sim_err = sim.communicate(timeout=60.0)
    if bag is not None:
        bag.send_signal(2)  # SIGINT: rosbag closes the bag
        bag.wait(30)
        deadline = time.monotonic() + 30.0  # the wrapper may exit before its recorder renames run.bag.active
        while not (master.home / "run.bag").exists() and time.monotonic() < deadline:
            time.sleep(0.1)
    assert node.returncode == 0, node_err[-3000:]
    assert sim.returncode == 0, sim_err[-3000:]
    return RosRun(last_json(sim_out), last_json(node_out), node_err, master.home)


def _safe(r: RosRun) -> None:
    brief = {k: r.sim.get(k) for k in ("completed", "goals_reached", "collisions", "unsafe_events", "ended_by")}
    assert r.node["completed"] is True and r.node["goals_reached"] == r.node["goals_total"], r.node
    assert r.sim["completed"] is True and r.sim["collisions"] == 0 and r.sim["unsafe_events"] == 0, brief


def test_square_over_ros_completes_within_3_cm_and_its_bag_replays_to_the_same_decisions(
    roscore: Master, capsys: pytest.CaptureFixture[str]
) -> None:
    r = ros_run(roscore, SCENARIOS / "square.yaml", record=True)
    _safe(r)
    assert r.sim["goals_reached"] == 4 and r.sim["cte_mean_m"] <= 0.03
    assert r.node["rejected"] == {} and r.node["received"]["gps/fix"] > 100
    from forestnav.cli import main

    assert main(["replay", str(r.workdir / "run.bag"), "--json"]) == 0
    result = last_json(capsys.readouterr().out)
    assert result["ticks"] >= r.node["ticks"] - 5  # rosbag may miss the last ticks as it stops
    assert result["compared"] >= result["ticks"] - 5 and result["differing"] == 0, result


def test_three_obstacles_from_marker_arrays_completes_without_a_collision(roscore: Master) -> None:
    r = ros_run(roscore, SCENARIOS / "three_obstacles_right.yaml")
    _safe(r)
    assert r.node["received"]["obstacles"] > 100 and r.sim["min_clearance_m"] > 0.0


def _estop_and_bad_messages(m: Master) -> None:
    _until_diagnostics(m, 'message: "running"')  # started, on the node's state (a loaded machine starts later)
    time.sleep(6.0 / SPEED)  # well into the line
    bad = [
        ("/gps/fix", "sensor_msgs/NavSatFix", "{header: {frame_id: gps}, status: {status: -1}, latitude: 40.2,"
         " longitude: -8.41}"),
        ("/gps/fix", "sensor_msgs/NavSatFix", "{header: {frame_id: gps}, status: {status: 2}, latitude: .nan,"
         " longitude: -8.41}"),
        ("/imu/data", "sensor_msgs/Imu", "{header: {frame_id: map}}"),
        ("/obstacles", "visualization_msgs/MarkerArray", "{markers: [{header: {frame_id: velodyne}, type: 1,"
         " action: 0, scale: {x: 0.0, y: 1.0, z: 1.0}, pose: {orientation: {w: 1.0}}}]}"),
    ]
    pubs = [m.start("rostopic", "pub", "-1", topic, kind, body) for topic, kind, body in bad]
    press = m.start("rostopic", "pub", "-1", "/estop", "std_msgs/Bool", "data: true")
    for p in [*pubs, press]:
        p.wait(30)
    time.sleep(3.0)  # stopped, latched: the cmd stays zero
    m.run("rosservice", "call", "/forestnav/reset_estop")


def test_estop_zeroes_cmd_vel_within_a_period_and_bad_messages_are_counted_and_survived(roscore: Master) -> None:
    r = ros_run(roscore, SCENARIOS / "hil" / "line.yaml", during=_estop_and_bad_messages)
    _safe(r)
    e = r.node["estop"]
    assert e["presses"] >= 1 and e["moving_while_latched_ticks"] == 0, e
    # within a period, counted in ticks: the first tick begun after the press sent the zero /cmd_vel (ROS time
    # here is the simulator's, paced by the wall clock, so seconds would measure how loaded the machine is)
    assert e["latency_ticks"][0] == 1 and e["latency_s"][0] >= 0.0, e
    assert r.node["stops"].get("estop", 0) >= 1, r.node["stops"]
    rejected = r.node["rejected"]
    for key in ("gps/fix:no_fix", "gps/fix:bad_position", "imu/data:wrong_frame", "obstacles:zero_size"):
        assert rejected.get(key, 0) >= 1, rejected


def test_a_gnss_stream_that_stops_stops_the_machine_within_the_timeout(roscore: Master) -> None:
    r = ros_run(roscore, SCENARIOS / "hil" / "gnss_loss.yaml")
    _safe(r)
    stop = next(e for e in r.node["stop_events"] if e["stop"] == "stale_gnss")
    # stale at the stop, and still fresh at the tick before it: the first tick after the timeout stopped (in ticks,
    # not in the seconds a loaded machine takes between them)
    assert stop["gnss_age_s"] > GNSS_TIMEOUT_S, stop
    assert stop["gnss_age_s"] - stop["since_last_tick_s"] <= GNSS_TIMEOUT_S + 1e-3, stop


def test_a_missing_master_is_one_line_and_exit_2(tmp_path: Path) -> None:
    pytest.importorskip("rospy")
    import os
    import sys

    env = {**os.environ, "ROS_MASTER_URI": "http://127.0.0.1:9"}
    (tmp_path / "m.yaml").write_text("name: m\n")
    (tmp_path / "mi.yaml").write_text("name: mi\ndatum: {lat: 40.2, lon: -8.41}\nwaypoints: [[5, 0]]\n")
    p = subprocess.run([sys.executable, "-m", "forestnav.cli", "ros", "--machine", str(tmp_path / "m.yaml"),
                        "--mission", str(tmp_path / "mi.yaml")], env=env, capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and p.stderr.strip().splitlines() == [
        "forestnav: error: no ROS master at http://127.0.0.1:9: start roscore, or set ROS_MASTER_URI"]


def _until_diagnostics(m: Master, text: str, timeout_s: float = 60.0) -> None:
    """Until the node's /diagnostics say `text`: on its state, not on how long a loaded machine takes to get there."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:  # one message per call (they come every second of ROS time)
            if text in m.run("rostopic", "echo", "-n", "1", "/diagnostics", timeout=timeout_s).stdout:
                return
        except subprocess.TimeoutExpired:
            pass
        assert time.monotonic() < deadline, f"/diagnostics never said {text!r} within {timeout_s} s"


def _operate(m: Master) -> None:
    m.run("rosservice", "call", "/forestnav/start")
    time.sleep(8.0 / SPEED)
    diag = m.run("rostopic", "echo", "-n", "1", "/diagnostics")
    (m.home / "diagnostics.txt").write_text(diag.stdout)
    m.run("rosservice", "call", "/forestnav/pause")
    time.sleep(2.0)
    m.run("rostopic", "pub", "-1", "/forestnav/mission", "geometry_msgs/PoseArray",
          "{header: {frame_id: map}, poses: [{position: {x: 12.0, y: 2.0}}]}")  # fmt: skip
    m.run("rosservice", "call", "/forestnav/start")


def test_start_pause_and_a_new_mission_from_a_pose_array(roscore: Master) -> None:
    roscore.set_param("/use_sim_time", True)
    docs = roscore.home / "docs"
    sim = roscore.start("ros-sim", str(SCENARIOS / "hil" / "line.yaml"), "--speed", str(SPEED), "--out-dir", str(docs))
    assert sim.stdout is not None and sim.stdout.readline().startswith("{")
    node = roscore.start("ros", "--machine", str(docs / "machine.yaml"), "--mission", str(docs / "mission.yaml"),
                         "--exit-when-done", "--json")  # fmt: skip
    _until_diagnostics(roscore, 'message: "ready"')  # READY, waiting for ~start (a ~start before it is ignored)
    _operate(roscore)
    out, err = node.communicate(timeout=240)
    assert node.returncode == 0, err[-3000:]
    sim.terminate()
    sim.communicate(timeout=60)
    s = last_json(out)
    states = [t["state"] for t in s["transitions"]]
    assert states[:3] == ["waiting", "ready", "running"] and "paused" in states and states[-1] == "done", states
    assert s["goals_total"] == 1 and s["completed"] is True  # the new mission's one goal, from where it paused
    diag = (roscore.home / "diagnostics.txt").read_text()
    assert "forestnav: navigator" in diag and "age_s.gps/fix" in diag and "running" in diag


def _until_published(m: Master, topic: str, node: str, timeout_s: float = 60.0) -> None:
    import rosgraph

    master = rosgraph.Master("/pytest", master_uri=m.env["ROS_MASTER_URI"])
    deadline = time.monotonic() + timeout_s
    while not any(t == topic and node in nodes for t, nodes in master.getSystemState()[0]):
        assert time.monotonic() < deadline, f"{node} did not advertise {topic} within {timeout_s} s"
        time.sleep(0.1)


def test_sensors_heard_before_the_first_clock_do_not_hold_up_the_first_tick(roscore: Master) -> None:
    # As roslaunch starts them, the node may hear the sensors while ROS time is still 0 (no /clock yet): one such
    # stamp beside the simulator's epoch (1.78e9 s) once made the estimator predict across decades in the first tick
    roscore.set_param("/use_sim_time", True)
    line = str(SCENARIOS / "hil" / "line.yaml")
    node = roscore.start("ros", "--scenario", line, "--seed", "1", "--json")
    imu = roscore.start("rostopic", "pub", "-r", "50", "/imu/data", "sensor_msgs/Imu",
                        "{header: {frame_id: imu_link}, linear_acceleration: {z: 9.81}}", stdout=subprocess.DEVNULL)
    _until_published(roscore, "/cmd_vel", "/forestnav")  # the node is up, on ROS time 0
    time.sleep(2.0)  # long enough for the IMU to reach a node that had subscribed already
    imu.terminate()
    imu.wait(10)
    sim = roscore.start("ros-sim", line, "--seed", "1", "--speed", str(SPEED))
    assert sim.stdout is not None and sim.stdout.readline().startswith("{")
    time.sleep(6.0)
    node.terminate()  # SIGTERM: the summary is written
    out, err = node.communicate(timeout=60)
    sim.terminate()
    sim.communicate(timeout=60)
    s = last_json(out)
    states = [t["state"] for t in s["transitions"]]
    assert s["ticks"] >= 20 and "ready" in states, (s["ticks"], states, err[-2000:])
    assert not [k for k in s["rejected"] if k.endswith(":before_clock")], s["rejected"]  # subscribed after the clock
