"""`forestnav export`: a record as a ROS 1 and a ROS 2 bag, read back with rosbags, and replayed tick for tick."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from bagdata import Cli
from rosbags.highlevel import AnyReader

from forestnav.bags import contract as C
from forestnav.bags.export import EPOCH_NS
from forestnav.core.types import FixMode, GnssFix, Imu, MagField
from forestnav.record import sink as S
from forestnav.record.reader import read_record
from forestnav.record.replay import load_run
from forestnav.ros.convert import RTK_FIXED_SIGMA_M


@pytest.fixture(scope="module")
def recorded(square_record: Path) -> dict[str, Any]:
    """What the record holds, counted from its inputs and ticks (the oracle of the bags' counts and values)."""
    run = load_run(square_record)
    rec = read_record(square_record)
    ms = [m for _, tick in run.inputs for m in tick]
    return {
        "ticks": len(run.inputs),
        "fixes": [m for m in ms if isinstance(m, GnssFix)],
        "imu": [m for m in ms if isinstance(m, Imu)],
        "mag": [m for m in ms if isinstance(m, MagField)],
        "cmd_v": rec.ticks["cmd_v_mps"],
        "cmd_w": rec.ticks["cmd_w_radps"],
        "est_x": rec.ticks["est_x_m"],
        "true_pose": S.T_TRUE_POSE in rec.counts,
    }


@pytest.fixture(scope="module")
def bags(square_record: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    from forestnav.cli import main

    out = tmp_path_factory.mktemp("bags_export")
    assert main(["export", str(square_record), "--to", "ros1", str(out / "square")]) == 0  # ".bag" is added
    assert main(["export", str(square_record), "--to", "ros2", str(out / "square_ros2")]) == 0
    return {"ros1": out / "square.bag", "ros2": out / "square_ros2"}


def read_back(path: Path) -> tuple[dict[str, tuple[str, int]], dict[str, list[tuple[int, Any]]]]:
    keep = {"/gps/fix", "/imu/mag", "/cmd_vel", "/odom", C.SETUP_TOPIC}
    with AnyReader([path]) as r:
        topics = {c.topic: (c.msgtype, c.msgcount) for c in r.connections}
        msgs: dict[str, list[tuple[int, Any]]] = {t: [] for t in keep}
        for conn, t_ns, raw in r.messages(connections=[c for c in r.connections if c.topic in keep]):
            msgs[conn.topic].append((t_ns, r.deserialize(raw, conn.msgtype)))
    return topics, msgs


@pytest.mark.parametrize("fmt", ["ros1", "ros2"])
def test_the_bag_holds_every_fix_imu_sample_and_tick_of_the_record(
    fmt: str, bags: dict[str, Path], recorded: dict[str, Any]
) -> None:
    topics, msgs = read_back(bags[fmt])
    n = recorded["ticks"]
    assert n == 1279 and len(recorded["fixes"]) == 639 and len(recorded["imu"]) == 6390
    assert len(recorded["mag"]) == 1278 and recorded["true_pose"]
    assert topics == {
        "/gps/fix": ("sensor_msgs/msg/NavSatFix", len(recorded["fixes"])),
        "/imu/data": ("sensor_msgs/msg/Imu", len(recorded["imu"])),
        "/imu/mag": ("sensor_msgs/msg/MagneticField", len(recorded["mag"])),
        "/odom": ("nav_msgs/msg/Odometry", n),
        "/cmd_vel": ("geometry_msgs/msg/Twist", n),
        "/truth/pose": ("geometry_msgs/msg/PoseStamped", n),
        C.SETUP_TOPIC: ("std_msgs/msg/String", 1),
        C.INPUTS_TOPIC: ("std_msgs/msg/String", n),
        C.DECISION_TOPIC: ("std_msgs/msg/String", n),
    }
    # a NavSatFix is the record's fix: position, status from the mode, diagonal covariance from h_sigma_m
    fix = recorded["fixes"][0]
    _, nav = msgs["/gps/fix"][0]
    assert fix.mode is FixMode.RTK_FIXED and fix.h_sigma_m <= RTK_FIXED_SIGMA_M
    assert (nav.latitude, nav.longitude, nav.altitude) == (fix.lat_deg, fix.lon_deg, fix.alt_m)
    assert (nav.status.status, nav.position_covariance_type, nav.header.frame_id) == (2, 2, "gnss_antenna")
    var = fix.h_sigma_m**2
    assert nav.position_covariance.tolist() == [var, 0.0, 0.0, 0.0, var, 0.0, 0.0, 0.0, 4.0 * var]
    assert nav.header.stamp.sec * 10**9 + nav.header.stamp.nanosec == EPOCH_NS + round(fix.t_s * 1e9)
    lats = [m.latitude for _, m in msgs["/gps/fix"]]
    assert lats == [f.lat_deg for f in recorded["fixes"]]
    # the magnetometer in tesla, the commands and the estimate as the record holds them
    _, mag = msgs["/imu/mag"][10]
    assert [mag.magnetic_field.x, mag.magnetic_field.y, mag.magnetic_field.z] == pytest.approx(
        [v * 1e-6 for v in recorded["mag"][10].field_ut], rel=1e-15
    )
    v = np.array([m.linear.x for _, m in msgs["/cmd_vel"]])
    w = np.array([m.angular.z for _, m in msgs["/cmd_vel"]])
    assert np.array_equal(v, recorded["cmd_v"]) and np.array_equal(w, recorded["cmd_w"])
    assert v.max() > 0.5  # the square was driven, not a record of a machine standing still
    odom = [m for _, m in msgs["/odom"]]
    assert np.array_equal([m.pose.pose.position.x for m in odom], recorded["est_x"])
    assert (odom[0].header.frame_id, odom[0].child_frame_id) == ("odom", "base_link")
    setup = json.loads(msgs[C.SETUP_TOPIC][0][1].data)
    assert set(setup) == {"format", "profile", "mission", "start_xy"} and setup["start_xy"] == "[0.0, 0.0]"


@pytest.mark.parametrize("fmt", ["ros1", "ros2"])
def test_the_exported_bag_replays_every_tick_with_the_records_decisions(
    fmt: str, bags: dict[str, Path], recorded: dict[str, Any], cli: Cli
) -> None:
    code, lines, err = cli("replay", bags[fmt], "--json")
    assert code == 0 and err == "", err
    r = json.loads(lines[-1])
    assert r["compared"] == r["ticks"] == recorded["ticks"] and r["differing"] == 0
    assert r["first_difference"] is None and r["error"] is None and r["mission"] == "square"
    assert lines[-2] == "  no tick's decision differs from the record"


def test_a_ros2_bags_mcap_file_replays_by_itself(bags: dict[str, Path], recorded: dict[str, Any], cli: Cli) -> None:
    mcap = bags["ros2"] / "square_ros2.mcap"
    code, lines, err = cli("replay", mcap, "--json")
    assert code == 0, err
    r = json.loads(lines[-1])
    assert (r["compared"], r["differing"]) == (recorded["ticks"], 0)


def test_json_lists_the_topics_and_counts_and_an_existing_bag_is_never_overwritten(
    square_record: Path, tmp_path: Path, cli: Cli
) -> None:
    out = tmp_path / "again.bag"
    code, lines, err = cli("export", square_record, "--to", "ros1", out, "--json")
    assert code == 0, err
    r = json.loads(lines[-1])
    assert (r["format"], r["storage"], r["ticks"], r["out"]) == ("ros1", "ros1", 1279, str(out))
    assert r["topics"]["/gps/fix"] == {"type": "sensor_msgs/msg/NavSatFix", "count": 639}
    assert (
        r["messages"] == sum(t["count"] for t in r["topics"].values()) == 1 + 639 + 6390 + 1278 + 5 * 1279
    )  # + inputs, decision, odom, cmd_vel, truth a tick
    size = out.stat().st_size
    code, lines, err = cli("export", square_record, "--to", "ros1", out)
    assert code == 2 and lines == [] and err.count("\n") == 1
    assert "again.bag: exists; not overwriting it" in err and out.stat().st_size == size


def test_machine_replaces_the_recorded_profile_of_a_record_and_of_its_bag(
    square_record: Path, bags: dict[str, Path], tmp_path: Path, cli: Cli
) -> None:
    machine = tmp_path / "stanley.yaml"
    machine.write_text("name: other\ncontroller: stanley\n")
    for path in (square_record, bags["ros1"]):
        code, lines, err = cli("replay", path, "--machine", machine, "--json")
        assert code == 0, err
        r = json.loads(lines[-1])
        assert (r["controller"], r["profile"], r["compared"]) == ("stanley", "machine", 1279)
        assert r["differing"] > 100 and r["first_difference"]["fields"].keys() >= {"w_radps"}
