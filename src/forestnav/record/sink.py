"""The MCAP side of the recorder: turns compact rows into Foxglove-schema JSON messages.

`RunRecorder` (writer.py) produces rows of plain values in the control loop; this module
encodes and writes them, either in the same process or, by default, in a writer process
(`python -m forestnav.record.sink FILE`) that reads length-prefixed pickled batches on stdin.
The writer process sits in its own session, so a Ctrl-C in the terminal reaches only the run,
and it finishes the file on end of input, so a run killed outright still leaves a valid MCAP.

Rows (first item is the kind):
  (TICK, t, x, y, yaw, v, w, cxx, cxy, cyy, var_yaw, fix_mode label, valid, phase, goal,
         tx, ty, tyaw, tv, tw, cte, v_cmd, w_cmd, v_want, w_want, left, right, action, reason,
         estop, raw_yaw)                      true pose fields are None off the simulator
  (MISSION, t, dict)   (REFERENCE, t, goal, (x0, y0, x1, y1), path, tolerance)
  (GNSS, t, lat, lon, alt, mode label, h_sigma, speed, course)   (BOXES, t, ((x, y, l, w, yaw), ...))
  (PEOPLE, t, ((x, y), ...))   (PEOPLE_TRUE, t, ((x, y), ...))
  (INPUTS, t, (entry, ...))   every measurement of the tick at t (record/inputs.py); its GnssFix,
                              ObstacleBoxes and PersonDetections entries also give /gnss, /lidar, /people
  (SETUP, {key: text})        what replay rebuilds the navigator from, as the forestnav.setup metadata
  (GRID, t, rows, cols, data bytes, origin_x, origin_y, resolution)
  (LOG, t, level, message, name)   (CLOSE, summary dict, error text or None, interrupted)
  (CLOUD, t, (x, y, z, yaw) of the sensor, xyz float32 bytes)   a LiDAR scan, at most one per CLOUD_PERIOD_S
  (SCENE_BOXES, t, (x, y, z, yaw) of the sensor, ((x, y, l, w, yaw, height), ...))   boxes found in the clouds
"""

from __future__ import annotations

import base64
import json
import math
import os
import pickle
import struct
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import IO, Any

import foxglove
from foxglove.mcap import MCAPWriteOptions

from forestnav.record.inputs_format import format_inputs
from forestnav.record.schemas import schema_bytes

PROFILE = ""  # no MCAP well-known profile fits: the channels are JSON, not ROS
RUN_METADATA = "forestnav.run"  # metadata record that marks a forestnav record and describes the run
SETUP_METADATA = "forestnav.setup"  # metadata record with the profile, mission and start a replay assembles from
FRAME = "local"  # local ENU frame about the scenario datum

T_POSE = "/tractor/pose"
T_TRUE_POSE = "/tractor/true_pose"
T_STATE = "/tractor/state"
T_COMMAND = "/control/command"
T_SAFETY = "/safety/state"
T_GNSS = "/gnss/fix"
T_GNSS_STATUS = "/gnss/status"
T_BOXES = "/lidar/boxes"
T_PEOPLE = "/people/detections"
T_PEOPLE_TRUE = "/world/people"
T_OBSTACLES = "/world/obstacles"
T_MISSION = "/mission"
T_REFERENCE = "/planning/reference"
T_PATH = "/planning/path"
T_GRID = "/map/grid"
T_LOG = "/log"
T_SUMMARY = "/run/summary"
T_INPUTS = "/navigator/inputs"
T_CLOUD = "/lidar/points"
T_SCENE_BOXES = "/perception/boxes"

TOPICS: dict[str, str] = {
    T_POSE: "foxglove.PoseInFrame",
    T_TRUE_POSE: "foxglove.PoseInFrame",
    T_STATE: "forestnav.State",
    T_COMMAND: "forestnav.Command",
    T_SAFETY: "forestnav.Safety",
    T_GNSS: "foxglove.LocationFix",
    T_GNSS_STATUS: "forestnav.GnssStatus",
    T_BOXES: "forestnav.ObstacleBoxes",
    T_PEOPLE: "forestnav.PersonDetections",
    T_PEOPLE_TRUE: "foxglove.SceneUpdate",
    T_OBSTACLES: "foxglove.SceneUpdate",
    T_MISSION: "forestnav.Mission",
    T_REFERENCE: "forestnav.Reference",
    T_PATH: "foxglove.SceneUpdate",
    T_GRID: "foxglove.Grid",
    T_LOG: "foxglove.Log",
    T_SUMMARY: "forestnav.RunSummary",
    T_INPUTS: "forestnav.Inputs",
    T_CLOUD: "foxglove.PointCloud",
    T_SCENE_BOXES: "foxglove.SceneUpdate",
}
TICK_TOPICS = (T_POSE, T_STATE, T_COMMAND, T_SAFETY, T_INPUTS)  # one message per control tick each

