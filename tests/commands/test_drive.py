"""`forestnav drive` refuses bad input with one line and exit 2, before anything moves."""

from __future__ import annotations

import socket
import sys
from pathlib import Path

import pytest
import yaml

from forestnav.cli import main

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "runtime"))
from hil import SCENARIOS, HilRun, run_all

MISSION = """
name: m
datum: {lat: 40.2033, lon: -8.4103}
waypoints: [[10, 0]]
geofence: [[-5, -5], [20, -5], [20, 5], [-5, 5]]
"""


def run_cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str]:
    code = main(list(argv))
    return code, capsys.readouterr().err


def one_line(err: str, *fragments: str) -> None:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    for f in fragments:
        assert f in lines[0], (f, lines[0])


def closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def docs(tmp_path: Path) -> tuple[Path, Path]:
    port = closed_port()
    machine = tmp_path / "machine.yaml"
    machine.write_text(yaml.safe_dump({
        "name": "box",
        "devices": {"gnss": f"tcp://127.0.0.1:{port}", "obstacles": f"tcp://127.0.0.1:{port}",
                    "people": f"tcp://127.0.0.1:{port}", "port": "/dev/ttyFORESTNAV-NOPE"},
    }))  # fmt: skip
    mission = tmp_path / "mission.yaml"
    mission.write_text(MISSION)
    return machine, mission


def test_without_the_clear_area_confirmation_nothing_opens(
    capsys: pytest.CaptureFixture[str], docs: tuple[Path, Path]
) -> None:
    code, err = run_cli(capsys, "drive", "--machine", str(docs[0]), "--mission", str(docs[1]))
    assert code == 2
    one_line(err, "--yes-the-area-is-clear")


def test_a_missing_device_is_named(capsys: pytest.CaptureFixture[str], docs: tuple[Path, Path], tmp_path: Path) -> None:
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(4)
    url = f"tcp://127.0.0.1:{srv.getsockname()[1]}"
    try:
        code, err = run_cli(capsys, "drive", "--machine", str(docs[0]), "--mission", str(docs[1]), "--gnss", url,
                            "--obstacles", url, "--people", url, "--yes-the-area-is-clear")
    finally:
        srv.close()
    assert code == 2
    one_line(err, "/dev/ttyFORESTNAV-NOPE")


def test_a_refused_receiver_port_is_named(capsys: pytest.CaptureFixture[str], docs: tuple[Path, Path]) -> None:
    code, err = run_cli(capsys, "drive", "--machine", str(docs[0]), "--mission", str(docs[1]), "--dry-run")
    assert code == 2
    one_line(err, "cannot connect")


@pytest.mark.parametrize("url", ["foo://somewhere", "tcp://127.0.0.1", "serial:///dev/ttyS0?baud=fast"])
def test_a_wrong_url_is_named(capsys: pytest.CaptureFixture[str], docs: tuple[Path, Path], url: str) -> None:
    code, err = run_cli(capsys, "drive", "--machine", str(docs[0]), "--mission", str(docs[1]), "--gnss", url,
                        "--dry-run")
    assert code == 2
    one_line(err, url.split("?")[0])


def test_a_profile_error_names_the_file_and_key(capsys: pytest.CaptureFixture[str], docs: tuple[Path, Path]) -> None:
    text = docs[0].read_text() + "safety: {person_stop_radius: 5}\n"
    docs[0].write_text(text)
    code, err = run_cli(capsys, "drive", "--machine", str(docs[0]), "--mission", str(docs[1]), "--dry-run")
    assert code == 2
    one_line(err, str(docs[0]), "safety.person_stop_radius", "did you mean 'person_stop_radius_m'")


def test_a_mission_outside_its_geofence_is_refused(capsys: pytest.CaptureFixture[str], docs: tuple[Path, Path]) -> None:
    docs[1].write_text(MISSION.replace("[[10, 0]]", "[[10, 0], [30, 0]]"))
    code, err = run_cli(capsys, "drive", "--machine", str(docs[0]), "--mission", str(docs[1]), "--dry-run")
    assert code == 2
    one_line(err, str(docs[1]), "waypoints[1]", "outside the geofence")


def test_a_mission_without_a_datum_is_refused_on_the_machine(
    capsys: pytest.CaptureFixture[str], docs: tuple[Path, Path]
) -> None:
    docs[1].write_text("name: m\nwaypoints: [[10, 0]]\n")
    code, err = run_cli(capsys, "drive", "--machine", str(docs[0]), "--mission", str(docs[1]), "--dry-run")
    assert code == 2
    one_line(err, "datum")


def test_no_obstacle_source_is_refused(capsys: pytest.CaptureFixture[str], docs: tuple[Path, Path]) -> None:
    doc = yaml.safe_load(docs[0].read_text())
    del doc["devices"]["obstacles"]
    docs[0].write_text(yaml.safe_dump(doc))
    code, err = run_cli(capsys, "drive", "--machine", str(docs[0]), "--mission", str(docs[1]), "--dry-run")
    assert code == 2
    one_line(err, "devices.obstacles")


def test_no_rtk_fix_within_the_timeout_exits_2_with_nothing_moved(tmp_path: Path) -> None:
    r = HilRun(
        "rtk_float", SCENARIOS / "robustness" / "square_rtk_float.yaml", tmp_path,
        profile_patch={"startup": {"wait_timeout_s": 3.0}},
    )  # fmt: skip
    run_all([r], timeout_s=60.0)
    assert r.drive_code == 2
    lines = r.drive_err.strip().splitlines()
    assert lines[-1].startswith("forestnav: error: not ready within 3 s: GNSS fix is rtk_float"), lines
    assert "nothing moved" in lines[-1]
    assert r.sim_summary["distance_m"] < 0.01 and r.sim_summary["mcu_frames"] > 0


@pytest.mark.parametrize(("flag", "url", "fragment"), [
    ("--lidar", "udp://0.0.0.0:velodyne", "the port must be a number"),
    ("--lidar", "udp://0.0.0.0:70000", "0..65535"),
    ("--lidar", "ftp://example/scan", "expected udp://HOST:PORT or a .pcap file"),
    ("--camera", "rs://front", "expected realsense://[SERIAL]"),
])  # fmt: skip
def test_a_mistyped_lidar_or_camera_url_is_refused_before_any_device_opens(
    capsys: pytest.CaptureFixture[str], docs: tuple[Path, Path], flag: str, url: str, fragment: str
) -> None:
    doc = yaml.safe_load(docs[0].read_text())
    del doc["devices"]["obstacles"], doc["devices"]["people"]
    doc["devices"]["lidar" if flag == "--camera" else "camera"] = "realsense://" if flag == "--lidar" else "udp://:2368"
    docs[0].write_text(yaml.safe_dump(doc))
    code, err = run_cli(capsys, "drive", "--machine", str(docs[0]), "--mission", str(docs[1]), flag, url, "--dry-run")
    assert code == 2
    one_line(err, flag.lstrip("-").join(("devices.", "")), url, fragment)  # not the receiver's closed port
