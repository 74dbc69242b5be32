"""`drive`'s LiDAR and camera sources: URLs to sources, and real VLP-16 packets through the perception stage."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

from forestnav.assembly import build_perception
from forestnav.config.profile import Devices, MachineProfile
from forestnav.core.errors import DriverError
from forestnav.core.types import ObstacleBoxes, PersonDetections, PointCloud
from forestnav.drivers.realsense import save_frame
from forestnav.runtime.drive import StartupError, check_devices, open_camera, open_lidar

ROOT = Path(__file__).resolve().parents[2]
EINRIDE = ROOT / "tests" / "data" / "velodyne" / "vlp16_einride_240.bin"  # 240 real VLP-16 payloads (README there)


def raw_ip_pcap(path: Path, payloads: list[bytes]) -> Path:
    """A classic pcap (link type 101, raw IPv4) of UDP datagrams to 2368, stamped with the packets' own clock."""
    out = bytearray(struct.pack("<IHHiIII", 0xA1B2C3D4, 2, 4, 0, 0, 65535, 101))
    for p in payloads:
        us = struct.unpack_from("<I", p, 1200)[0]
        udp = struct.pack(">HHHH", 2368, 2368, 8 + len(p), 0) + p
        ip = struct.pack(">BBHHHBBH4s4s", 0x45, 0, 20 + len(udp), 0, 0x4000, 64, 17, 0, bytes(4), bytes(4)) + udp
        out += struct.pack("<IIII", 1_700_000_000 + us // 1_000_000, us % 1_000_000, len(ip), len(ip)) + ip
    path.write_bytes(bytes(out))
    return path


def test_a_real_vlp16_capture_replayed_by_drive_becomes_clouds_and_boxes(tmp_path: Path) -> None:
    raw = EINRIDE.read_bytes()
    pcap = raw_ip_pcap(tmp_path / "real.pcap", [raw[i : i + 1206] for i in range(0, len(raw), 1206)])
    now = [0.0]
    src = open_lidar(str(pcap), lambda: now[0], Devices())
    src.start()
    clouds: list[PointCloud] = []
    for _ in range(100):  # 0.05 s a poll: the capture's 0.32 s at its own pace
        now[0] += 0.05
        clouds += [m for m in src.poll(now[0]) if isinstance(m, PointCloud)]
    # 240 packets are three turns begun and ended part-way: two whole turns, the cut ones counted
    assert len(clouds) == 2 and src.counters().rejected == {"partial_scan": 2}
    assert all(15_000 <= c.xyz_m.shape[0] <= 15_700 for c in clouds)
    stage = build_perception(MachineProfile())
    boxes = []
    for c in clouds:
        boxes += [m for m in stage.process(c.t_s, [c], None) if isinstance(m, ObstacleBoxes)]
    lidar = stage.summary()["lidar"]
    assert lidar["scans"] == 2 and sum(lidar["rejected"].values()) == 0
    assert lidar["ground_points"] > 0.15 * lidar["points_in"]  # 19 % measured: the rest beyond 30 m or standing
    assert len(boxes) == 2 and len(boxes[1].boxes) >= 5  # tall clusters at once, the rest once seen twice
    assert all(0.3 <= h <= 3.0 for b in boxes for h in b.heights_m)


def test_lidar_and_camera_urls_give_their_sources_or_one_clear_error(tmp_path: Path) -> None:
    udp = open_lidar("udp://127.0.0.1:0", lambda: 0.0, Devices())
    try:
        assert udp.port is not None and udp.port > 0
    finally:
        udp.close()
    with pytest.raises(StartupError, match=r"expected udp://HOST:PORT or a \.pcap file"):
        open_lidar("ftp://example/scan", lambda: 0.0, Devices())
    with pytest.raises(StartupError, match="the port must be a number"):
        open_lidar("udp://0.0.0.0:velodyne", lambda: 0.0, Devices())
    with pytest.raises(StartupError, match="expected realsense://"):
        open_camera(str(tmp_path / "nothing"), lambda: 0.0, Devices())
    try:
        import pyrealsense2  # noqa: F401
    except ImportError:
        with pytest.raises(DriverError, match="pyrealsense2"):
            open_camera("realsense://", lambda: 0.0, Devices())


def test_recorded_depth_frames_replayed_by_drive_give_people_from_the_hog_detector(tmp_path: Path) -> None:
    pytest.importorskip("cv2")
    frames = tmp_path / "frames"
    frames.mkdir()
    depth = np.full((480, 848), 4000, np.uint16)  # a wall 4 m away
    black = np.zeros((480, 848, 3), np.uint8)
    for k in range(3):
        save_frame(frames / f"{k:03d}.npz", 0.1 * k, depth, black, 0.001)
    save_frame(frames / "003.npz", 0.3, depth[:, :400], black, 0.001)  # a depth image of the wrong size
    now = [0.0]
    src = open_camera(str(frames), lambda: now[0], Devices())
    stage = build_perception(MachineProfile())
    out = []
    for _ in range(10):
        now[0] += 0.1
        out += stage.process(now[0], src.poll(now[0]), None)
    people = [m for m in out if isinstance(m, PersonDetections)]
    camera = stage.summary()["camera"]
    assert len(people) == 3 and all(p.people == () for p in people)  # nobody in a black image: said each frame
    # the cut frame is refused where it is read, or counted by the pipeline: never a crash of the loop
    assert src.counters().rejected.get("shape", 0) + camera["rejected"].get("depth_size", 0) == 1


def test_a_lidar_or_a_camera_stands_in_for_the_obstacle_and_people_streams() -> None:
    base = MachineProfile()
    ok = Devices(gnss="tcp://127.0.0.1:1", lidar="udp://0.0.0.0:2368", camera="realsense://")
    check_devices(MachineProfile(devices=ok), dry_run=True)
    with pytest.raises(StartupError, match=r"devices\.people or devices\.camera"):
        check_devices(MachineProfile(devices=Devices(gnss="tcp://127.0.0.1:1", lidar="udp://0.0.0.0:2368")), True)
    assert base.devices.lidar is None and base.devices.camera is None
