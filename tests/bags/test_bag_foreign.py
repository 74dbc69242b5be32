"""`forestnav replay` of a foreign bag (NavSatFix, Imu, MagneticField only): ticks at the control rate, the estimate
follows the drive, and the messages it cannot use are counted by reason."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from bagdata import Cli, Msg, straight_drive, write_bag

from forestnav.geo.frames import LocalFrame

DATUM = (40.2033, -8.4103)


def odd_fixes() -> list[Msg]:
    """A NaN fix, a no-fix and a fix from another antenna (50 m off) among the drive's fixes."""
    frame = LocalFrame(*DATUM)
    return [
        Msg("/gps/fix", "fix", 5.05, math.nan, math.nan, frame="gps"),
        Msg("/gps/fix", "fix", 6.05, *frame.to_wgs84(3.0, 0.0), status=-1, frame="gps"),
        Msg("/gps/fix", "fix", 7.05, *frame.to_wgs84(50.0, 0.0), frame="other_antenna"),
    ]


def replay_json(cli: Cli, bag: Path, *extra: str | Path) -> tuple[dict[str, object], list[str]]:
    code, lines, err = cli("replay", bag, "--json", *extra)
    assert code == 0 and err == "", err
    return json.loads(lines[-1]), lines[:-1]


@pytest.mark.parametrize("fmt", ["ros1", "ros2"])
def test_a_straight_drive_east_replays_at_the_control_rate_and_the_estimate_moves_ten_metres(
    fmt: str, tmp_path: Path, setup_files: tuple[Path, Path], cli: Cli
) -> None:
    bag = write_bag(fmt, tmp_path / ("drive.bag" if fmt == "ros1" else "drive"), straight_drive() + odd_fixes())
    machine, mission = setup_files
    r, text = replay_json(cli, bag, "--machine", machine, "--mission", mission)
    assert (r["bag"], r["decisions"], r["control_rate_hz"], r["profile"], r["mission"]) == (
        fmt,
        None,
        20.0,
        "test_machine",
        "east_line",
    )
    # 0 .. 19.99 s of messages: ticks at 0, 0.05, ..., 20.0 s
    assert r["ticks"] == 401 and r["duration_s"] == pytest.approx(20.0) and r["start_stamp_s"] == 1_700_000_000.0
    assert r["messages"] == {"/gps/fix": 200, "/imu/data": 2000, "/imu/mag": 1000}
    assert r["rejected"] == {"fix_bad_position": 1, "fix_no_fix": 1, "fix_other_frame": 1}
    assert r["fixes_by_mode"] == {"rtk_fixed": 200} and r["receive_time_stamps"] == 0
    assert r["topics"] == {"fix": "/gps/fix", "imu": "/imu/data", "mag": "/imu/mag"}
    assert r["estimate_start_xy"] == pytest.approx([0.0, 0.0], abs=0.05)
    assert 9.7 < r["moved_east_m"] < 10.2 and abs(r["moved_north_m"]) < 0.1  # the last fix: 9.95 m at 19.9 s
    # no LiDAR or camera in the bag: the safety gate holds the machine, as it would on the machine
    assert r["stops"] == {"stale_obstacles": 401} and r["actions"] == {"stop": 401} and r["error"] is None
    assert text[0].startswith(f"replay {bag} ({fmt} bag, no forestnav topics): profile test_machine")
    assert (
        "  rejected: fix_bad_position 1, fix_no_fix 1, fix_other_frame 1; stamped 0 (binned by receive time): 0" in text
    )


def test_with_the_area_taken_as_clear_the_navigator_drives_and_a_10_hz_profile_ticks_half_as_often(
    tmp_path: Path, setup_files: tuple[Path, Path], cli: Cli
) -> None:
    bag = write_bag("ros1", tmp_path / "drive.bag", straight_drive())
    machine, mission = setup_files
    r, _ = replay_json(cli, bag, "--machine", machine, "--mission", mission, "--assume-clear")
    assert r["actions"] == {"go": 401} and r["stops"] == {} and r["phase"] == "track"
    slow = tmp_path / "slow.yaml"
    slow.write_text(machine.read_text().replace("control_rate_hz: 20", "control_rate_hz: 10"))
    r, _ = replay_json(cli, bag, "--machine", slow, "--mission", mission)
    assert (r["ticks"], r["control_rate_hz"]) == (201, 10.0) and 9.7 < r["moved_east_m"] < 10.2


def test_an_absent_default_topic_takes_the_only_one_of_its_type_and_says_so(
    tmp_path: Path, setup_files: tuple[Path, Path], cli: Cli
) -> None:
    msgs = [m for m in straight_drive(fix_topic="/ublox/fix") if m.kind != "mag"]
    bag = write_bag("ros2", tmp_path / "ublox", msgs)
    machine, mission = setup_files
    r, text = replay_json(cli, bag, "--machine", machine, "--mission", mission)
    assert r["topics"] == {"fix": "/ublox/fix", "imu": "/imu/data", "mag": None}
    assert r["notes"][:2] == [
        "--fix-topic: /gps/fix is absent; using /ublox/fix, the bag's only sensor_msgs/msg/NavSatFix topic",
        "no sensor_msgs/msg/MagneticField topic: the replay has no mag input",
    ]
    # no compass: no absolute heading, so no valid estimate and the gate stops for want of a state
    assert r["estimate_start_xy"] is None and r["moved_m"] is None and r["stops"] == {"no_state": 401}
    assert "  the estimate never became valid" in text


def test_messages_stamped_zero_are_binned_by_their_receive_time(
    tmp_path: Path, setup_files: tuple[Path, Path], cli: Cli
) -> None:
    msgs = straight_drive()
    for m in msgs:
        m.stamped = m.kind != "imu"  # an IMU driver that never stamps
    bag = write_bag("ros1", tmp_path / "unstamped.bag", msgs, latency_s=0.004)
    machine, mission = setup_files
    r, _ = replay_json(cli, bag, "--machine", machine, "--mission", mission, "--imu-topic", "/imu/data")
    assert r["receive_time_stamps"] == 2000 and r["messages"]["/imu/data"] == 2000 and r["rejected"] == {}
    assert r["ticks"] == 401 and 9.7 < r["moved_east_m"] < 10.2
