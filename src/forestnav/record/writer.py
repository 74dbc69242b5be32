"""MCAP run recorder, fed from the loop that runs the navigator.

Call `setup` and `mission` once, `measurements` with every input handed to a tick, `tick` after
each control tick, and `close` in a `finally`: it writes the summary and the MCAP footer so
that a failed or interrupted run still leaves a valid file. `setup` and `measurements` are what
`forestnav replay` rebuilds and re-runs the navigator from.

The control loop only turns its values into rows of plain numbers here; encoding, compression
and disk writes happen in a writer process (sink.py) by default, so recording costs the loop
a few microseconds a tick and a slow disk never delays a tick. `background=False` writes in
this process instead (same bytes, more time in the loop).

Timestamps are the run's own clock (sim time from 0 in the simulator), in nanoseconds: the
same run gives the same file.
"""

from __future__ import annotations

import contextlib
import json
import math
import subprocess
import sys
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from queue import SimpleQueue
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt
import yaml

from forestnav.config.documents import dump_yaml
from forestnav.config.mission import MissionPlan, mission_to_dict
from forestnav.config.mounts import SensorMount
from forestnav.config.profile import MachineProfile, profile_to_dict
from forestnav.core.errors import ForestnavError
from forestnav.core.types import (
    CameraFrame,
    EStop,
    Imu,
    MagField,
    Measurement,
    ObstacleBoxes,
    PointCloud,
    Pose2D,
    Reference,
    Segment,
)
from forestnav.navigator import Tick
from forestnav.perception.stage import sensor_pose_2d
from forestnav.record import sink as S
from forestnav.record.inputs import ENCODERS, UNSUPPORTED

GRID_PERIOD_S = S.GRID_PERIOD_S
BATCH_ROWS = 100  # rows handed to the writer at once (about 1 s of a simulated run)
WRITER_TIMEOUT_S = 60.0  # how long close() waits for the writer process to finish the file
SETUP_FORMAT = "1"  # version of the forestnav.setup metadata (profile, mission, start_xy)


class RecordError(ForestnavError):
    """A record cannot be written or read (truncated, not MCAP, not a forestnav record)."""


class GridLike(Protocol):
    """What the recorder needs of an occupancy grid (forestnav.mapping.grid.OccupancyGrid has it)."""

    values: npt.NDArray[np.uint8]
    origin_x_m: float
    origin_y_m: float

    @property
    def resolution_m(self) -> float: ...


@dataclass(frozen=True, slots=True)
class Obstacle2D:
    """An obstacle's outline in the local frame (for the mission message and the map)."""

    points: tuple[tuple[float, float], ...]


class _InlineLink:
    def __init__(self, path: Path, run_info: dict[str, str]) -> None:
        self._sink = S.McapSink(path, run_info)

    def send(self, rows: list[tuple[Any, ...]]) -> None:
        self._sink.handle(rows)

    def finish(self) -> None:
        if not self._sink.closed:
            self._sink.close(None, "recorder closed without a summary", False)


