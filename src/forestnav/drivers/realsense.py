"""Intel RealSense depth camera (D435 class) as a loop source, and replay of frames recorded as .npz.

`RealSenseSource` is a thin adapter over `pyrealsense2` (an optional extra, imported only when a camera
is opened): a pipeline streaming depth (z16) and colour (bgr8) at 848x480, the depth aligned to the colour
image with `rs.align`, delivered as `CameraFrame(t_s, ArrayDepth(depth_uint16, scale_m=depth_scale),
image_bgr)` stamped at arrival on the loop's clock. A reader thread waits on the pipeline so a slow camera
never holds up a tick; the loop gets only the newest frame (a detector has no use for a backlog), the
ones it missed counted in `superseded`. `RecordedFramesSource` replays frames saved by `save_frame`
through the same `camera_frame` path, which is what the tests run.

A frame file is an .npz with `depth` (H, W) uint16 in raw depth units, `color` (H, W, 3) uint8 BGR of the
same size (the depth aligned to it), `t_s` (the capture time) and optionally `depth_scale_m` (metres per
depth unit; the source's default when absent).
"""

from __future__ import annotations

import contextlib
import math
import threading
import zipfile
import zlib
from collections import Counter
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np

from forestnav.core.errors import DriverError, ForestnavError
from forestnav.core.types import CameraFrame, Measurement
from forestnav.drivers.streams import replay_stamp
from forestnav.runtime.sources import SourceCounters

WIDTH_PX = 848  # the D4xx depth sensor's native width at 30 fps
HEIGHT_PX = 480
FPS = 30
D435_DEPTH_SCALE_M = 0.001  # the D4xx factory depth unit


class FrameError(ForestnavError):
    """A frame that cannot become a CameraFrame; `reason` is the counter key."""

    def __init__(self, reason: str, problem: str) -> None:
        self.reason = reason
        super().__init__(problem)


def camera_frame(t_s: float, depth: Any, color: Any, depth_scale_m: float) -> CameraFrame:
    """The checked CameraFrame for one aligned depth/colour pair (the path shared by camera and replay)."""
    from forestnav.perception.camera import ArrayDepth  # lazy: perception pulls in the detectors

    d, c = np.asarray(depth), np.asarray(color)
    if d.ndim != 2 or d.dtype != np.uint16:
        raise FrameError("shape", f"depth: expected (H, W) uint16, got {d.shape} {d.dtype}")
    if c.ndim != 3 or c.shape[2] != 3 or c.dtype != np.uint8:
        raise FrameError("shape", f"color: expected (H, W, 3) uint8 BGR, got {c.shape} {c.dtype}")
    if c.shape[:2] != d.shape:
        raise FrameError("shape", f"color {c.shape[1]}x{c.shape[0]} is not the depth's {d.shape[1]}x{d.shape[0]}")
    if not (math.isfinite(depth_scale_m) and depth_scale_m > 0.0):
        raise FrameError("scale", f"depth_scale_m: expected a positive number, got {depth_scale_m!r}")
    if not math.isfinite(t_s):
        raise FrameError("time", f"t_s: expected a finite time, got {t_s!r}")
    return CameraFrame(t_s, ArrayDepth(d, scale_m=depth_scale_m), c)


def save_frame(path: str | Path, t_s: float, depth: Any, color: Any, depth_scale_m: float) -> None:
    """Write one frame in the format RecordedFramesSource replays."""
    np.savez_compressed(
        path, depth=np.asarray(depth), color=np.asarray(color), t_s=np.float64(t_s),
        depth_scale_m=np.float64(depth_scale_m),
    )  # fmt: skip


def load_frame(path: str | Path, default_scale_m: float = D435_DEPTH_SCALE_M) -> CameraFrame:
    """Read one frame file; FrameError (reason unreadable, missing_key, shape, scale, time) names the file."""
    name = str(path)
    try:
        with np.load(path, allow_pickle=False) as npz:
            missing = [k for k in ("depth", "color", "t_s") if k not in npz.files]
            if missing:
                raise FrameError("missing_key", f"{name}: no {', '.join(missing)} (has {', '.join(npz.files)})")
            depth, color, t = npz["depth"], npz["color"], npz["t_s"]
            scale = npz["depth_scale_m"] if "depth_scale_m" in npz.files else np.float64(default_scale_m)
    except FrameError:
        raise
    except (
        OSError,
        ValueError,
        EOFError,
        zipfile.BadZipFile,
        zlib.error,
    ) as err:  # not a zip, cut short, a pickled array
        raise FrameError("unreadable", f"{name}: cannot read: {err}") from None
    try:
        t_s, scale_m = float(t), float(scale)
    except (TypeError, ValueError):
        raise FrameError("shape", f"{name}: t_s and depth_scale_m must be scalars") from None
    try:
        return camera_frame(t_s, depth, color, scale_m)
    except FrameError as err:
        raise FrameError(err.reason, f"{name}: {err}") from None


