"""A public ROS 1 bag (robot_localization's test1.bag: a Husky's GPS and IMU, tests/data/bags/README.md) replays
without a crash: every fix is read, the ticks cover the bag at the control rate, and without a compass the
estimator never gets the absolute heading a valid state needs."""

from __future__ import annotations

import json
from pathlib import Path

from bagdata import Cli

BAG = Path(__file__).resolve().parents[1] / "data" / "bags" / "robot_localization_test1.bag"
MISSION = "name: husky_test1\ndatum: {lat: 42.375812, lon: -71.147395}\nwaypoints: [[20, 0]]\n"  # its first fix


def test_the_husky_bag_replays_every_fix_and_imu_sample(
    tmp_path: Path, setup_files: tuple[Path, Path], cli: Cli
) -> None:
    machine, _ = setup_files
    mission = tmp_path / "husky.yaml"
    mission.write_text(MISSION)
    code, lines, err = cli("replay", BAG, "--machine", machine, "--mission", mission, "--json")
    assert code == 0 and err == "", err
    r = json.loads(lines[-1])
    assert r["bag"] == "ros1" and r["topics"] == {"fix": "/fix", "imu": "/imu/data", "mag": None}
    assert (
        r["notes"][0] == "--fix-topic: /gps/fix is absent; using /fix, the bag's only sensor_msgs/msg/NavSatFix topic"
    )
    assert r["messages"] == {"/fix": 989, "/imu/data": 11865} and r["rejected"] == {}
    assert r["fixes_by_mode"] == {"dgps": 989}  # status 1 (SBAS) throughout
    assert r["start_stamp_s"] == 1432235497.988949  # the first IMU sample's stamp
    assert r["ticks"] == 7907 and r["duration_s"] == 395.3  # 395.3 s at 20 Hz, tick 0 included
    assert r["stops"] == {"no_state": 7907} and r["estimate_start_xy"] is None and r["error"] is None