(TICK, MISSION, REFERENCE, GNSS, BOXES, PEOPLE, PEOPLE_TRUE, GRID, LOG, CLOSE, INPUTS, SETUP, CLOUD,
 SCENE_BOXES) = range(14)
LOG_INFO, LOG_WARNING, LOG_ERROR = 2, 3, 4
ZSTD_LEVEL = 1  # chunk compression: the writer must keep pace with the loop, and the inputs double the bytes
GRID_PERIOD_S = 1.0  # at most one grid snapshot per second: a grid changes slowly and weighs kilobytes
CLOUD_PERIOD_S = 1.0  # at most one LiDAR scan per second: a VLP-16 scan is ~350 kB, ten a second would swamp the file
_FRAME_HEADER = struct.Struct("<I")  # length prefix of one pickled batch on the writer process's stdin


def _ns(t_s: float) -> int:
    return max(0, round(t_s * 1e9))


def _stamp(t_s: float) -> dict[str, int]:
    ns = _ns(t_s)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _pose(x: float, y: float, yaw: float, z: float = 0.0) -> dict[str, Any]:
    return {
        "position": {"x": x, "y": y, "z": z},
        "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(0.5 * yaw), "w": math.cos(0.5 * yaw)},
    }


def _finite(x: float | None) -> float | None:
    return x if x is not None and math.isfinite(x) else None


def _color(r: float, g: float, b: float, a: float = 1.0) -> dict[str, float]:
    return {"r": r, "g": g, "b": b, "a": a}


def _line(points: Iterable[Sequence[float]], color: dict[str, float], loop: bool, thickness: float) -> Any:
    return {
        "type": 1 if loop else 0,  # LINE_LOOP or LINE_STRIP
        "pose": _pose(0.0, 0.0, 0.0),
        "thickness": thickness,
        "scale_invariant": False,
        "points": [{"x": p[0], "y": p[1], "z": 0.0} for p in points],
        "color": color,
        "colors": [],
        "indices": [],
    }


def _entity(t_s: float, ident: str, lifetime_s: float = 0.0, **prims: list[Any]) -> dict[str, Any]:
    ent: dict[str, Any] = {
        "timestamp": _stamp(t_s),
        "frame_id": FRAME,
        "id": ident,
        "lifetime": _stamp(lifetime_s),
        "frame_locked": False,
        "metadata": [],
    }
    for kind in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models"):
        ent[kind] = prims.get(kind, [])
    return ent


_POSE = (
    '{"timestamp":{"sec":%d,"nsec":%d},"frame_id":"local","pose":{"position":{"x":%s,"y":%s,"z":0.0},'
    '"orientation":{"x":0.0,"y":0.0,"z":%s,"w":%s}}}'
)
_STATE = (
    '{"t_s":%s,"v_mps":%s,"w_radps":%s,"cov_xy_m2":[%s,%s,%s],"var_yaw_rad2":%s,"fix_mode":%s,"valid":%s,'
    '"phase":%s,"goal_index":%d,"filtered_yaw_rad":%s,"raw_yaw_rad":%s,"true_yaw_rad":%s,"true_v_mps":%s,'
    '"true_w_radps":%s,"cte_m":%s}'
)
_COMMAND = '{"t_s":%s,"v_mps":%s,"w_radps":%s,"wanted_v_mps":%s,"wanted_w_radps":%s,"left_level":%d,"right_level":%d}'
_SAFETY = '{"t_s":%s,"action":%s,"reason":%s,"estop_pressed":%s,"nearest_person_m":%s,"person_in_radius":%s}'
# the same with %r where a tick's numbers are all finite floats (repr is what _n writes for them)
_POSE_R = (
    '{"timestamp":{"sec":%d,"nsec":%d},"frame_id":"local","pose":{"position":{"x":%r,"y":%r,"z":0.0},'
    '"orientation":{"x":0.0,"y":0.0,"z":%r,"w":%r}}}'
)
_STATE_R = (
    '{"t_s":%r,"v_mps":%r,"w_radps":%r,"cov_xy_m2":[%r,%r,%r],"var_yaw_rad2":%r,"fix_mode":%s,"valid":%s,'
    '"phase":%s,"goal_index":%d,"filtered_yaw_rad":%r,"raw_yaw_rad":%s,"true_yaw_rad":%s,"true_v_mps":%s,'
    '"true_w_radps":%s,"cte_m":%s}'
)
_COMMAND_R = '{"t_s":%r,"v_mps":%r,"w_radps":%r,"wanted_v_mps":%r,"wanted_w_radps":%r,"left_level":%d,"right_level":%d}'
_isfinite = math.isfinite
_quoted: dict[str | None, str] = {None: "null"}


