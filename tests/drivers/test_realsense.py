"""The RealSense path on recorded frames: .npz files through `camera_frame` into CameraFrames.

pyrealsense2 is an optional extra that is not installed here, so the live camera is only checked for
the clear error it gives without the library; the replay and the frame checks are what the camera's
reader thread runs too.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from forestnav.core.errors import DriverError
from forestnav.core.types import CameraFrame
from forestnav.drivers.realsense import (
    HEIGHT_PX,
    WIDTH_PX,
    FrameError,
    RealSenseSource,
    RecordedFramesSource,
    camera_frame,
    load_frame,
    save_frame,
)


class FakeClock:
    def __init__(self, t_s: float = 0.0) -> None:
        self.t_s = t_s

    def __call__(self) -> float:
        return self.t_s


def scene(k: int) -> tuple[np.ndarray, np.ndarray]:
    """A wall at 2.5 m with a person-sized block at 1.2 m (columns 400..479), a hole of no return, and a
    colour image whose blue channel carries the frame number."""
    depth = np.full((HEIGHT_PX, WIDTH_PX), 2500, dtype=np.uint16)  # millimetres
    depth[100:400, 400:480] = 1200
    depth[0:20, 0:20] = 0
    color = np.zeros((HEIGHT_PX, WIDTH_PX, 3), dtype=np.uint8)
    color[..., 0] = k
    color[100:400, 400:480, 2] = 200
    return depth, color


def write_frames(folder: Path, times_s: list[float]) -> list[Path]:
    paths = []
    for k, t in enumerate(times_s):
        depth, color = scene(k)
        path = folder / f"frame_{k:04d}.npz"
        save_frame(path, t, depth, color, 0.001)
        paths.append(path)
    return paths


def test_recorded_frames_replay_as_camera_frames_in_metres_paced_by_their_times(tmp_path: Path) -> None:
    write_frames(tmp_path, [10.0, 10.033, 10.066])
    clock = FakeClock(50.0)
    src = RecordedFramesSource(tmp_path, clock, speed=1.0)
    src.start()
    first = src.poll(50.0)
    assert len(first) == 1
    frame = first[0]
    assert isinstance(frame, CameraFrame) and frame.t_s == 50.0 and frame.boxes is None
    assert frame.depth.shape == (HEIGHT_PX, WIDTH_PX)
    person = frame.depth.crop(400, 100, 480, 400)
    assert person.shape == (300, 80) and person.dtype == np.float32
    assert np.allclose(person, 1.2)
    assert np.allclose(frame.depth.crop(600, 100, 700, 200), 2.5)
    assert np.all(frame.depth.crop(0, 0, 20, 20) == 0.0)  # no return stays 0
    assert frame.image.shape == (HEIGHT_PX, WIDTH_PX, 3) and int(frame.image[0, 0, 0]) == 0
    assert src.poll(50.02) == []
    rest = src.poll(50.1)
    assert [f.t_s for f in rest] == pytest.approx([50.033, 50.066], abs=1e-9)
    assert [int(f.image[0, 0, 0]) for f in rest] == [1, 2]
    assert src.finished and src.counters().accepted == 3 and src.counters().rejected == {}


def test_recorded_frames_as_fast_as_polled_give_one_frame_a_poll(tmp_path: Path) -> None:
    paths = write_frames(tmp_path, [0.0, 5.0, 9.0])
    src = RecordedFramesSource(paths, FakeClock(), speed=None)
    got = [src.poll(t) for t in (1.0, 1.1, 1.2, 1.3)]
    assert [len(g) for g in got] == [1, 1, 1, 0]
    assert [g[0].t_s for g in got[:3]] == [1.0, 1.1, 1.2]


def test_bad_frame_files_are_counted_and_the_replay_goes_on(tmp_path: Path) -> None:
    write_frames(tmp_path, [1.0])
    depth, color = scene(0)
    np.savez(tmp_path / "frame_0001.npz", depth=depth[..., None], color=color, t_s=1.1)  # (H, W, 1)
    np.savez(tmp_path / "frame_0002.npz", depth=depth, color=color[:, :640], t_s=1.2)  # colour not aligned
    np.savez(tmp_path / "frame_0003.npz", depth=depth.astype(np.float32), color=color, t_s=1.3)
    np.savez(tmp_path / "frame_0004.npz", depth=depth, t_s=1.4)  # no colour
    (tmp_path / "frame_0005.npz").write_bytes(b"not a zip file at all")
    good = (tmp_path / "frame_0000.npz").read_bytes()
    (tmp_path / "frame_0006.npz").write_bytes(good[: len(good) // 2])  # cut short
    save_frame(tmp_path / "frame_0007.npz", 0.5, depth, color, 0.001)  # earlier than the frame before
    save_frame(tmp_path / "frame_0008.npz", 2.0, depth, color, 0.001)
    src = RecordedFramesSource(tmp_path, FakeClock(), speed=None)
    frames = [f for _ in range(10) for f in src.poll(0.0)]
    assert len(frames) == 2
    assert src.rejected == {"shape": 3, "missing_key": 1, "unreadable": 2, "time": 1}
    assert src.counters().accepted == 2
    assert src.last_rejection == f"{tmp_path / 'frame_0007.npz'}: t_s 0.5 is before the previous frame's 1.0"


def test_frame_checks_name_the_file_and_what_is_wrong(tmp_path: Path) -> None:
    depth, color = scene(0)
    np.savez(tmp_path / "a.npz", depth=depth, color=color[:, :640], t_s=1.0)
    with pytest.raises(FrameError, match=r"a\.npz: color 640x480 is not the depth's 848x480"):
        load_frame(tmp_path / "a.npz")
    np.savez(tmp_path / "b.npz", depth=depth, t_s=1.0)
    with pytest.raises(FrameError, match=r"b\.npz: no color \(has depth, t_s\)"):
        load_frame(tmp_path / "b.npz")
    with pytest.raises(FrameError, match=r"depth: expected \(H, W\) uint16, got \(480, 848\) float32"):
        camera_frame(0.0, depth.astype(np.float32), color, 0.001)
    np.savez(tmp_path / "c.npz", depth=depth, color=color, t_s=2.0)  # no depth_scale_m: the source's default
    assert np.allclose(load_frame(tmp_path / "c.npz", default_scale_m=0.0001).depth.crop(0, 100, 10, 110), 0.25)


def test_a_missing_frames_folder_is_a_driver_error(tmp_path: Path) -> None:
    with pytest.raises(DriverError, match=r"nowhere: not a folder of \.npz frames"):
        RecordedFramesSource(tmp_path / "nowhere", FakeClock())


@pytest.mark.skipif(importlib.util.find_spec("pyrealsense2") is not None, reason="pyrealsense2 is installed")
def test_the_live_camera_without_pyrealsense2_is_a_clear_driver_error() -> None:
    src = RealSenseSource(FakeClock(), serial="123456")
    with pytest.raises(DriverError, match=r"realsense://123456: pyrealsense2 is not installed"):
        src.open()
    assert not src.connected and not src.failed
