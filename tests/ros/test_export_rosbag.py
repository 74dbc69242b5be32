"""`forestnav export --to ros1` read back by ROS's own `rosbag info`: the topics and counts of the record."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest
import yaml

from conftest import SCENARIOS
from forestnav.cli import main


@pytest.mark.skipif(shutil.which("rosbag") is None, reason="ROS 1's rosbag is not installed")
def test_rosbag_info_reads_an_exported_record(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    record, bag = tmp_path / "sq.mcap", tmp_path / "sq.bag"
    assert main(["run", str(SCENARIOS / "square.yaml"), "--record", str(record), "--json"]) == 0
    ticks = 0
    for line in capsys.readouterr().out.splitlines():
        if line.startswith("{"):
            import json

            ticks = round(json.loads(line)["sim_time_s"] * 20) + 1  # one tick per 50 ms, the first at 0
    assert main(["export", str(record), "--to", "ros1", str(bag)]) == 0
    info = subprocess.run(["rosbag", "info", "--yaml", "--key=topics", str(bag)], capture_output=True, text=True,
                          timeout=60, check=True)  # fmt: skip
    topics = {t["topic"]: (t["type"], t["messages"]) for t in yaml.safe_load(info.stdout)}
    assert topics["/gps/fix"][0] == "sensor_msgs/NavSatFix" and topics["/imu/data"][0] == "sensor_msgs/Imu"
    assert topics["/imu/mag"][0] == "sensor_msgs/MagneticField" and topics["/odom"][0] == "nav_msgs/Odometry"
    assert topics["/cmd_vel"] == ("geometry_msgs/Twist", ticks)
    assert topics["/forestnav/decision"][1] == topics["/forestnav/inputs"][1] == ticks
    assert topics["/gps/fix"][1] == ticks // 2  # 10 Hz fixes from t = 0.1 s