def _n(x: float | None) -> str:
    """A JSON number, or null for None, NaN and infinities (which JSON cannot carry)."""
    return repr(float(x)) if x is not None and _isfinite(x) else "null"


def _b(x: bool) -> str:
    return "true" if x else "false"


def _plain_finite(total: Any) -> bool:
    return type(total) is float and _isfinite(total)


def _q(text: str | None) -> str:
    out = _quoted.get(text)
    if out is None:
        out = _quoted[text] = json.dumps(text)
    return out


def _seg(s: Sequence[float]) -> dict[str, float]:
    return {"x0_m": s[0], "y0_m": s[1], "x1_m": s[2], "y1_m": s[3]}


class McapSink:
    """Encodes rows into an MCAP file; `close` writes the summary and the footer."""

    def __init__(self, path: str | Path, run_info: dict[str, str]) -> None:
        # foxglove-sdk's writer (Rust) costs a few microseconds a message, the pure-Python mcap writer ten times more
        self._context = foxglove.Context()
        # zstd level 1 on this process's thread: a tenth less CPU than the default level, and smaller files here
        options = MCAPWriteOptions(profile=PROFILE, compression_level=ZSTD_LEVEL, compression_threads=0)
        self._writer = foxglove.open_mcap(path, allow_overwrite=True, context=self._context, writer_options=options)
        self._writer.write_metadata(RUN_METADATA, {"format": "2", **run_info})  # 2: with the setup and the inputs
        schemas: dict[str, foxglove.Schema] = {}
        self._channels: dict[str, foxglove.Channel] = {}
        for topic, name in TOPICS.items():
            if name not in schemas:
                schemas[name] = foxglove.Schema(name=name, encoding="jsonschema", data=schema_bytes(name))
            self._channels[topic] = foxglove.Channel(
                topic, schema=schemas[name], message_encoding="json", context=self._context
            )
        # one encoder object: json.dumps builds a new one per call when given options
        self._encode = json.JSONEncoder(separators=(",", ":"), check_circular=False).encode
        self._person_radius_m = 5.0
        self._nearest_person_m: float | None = None
        self._last_goal = -1
        self._last_stop: tuple[str, str | None] = ("", None)
        self._last_t = 0.0
        self.closed = False
        self._handlers = {
            TICK: self._tick,
            MISSION: self._mission,
            REFERENCE: self._reference,
            GNSS: self._gnss,
            BOXES: self._boxes,
            PEOPLE: self._people,
            PEOPLE_TRUE: self._people_true,
            GRID: self._grid,
            LOG: self._log_row,
            INPUTS: self._inputs,
            SETUP: self._setup,
            CLOUD: self._cloud,
            SCENE_BOXES: self._scene_boxes,
        }
        self._derived = {"GnssFix": self._gnss, "ObstacleBoxes": self._boxes, "PersonDetections": self._people}

    def write(self, topic: str, t_s: float, msg: dict[str, Any]) -> None:
        self._channels[topic].log(self._encode(msg).encode(), log_time=_ns(t_s))

    def handle(self, rows: Iterable[tuple[Any, ...]]) -> None:
        for row in rows:
            if row[0] == CLOSE:
                self.close(row[1], row[2], row[3])
                return
            self._handlers[row[0]](row)

    def log(self, t_s: float, level: int, message: str, name: str = "forestnav") -> None:
        msg = {"timestamp": _stamp(t_s), "level": level, "message": message, "name": name, "file": "", "line": 0}
        self.write(T_LOG, t_s, msg)

    def _log_row(self, row: tuple[Any, ...]) -> None:
        self.log(row[1], row[2], row[3], row[4])

    def _mission(self, row: tuple[Any, ...]) -> None:
        t, m = row[1], row[2]
        self._person_radius_m = m["person_stop_radius_m"]
        self.write(T_MISSION, t, m)
        brown = _color(0.55, 0.35, 0.17)
        lines = [_line(ob, brown, loop=True, thickness=0.08) for ob in m["obstacles"]]
        ends = [(m["start"]["x_m"], m["start"]["y_m"]), *m["waypoints"]]
        lines.append(_line(ends, _color(0.5, 0.5, 0.5), loop=False, thickness=0.04))
        self.write(T_OBSTACLES, t, {"deletions": [], "entities": [_entity(t, "mission", lines=lines)]})
        self.log(
            t, LOG_INFO, f"mission {m['scenario']}: {len(m['waypoints'])} waypoints, {len(m['obstacles'])} obstacles"
        )

    def _setup(self, row: tuple[Any, ...]) -> None:
        self._writer.write_metadata(SETUP_METADATA, row[1])

    def _inputs(self, row: tuple[Any, ...]) -> None:
        t, entries = row[1], row[2]
        derived = self._derived
        for e in entries:
            handler = derived.get(e[0])
            if handler is not None:  # the channels Foxglove and the report read, from the same entries
                handler(e)
        self._channels[T_INPUTS].log(format_inputs(t, entries).encode(), log_time=_ns(t))

    def _tick(self, r: tuple[Any, ...]) -> None:
        (_, t, x, y, yaw, v, w, cxx, cxy, cyy, var_yaw, fix, valid, phase, goal, tx, ty, tyaw, tv, tw, cte) = r[:21]
        (v_cmd, w_cmd, v_want, w_want, left, right, action, reason, estop, raw_yaw) = r[21:]
        # The five per-tick messages are formatted by hand: json.dumps of these dicts costs five times more,
        # and the writer must keep pace with the control loop. Every number goes through _n (null if not finite),
        # or, when the tick's required numbers sum to a finite float (none is NaN, infinite or None), through %r.
        ns = _ns(t)
        sec, nsec = divmod(ns, 1_000_000_000)
        ch = self._channels
        opt = (_n(raw_yaw), _n(tyaw), _n(tv), _n(tw), _n(cte))
        if _plain_finite(t + x + y + yaw + v + w + cxx + cxy + cyy + var_yaw + v_cmd + w_cmd + v_want + w_want):
            pose = _POSE_R % (sec, nsec, x, y, math.sin(0.5 * yaw), math.cos(0.5 * yaw))
            state = _STATE_R % (t, v, w, cxx, cxy, cyy, var_yaw, _q(fix), _b(valid), _q(phase), goal, yaw, *opt)
            command = _COMMAND_R % (t, v_cmd, w_cmd, v_want, w_want, left, right)
        else:
            pose = _POSE % (sec, nsec, _n(x), _n(y), _n(math.sin(0.5 * yaw)), _n(math.cos(0.5 * yaw)))
            state = _STATE % (
                _n(t), _n(v), _n(w), _n(cxx), _n(cxy), _n(cyy), _n(var_yaw), _q(fix),
                _b(valid), _q(phase), goal, _n(yaw), *opt,
            )  # fmt: skip
            command = _COMMAND % (_n(t), _n(v_cmd), _n(w_cmd), _n(v_want), _n(w_want), left, right)
        ch[T_POSE].log(pose.encode(), log_time=ns)
        if tx is not None:
            ch[T_TRUE_POSE].log(
                (_POSE % (sec, nsec, _n(tx), _n(ty), _n(math.sin(0.5 * tyaw)), _n(math.cos(0.5 * tyaw)))).encode(),
                log_time=ns,
            )
        ch[T_STATE].log(state.encode(), log_time=ns)
        ch[T_COMMAND].log(command.encode(), log_time=ns)
        near = self._nearest_person_m
        in_radius = near is not None and near <= self._person_radius_m
        safety = _SAFETY % (_n(t), _q(action), _q(reason), _b(estop), _n(near), _b(in_radius))
        ch[T_SAFETY].log(safety.encode(), log_time=ns)
        if (action, reason) != self._last_stop:
            self._safety_event(t, action, reason)
        if goal != self._last_goal:
            if self._last_goal >= 0:
                self.log(t, LOG_INFO, f"goal {self._last_goal + 1} reached", name="mission")  # goal 1: first waypoint
            self._last_goal = goal
        self._last_t = t

    def _safety_event(self, t: float, action: str, reason: str | None) -> None:
        was_action, was_reason = self._last_stop
        self._last_stop = (action, reason)
        if action == "stop":
            self.log(t, LOG_WARNING, f"stop: {reason}", name="safety")
        elif was_action == "stop":
            self.log(t, LOG_INFO, f"resume after {was_reason} stop ({action})", name="safety")
        elif action == "slow":
            self.log(t, LOG_INFO, f"slow: {reason}", name="safety")

    def _reference(self, row: tuple[Any, ...]) -> None:
        _, t, goal, seg, path, tol = row
        self.write(
            T_REFERENCE,
            t,
            {
                "t_s": t,
                "goal_index": goal,
                "segment": _seg(seg),
                "path": [list(p) for p in path],
                "goal_tolerance_m": tol,
            },
        )
        lines = [
            _line([seg[:2], seg[2:]], _color(0.2, 0.8, 0.2), loop=False, thickness=0.05),
            _line(path, _color(0.1, 0.4, 1.0), loop=False, thickness=0.08),
        ]
        self.write(T_PATH, t, {"deletions": [], "entities": [_entity(t, "reference", lines=lines)]})

    def _gnss(self, row: tuple[Any, ...]) -> None:
        _, t, lat, lon, alt, mode, sigma, speed, course = row
        var = sigma * sigma
        self.write(
            T_GNSS,
            t,
            {
                "timestamp": _stamp(t),
                "frame_id": "gnss_antenna",
                "latitude": lat,
                "longitude": lon,
                "altitude": alt,
                "position_covariance": [var, 0.0, 0.0, 0.0, var, 0.0, 0.0, 0.0, 4.0 * var],
                "position_covariance_type": 2,  # DIAGONAL_KNOWN
            },
        )
        self.write(
            T_GNSS_STATUS,
            t,
            {"t_s": t, "mode": mode, "h_sigma_m": sigma, "speed_mps": speed, "course_rad": course},
        )

    def _boxes(self, row: tuple[Any, ...]) -> None:
        t, boxes = row[1], row[2]
        keys = ("x_m", "y_m", "length_m", "width_m", "yaw_rad")
        self.write(T_BOXES, t, {"t_s": t, "boxes": [dict(zip(keys, b, strict=True)) for b in boxes]})

    def _people(self, row: tuple[Any, ...]) -> None:
        t, people = row[1], row[2]
        self._nearest_person_m = min((math.hypot(x, y) for x, y in people), default=None)
        self.write(T_PEOPLE, t, {"t_s": t, "people": [{"x_m": x, "y_m": y} for x, y in people]})

    def _people_true(self, row: tuple[Any, ...]) -> None:
        t, positions = row[1], row[2]
        red = _color(0.85, 0.1, 0.1)
        spheres = [
            {"pose": _pose(x, y, 0.0), "size": {"x": 0.6, "y": 0.6, "z": 1.7}, "color": red} for x, y in positions
        ]
        self.write(T_PEOPLE_TRUE, t, {"deletions": [], "entities": [_entity(t, "people", 0.5, spheres=spheres)]})

    def _cloud(self, row: tuple[Any, ...]) -> None:
        _, t, (x, y, z, yaw), data = row
        self.write(
            T_CLOUD,
            t,
            {
                "timestamp": _stamp(t),
                "frame_id": FRAME,
                "pose": _pose(x, y, yaw, z),  # the sensor where the estimate put it: points are in its frame
                "point_stride": 12,
                "fields": [{"name": n, "offset": 4 * i, "type": 7} for i, n in enumerate("xyz")],  # FLOAT32
                "data": base64.b64encode(data).decode("ascii"),
            },
        )

    def _scene_boxes(self, row: tuple[Any, ...]) -> None:
        _, t, (x, y, _z, yaw), boxes = row
        c, s = math.cos(yaw), math.sin(yaw)
        green = _color(0.1, 0.75, 0.25, 0.6)
        cubes = [  # each standing on the ground
            {"pose": _pose(x + c * bx - s * by, y + s * bx + c * by, yaw + byaw, 0.5 * max(h, 0.05)),
             "size": {"x": bl, "y": bw, "z": max(h, 0.05)}, "color": green}
            for bx, by, bl, bw, byaw, h in boxes
        ]
        self.write(T_SCENE_BOXES, t, {"deletions": [], "entities": [_entity(t, "clusters", 0.2, cubes=cubes)]})

    def _grid(self, row: tuple[Any, ...]) -> None:
        _, t, _rows, cols, data, ox, oy, res = row
        self.write(
            T_GRID,
            t,
            {
                "timestamp": _stamp(t),
                "frame_id": FRAME,
                "pose": _pose(ox, oy, 0.0),  # corner of cell (0, 0); rows run north (+y), columns east (+x)
                "column_count": cols,
                "cell_size": {"x": res, "y": res},
                "row_stride": cols,
                "cell_stride": 1,
                "fields": [{"name": "occupancy", "offset": 0, "type": 1}],  # UINT8, 0..100
                "data": base64.b64encode(data).decode("ascii"),
            },
        )

    def close(self, summary: dict[str, Any] | None, error: str | None, interrupted: bool) -> None:
        if self.closed:
            return
        self.closed = True
        try:
            if error is not None:
                self.log(self._last_t, LOG_ERROR, "run interrupted" if interrupted else f"run failed: {error}")
            self.write(T_SUMMARY, self._last_t, {"summary": summary or {}, "error": error, "interrupted": interrupted})
        finally:
            self._writer.close()