class RecordedFramesSource:
    """Replays .npz frames (file-name order) as a loop source, paced by their `t_s` relative to the first.

    A frame is due `(t_s - t_first) / speed` after `start()` (or the first poll) and stamped with that due
    time; `speed=None` hands one frame to every poll, stamped with the poll's time. A file that cannot be
    read or has the wrong keys, shapes or dtypes is a counted rejection (`rejected`, `last_rejection`
    naming the file), and the replay goes on; so is a frame whose t_s goes back.
    """

    def __init__(
        self,
        frames: str | Path | Iterable[str | Path],
        clock: Callable[[], float],
        *,
        speed: float | None = 1.0,
        name: str = "camera",
        depth_scale_m: float = D435_DEPTH_SCALE_M,
    ) -> None:
        if speed is not None and not (speed > 0.0 and math.isfinite(speed)):
            raise ValueError(f"speed must be a finite number > 0 or None (as fast as polled), got {speed}")
        if isinstance(frames, str | Path):
            folder = Path(frames)
            if not folder.is_dir():
                raise DriverError(f"{folder}: not a folder of .npz frames")
            self._paths = sorted(folder.glob("*.npz"))
            self.url = str(folder)
        else:
            self._paths = [Path(p) for p in frames]
            self.url = str(self._paths[0].parent) if self._paths else ""
        self.name = name
        self.clock = clock
        self.speed = speed
        self.depth_scale_m = depth_scale_m
        self.accepted = 0
        self.rejected: Counter[str] = Counter()
        self.last_rejection = ""
        self.failed = False  # a replay that ends is not a device lost
        self.last_error = ""
        self._next_index = 0
        self._pending: CameraFrame | None = None
        self._t0_s: float | None = None
        self._t_first_s: float | None = None
        self._t_prev_s = -math.inf

    def start(self) -> None:
        self._t0_s = self.clock()

    @property
    def finished(self) -> bool:
        return self._pending is None and self._next_index >= len(self._paths)

    @property
    def connected(self) -> bool:
        return not self.finished

    def poll(self, now_s: float) -> list[Measurement]:
        if self._t0_s is None:
            self._t0_s = now_s
        out: list[Measurement] = []
        while True:
            frame = self._peek()
            if frame is None:
                break
            stamp = replay_stamp(now_s, self._t0_s, self._t_first_s, frame.t_s, self.speed, bool(out))
            if stamp is None:
                break
            self._pending = None
            self.accepted += 1
            out.append(CameraFrame(stamp, frame.depth, frame.image, frame.boxes))
        return out

    def _peek(self) -> CameraFrame | None:
        while self._pending is None and self._next_index < len(self._paths):
            path = self._paths[self._next_index]
            self._next_index += 1
            try:
                frame = load_frame(path, self.depth_scale_m)
            except FrameError as err:
                self.rejected[err.reason] += 1
                self.last_rejection = str(err)
                continue
            if frame.t_s < self._t_prev_s:
                self.rejected["time"] += 1
                self.last_rejection = f"{path}: t_s {frame.t_s} is before the previous frame's {self._t_prev_s}"
                continue
            self._t_prev_s = frame.t_s
            if self._t_first_s is None:
                self._t_first_s = frame.t_s
            self._pending = frame
        return self._pending

    def counters(self) -> SourceCounters:
        return SourceCounters(
            name=self.name, url=self.url, connected=self.connected, bytes_read=0, accepted=self.accepted,
            rejected=dict(self.rejected), reopens=0, errors=0, last_error=self.last_error,
        )  # fmt: skip

    def close(self) -> None:
        self._next_index = len(self._paths)
        self._pending = None