class _ProcessLink:
    """Batches go to `python -m forestnav.record.sink FILE` through a sender thread and a pipe."""

    def __init__(self, path: Path, run_info: dict[str, str]) -> None:
        # own session: a terminal's Ctrl-C interrupts the run, and the writer then finishes the file
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "forestnav.record.sink", str(path)],
            stdin=subprocess.PIPE,
            stderr=subprocess.PIPE,
            start_new_session=True,
        )
        self._queue: SimpleQueue[Any] = SimpleQueue()  # run info first, then row batches, then None
        self._failed: str | None = None
        self._thread = threading.Thread(target=self._pump, name="forestnav-recorder", daemon=True)
        self._thread.start()
        self._queue.put(run_info)

    def _pump(self) -> None:
        stdin = self._proc.stdin
        assert stdin is not None
        try:
            while (item := self._queue.get()) is not None:
                stdin.write(S.frame(item))
            stdin.flush()
        except (BrokenPipeError, OSError) as err:
            self._failed = f"the writer process stopped taking data ({err.__class__.__name__})"
        finally:
            with contextlib.suppress(OSError):
                stdin.close()

    def send(self, rows: list[tuple[Any, ...]]) -> None:
        self._queue.put(rows)

    def finish(self) -> None:
        self._queue.put(None)
        self._thread.join(WRITER_TIMEOUT_S)
        try:
            self._proc.wait(timeout=WRITER_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            raise RecordError("the record's writer process did not finish in time") from None
        assert self._proc.stderr is not None
        err = self._proc.stderr.read()
        self._proc.stderr.close()
        if self._proc.returncode != 0 or self._failed:
            lines = err.decode(errors="replace").strip().splitlines()
            raise RecordError(f"writing the record failed: {lines[-1] if lines else self._failed}")


class RunRecorder:
    """Records one run to an MCAP file. Feed it from one thread: the loop that runs the navigator."""

    def __init__(
        self,
        path: str | Path,
        *,
        run_info: dict[str, str] | None = None,
        compass: Callable[[MagField], float] | None = None,
        background: bool = True,
    ) -> None:
        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.path.touch()
        except OSError as err:
            raise RecordError(f"cannot write the record {self.path}: {err.strerror or err}") from None
        info = dict(run_info or {})
        self._link = _ProcessLink(self.path, info) if background else _InlineLink(self.path, info)
        self._rows: list[tuple[Any, ...]] = []
        self._compass = compass
        self._estop = False
        self._raw_yaw: float | None = None
        self._reference: Reference | None = None
        self._scored: Segment | None = None
        self._last_grid_t = -math.inf
        self._last_cloud_t = -math.inf
        self._cloud: PointCloud | None = None  # the scan to record at this tick (placed with its estimate)
        self._scene_boxes: ObstacleBoxes | None = None
        self._lidar_mount = SensorMount()  # the LiDAR on the body (the profile's, from setup): places the clouds
        self._last_t = 0.0
        self._setup_recorded = False
        self.ticks = 0
        self.closed = False

    def _push(self, row: tuple[Any, ...]) -> None:
        rows = self._rows
        rows.append(row)
        if len(rows) >= BATCH_ROWS:
            self._link.send(rows)
            self._rows = []

    def log(self, t_s: float, level: int, message: str, name: str = "forestnav") -> None:
        self._push((S.LOG, t_s, level, message, name))

    def mission(
        self,
        *,
        scenario: str,
        datum: tuple[float, float],
        start: Pose2D,
        waypoints: Sequence[tuple[float, float]],
        obstacles: Sequence[Obstacle2D] = (),
        people_paths: Sequence[Sequence[tuple[float, float]]] = (),
        person_stop_radius_m: float = 5.0,
        lidar_fwd_m: float = 0.0,
        t_s: float = 0.0,
    ) -> None:
        """The static picture: start, waypoints, reference segments, known obstacles and people's paths.

        `lidar_fwd_m` (the LiDAR ahead of the reference point) lets a reader place the recorded boxes.
        """
        ends = [(start.x_m, start.y_m), *waypoints]
        segments = [Segment(*a, *b) for a, b in zip(ends, waypoints, strict=False)]
        mission = {
            "scenario": scenario,
            "datum": {"lat": datum[0], "lon": datum[1]},
            "start": {"x_m": start.x_m, "y_m": start.y_m, "yaw_rad": start.yaw_rad},
            "waypoints": [list(w) for w in waypoints],
            "segments": [{"x0_m": s.x0_m, "y0_m": s.y0_m, "x1_m": s.x1_m, "y1_m": s.y1_m} for s in segments],
            "obstacles": [[list(p) for p in ob.points] for ob in obstacles],
            "people_paths": [[list(p) for p in path] for path in people_paths],
            "person_stop_radius_m": person_stop_radius_m,
            "lidar_fwd_m": lidar_fwd_m,
        }
        self._push((S.MISSION, t_s, mission))

    def setup(
        self, *, profile: MachineProfile, mission: MissionPlan, start_xy: tuple[float, float] | None
    ) -> None:
        """What a replay assembles the navigator from: the profile as the navigator was assembled from it
        (plugins, calibrations), the mission and where its first line starts (None: at the estimate).

        Call once, before the first tick. The profile and the mission are written as the YAML documents
        `machine.yaml` and `mission.yaml` would hold (floats as repr: read back exact), start_xy as JSON,
        in the `forestnav.setup` metadata record.
        """
        if self._setup_recorded:
            raise RecordError("the run's setup is recorded once; a new mission is an input (MissionUpdate)")
        meta = setup_metadata(profile, mission, start_xy)
        self._lidar_mount = profile.mounts.lidar
        self._setup_recorded = True
        self._push((S.SETUP, meta))

    def measurements(self, t_s: float, measurements: Sequence[Measurement]) -> None:
        """Every input handed to the tick at `t_s`, in order and losslessly; call before `tick` of the same time."""
        encoders = ENCODERS
        entries: list[tuple[Any, ...]] = []
        add = entries.append
        for m in measurements:
            kind = type(m)
            if kind is Imu:  # half of every tick's inputs: ENCODERS[Imu] inline, without the lookup and the call
                add(("Imu", m.t_s, *m.gyro_radps, *m.accel_mps2))  # type: ignore[union-attr]
                continue
            if kind is PointCloud:  # not an input replay needs (its boxes are): a scan a second, for the eye
                if m.t_s - self._last_cloud_t >= S.CLOUD_PERIOD_S:
                    self._last_cloud_t = m.t_s
                    self._cloud = m  # type: ignore[assignment]
                continue
            if kind is CameraFrame:  # its people are the input; a depth frame is 800 kB
                continue
            enc = encoders.get(kind)
            add(enc(m) if enc is not None else (UNSUPPORTED, kind.__name__))  # an unknown type must not stop the run
            if kind is ObstacleBoxes and m.heights_m:  # type: ignore[union-attr]
                self._scene_boxes = m  # type: ignore[assignment]
            elif kind is MagField:
                if self._compass is not None:
                    self._raw_yaw = self._compass(m)  # type: ignore[arg-type]
            elif kind is EStop:
                self._estop = m.pressed  # type: ignore[union-attr]
        self._push((S.INPUTS, t_s, entries))

    def _sensor_pose(self, pose: Pose2D) -> tuple[float, float, float, float]:
        p = sensor_pose_2d(pose, self._lidar_mount)
        return (p.x_m, p.y_m, self._lidar_mount.up_m, p.yaw_rad)

    def _perception_rows(self, tick: Tick) -> None:
        cloud, boxes = self._cloud, self._scene_boxes
        self._cloud = self._scene_boxes = None
        pose = tick.state.pose
        if cloud is not None:
            xyz = np.ascontiguousarray(cloud.xyz_m, dtype="<f4")
            self._push((S.CLOUD, cloud.t_s, self._sensor_pose(pose), xyz.tobytes()))
        if boxes is not None:
            rows = tuple((b.x_m, b.y_m, b.length_m, b.width_m, b.yaw_rad, h)
                         for b, h in zip(boxes.boxes, boxes.heights_m, strict=False))
            self._push((S.SCENE_BOXES, boxes.t_s, self._sensor_pose(pose), rows))

    def people_truth(self, t_s: float, positions: Sequence[tuple[float, float]]) -> None:
        """Where people really are (simulator only)."""
        self._push((S.PEOPLE_TRUE, t_s, tuple(positions)))

    def tick(
        self,
        tick: Tick,
        *,
        true_pose: Pose2D | None = None,
        true_v_mps: float | None = None,
        true_w_radps: float | None = None,
        cte_m: float | None = None,
    ) -> None:
        if self._cloud is not None or self._scene_boxes is not None:
            self._perception_rows(tick)
        st = tick.state
        p = st.pose
        cov = st.cov_xy_m2
        tp = true_pose
        ref = tick.reference
        last = self._reference
        scored = tick.segment if tick.segment is not None else (ref.segment if ref is not None else None)
        if (
            ref is not None
            and ref is not last  # while aligning the tick still carries the previous goal's reference
            and scored is not None
            and (last is None or scored != self._scored or ref.path != last.path)
        ):
            self._reference = ref  # a new waypoint segment or a new plan (legs and speed limits do not count)
            self._scored = scored
            s = scored
            path = tuple((float(x), float(y)) for x, y in ref.path)
            seg = (s.x0_m, s.y0_m, s.x1_m, s.y1_m)
            self._push((S.REFERENCE, tick.t_s, tick.goal_index, seg, path, ref.goal_tolerance_m))
        self._push(
            (
                S.TICK, tick.t_s, p.x_m, p.y_m, p.yaw_rad, st.v_mps, st.w_radps, cov[0], cov[1], cov[2],
                st.var_yaw_rad2, st.fix_mode.label, st.valid, tick.phase.value, tick.goal_index,
                tp.x_m if tp is not None else None, tp.y_m if tp is not None else None,
                tp.yaw_rad if tp is not None else None, true_v_mps, true_w_radps, cte_m,
                tick.cmd.v_mps, tick.cmd.w_radps, tick.wanted.v_mps, tick.wanted.w_radps,
                tick.levels.left, tick.levels.right, tick.action.value,
                tick.reason.value if tick.reason is not None else None, self._estop, self._raw_yaw,
            )
        )  # fmt: skip
        self._raw_yaw = None  # a raw heading belongs to the tick that received the magnetometer sample
        self._last_t = tick.t_s
        self.ticks += 1

    def grid(self, t_s: float, grid: GridLike, *, force: bool = False) -> bool:
        """A snapshot of the run's own occupancy grid, cropped to its non-empty cells; at most one per GRID_PERIOD_S."""
        if not force and t_s - self._last_grid_t < GRID_PERIOD_S:
            return False
        self._last_grid_t = t_s
        self._push((S.GRID, t_s, *S.crop_grid(grid)))
        return True

    def close(self, summary: dict[str, Any] | None = None, error: BaseException | None = None) -> None:
        """Write the summary and finish the file. Safe to call twice; call it in a `finally`."""
        if self.closed:
            return
        self.closed = True
        text = None
        if error is not None:
            text = f"{type(error).__name__}: {error}" if str(error) else type(error).__name__
        self._rows.append((S.CLOSE, _jsonable(summary or {}), text, isinstance(error, KeyboardInterrupt)))
        self._link.send(self._rows)
        self._rows = []
        self._link.finish()

    def __enter__(self) -> RunRecorder:
        return self

    def __exit__(self, exc_type: Any, exc: BaseException | None, tb: Any) -> None:
        self.close(error=exc)


def setup_metadata(
    profile: MachineProfile, mission: MissionPlan, start_xy: tuple[float, float] | None
) -> dict[str, str]:
    """The `forestnav.setup` mapping (format, profile, mission, start_xy texts); the ROS contract sends the same."""
    try:
        start = None if start_xy is None else [float(start_xy[0]), float(start_xy[1])]
        return {
            "format": SETUP_FORMAT,
            "profile": dump_yaml(profile_to_dict(profile)),
            "mission": dump_yaml(mission_to_dict(mission)),
            "start_xy": json.dumps(start, allow_nan=False),
        }
    except (TypeError, ValueError, yaml.YAMLError) as err:
        raise RecordError(f"cannot record the run's setup: {err}") from None


def _jsonable(summary: dict[str, Any]) -> dict[str, Any]:
    return {k: (v if not isinstance(v, float) or math.isfinite(v) else None) for k, v in summary.items()}