def crop_grid(grid: Any) -> tuple[int, int, bytes, float, float, float]:
    """(rows, cols, data, origin_x, origin_y, resolution) of the grid cropped to its non-empty cells."""
    import numpy as np

    values = np.asarray(grid.values, dtype=np.uint8)
    rows = np.flatnonzero(values.any(axis=1))
    cols = np.flatnonzero(values.any(axis=0))
    if rows.size == 0:
        r0 = r1 = c0 = c1 = 0
    else:
        r0, r1, c0, c1 = int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1
    crop = np.ascontiguousarray(values[r0 : max(r1, r0 + 1), c0 : max(c1, c0 + 1)])  # an empty map: one empty cell
    res = float(grid.resolution_m)
    ox, oy = float(grid.origin_x_m) + c0 * res, float(grid.origin_y_m) + r0 * res
    return int(crop.shape[0]), int(crop.shape[1]), crop.tobytes(), ox, oy, res


def _read_exact(stream: IO[bytes], n: int) -> bytes | None:
    buf = b""
    while len(buf) < n:
        part = stream.read(n - len(buf))
        if not part:
            return None
        buf += part
    return buf


def serve(path: str, stdin: IO[bytes]) -> int:
    """The writer process: batches from stdin until CLOSE or end of input, then finish the file."""
    head = _read_exact(stdin, _FRAME_HEADER.size)
    if head is None:
        return 1
    run_info = pickle.loads(_read_exact(stdin, _FRAME_HEADER.unpack(head)[0]) or b"")
    sink = McapSink(path, run_info)
    try:
        while not sink.closed:
            head = _read_exact(stdin, _FRAME_HEADER.size)
            body = None if head is None else _read_exact(stdin, _FRAME_HEADER.unpack(head)[0])
            if body is None:
                sink.close(None, "recorder input ended (the run's process died)", False)
                break
            sink.handle(pickle.loads(body))
    finally:
        if not sink.closed:
            sink.close(None, "writer process failed", False)
    return 0


def frame(obj: Any) -> bytes:
    body = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    return _FRAME_HEADER.pack(len(body)) + body


if __name__ == "__main__":
    code = serve(sys.argv[1], sys.stdin.buffer)
    sys.stderr.flush()
    os._exit(code)  # the file is finished: skip the interpreter's teardown, which the run would wait for