class RealSenseSource:
    """A RealSense camera as a loop source (see the module docstring); same shape as DeviceSource:
    `open()` (a missing camera or library is a DriverError now), `start()`, `poll(now_s)`, `close()`,
    `counters()`, `connected`, and `failed` once no frame has arrived for `lost_after_s`."""

    def __init__(
        self,
        clock: Callable[[], float],
        *,
        name: str = "camera",
        serial: str | None = None,
        width_px: int = WIDTH_PX,
        height_px: int = HEIGHT_PX,
        fps: int = FPS,
        timeout_s: float = 0.5,
        reopen_interval_s: float = 1.0,
        lost_after_s: float = 30.0,
    ) -> None:
        self.name = name
        self.url = f"realsense://{serial or 'first'}"
        self.clock = clock
        self.serial = serial
        self.size_px = (width_px, height_px)
        self.fps = fps
        self.timeout_s = timeout_s
        self.reopen_interval_s = reopen_interval_s
        self.lost_after_s = lost_after_s
        self.accepted = 0
        self.superseded = 0
        self.rejected: Counter[str] = Counter()
        self.reopens = 0
        self.errors = 0
        self._last_error = ""
        self._lock = threading.Lock()
        self._latest: CameraFrame | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._pipeline: Any = None
        self._align: Any = None
        self._scale_m = D435_DEPTH_SCALE_M
        self._started_s: float | None = None
        self._last_frame_s: float | None = None

    def open(self) -> None:
        try:
            import pyrealsense2 as rs
        except ImportError:
            raise DriverError(f"{self.url}: pyrealsense2 is not installed (pip install pyrealsense2)") from None
        pipeline, config = rs.pipeline(), rs.config()
        if self.serial:
            config.enable_device(self.serial)
        w, h = self.size_px
        config.enable_stream(rs.stream.depth, w, h, rs.format.z16, self.fps)
        config.enable_stream(rs.stream.color, w, h, rs.format.bgr8, self.fps)
        try:
            profile = pipeline.start(config)
            self._scale_m = float(profile.get_device().first_depth_sensor().get_depth_scale())
        except RuntimeError as err:  # librealsense reports a missing camera or an unsupported mode so
            raise DriverError(f"{self.url}: cannot start the camera: {err}") from None
        self._align = rs.align(rs.stream.color)
        self._pipeline = pipeline

    def start(self) -> None:
        if self._pipeline is None:
            self.open()
        self._started_s = self.clock()
        self._thread = threading.Thread(target=self._run, name=f"forestnav-{self.name}", daemon=True)
        self._thread.start()

    @property
    def connected(self) -> bool:
        return self._pipeline is not None

    def _silent_s(self) -> float:
        if self._started_s is None:
            return 0.0
        return self.clock() - (self._started_s if self._last_frame_s is None else self._last_frame_s)

    @property
    def failed(self) -> bool:
        return self._silent_s() >= self.lost_after_s

    @property
    def last_error(self) -> str:
        silent = self._silent_s()
        if silent >= self.lost_after_s:
            return f"{self.url}: no frame for {silent:.1f} s" + (f" ({self._last_error})" if self._last_error else "")
        return self._last_error

    def poll(self, now_s: float) -> list[Measurement]:
        with self._lock:
            frame, self._latest = self._latest, None
        return [frame] if frame is not None else []

    def _run(self) -> None:
        while not self._stop.is_set():
            if self._pipeline is None:
                if self._stop.wait(self.reopen_interval_s):
                    return
                try:
                    self.open()
                    self.reopens += 1
                except DriverError as err:
                    self._last_error = str(err)
                continue
            try:
                ok, frames = self._pipeline.try_wait_for_frames(round(self.timeout_s * 1000))
                if not ok:
                    continue
                now = self.clock()
                aligned = self._align.process(frames)
                depth, color = aligned.get_depth_frame(), aligned.get_color_frame()
                if not depth or not color:
                    self.rejected["incomplete"] += 1
                    continue
                # copies: librealsense reuses a frame's buffer once the frame is released
                d = np.array(depth.get_data(), dtype=np.uint16, copy=True)
                c = np.array(color.get_data(), dtype=np.uint8, copy=True)
            except RuntimeError as err:  # the camera went away (USB reset, cable)
                self.errors += 1
                self._last_error = f"{self.url}: {err}"
                self._drop()
                continue
            try:
                frame = camera_frame(now, d, c, self._scale_m)
            except FrameError as err:
                self.rejected[err.reason] += 1
                continue
            self.accepted += 1
            self._last_frame_s = now
            with self._lock:
                if self._latest is not None:
                    self.superseded += 1
                self._latest = frame

    def _drop(self) -> None:
        pipeline, self._pipeline = self._pipeline, None
        if pipeline is not None:
            with contextlib.suppress(RuntimeError):
                pipeline.stop()

    def counters(self) -> SourceCounters:
        return SourceCounters(
            name=self.name, url=self.url, connected=self.connected, bytes_read=0, accepted=self.accepted,
            rejected=dict(self.rejected), reopens=self.reopens, errors=self.errors, last_error=self.last_error,
        )  # fmt: skip

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
        self._drop()
