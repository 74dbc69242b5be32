"""Reading a forestnav MCAP record back: per-tick arrays, events, map, summary.

Anything that is not a complete forestnav record raises `RecordError` with one line saying
what is wrong (not MCAP, truncated, another program's MCAP, undecodable message).
"""

from __future__ import annotations

import base64
import contextlib
import json
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from forestnav.record import sink as S
from forestnav.record.writer import RecordError

MCAP_MAGIC = b"\x89MCAP0\r\n"
FloatArray = npt.NDArray[np.float64]


@dataclass
class GridSnapshot:
    t_s: float
    values: npt.NDArray[np.uint8]  # (rows, cols); row 0 is the southern edge
    origin_x_m: float  # corner of cell (0, 0)
    origin_y_m: float
    resolution_m: float
    source: str = "recorded"  # "recorded" (the run's own map) or "rebuilt" (from the recorded LiDAR boxes)

    @property
    def extent(self) -> tuple[float, float, float, float]:
        rows, cols = self.values.shape
        r = self.resolution_m
        return (self.origin_x_m, self.origin_x_m + cols * r, self.origin_y_m, self.origin_y_m + rows * r)


@dataclass
class Record:
    path: Path
    run_info: dict[str, str]
    mission: dict[str, Any] | None
    ticks: dict[str, Any]  # name -> numpy array (floats, NaN for null) or list (strings), one entry per tick
    gnss: dict[str, Any]  # t_s, lat, lon, mode, h_sigma_m
    references: list[dict[str, Any]]
    logs: list[dict[str, Any]]  # t_s, level, name, message
    boxes: list[tuple[float, list[dict[str, float]]]]  # per LiDAR message: t_s, sensor-frame boxes
    grids: list[GridSnapshot]
    summary: dict[str, Any] | None
    error: str | None
    interrupted: bool
    counts: dict[str, int] = field(default_factory=dict)
    setup: dict[str, str] | None = None  # profile, mission and start_xy texts (None: an older forestnav's record)

    @property
    def n_ticks(self) -> int:
        return len(self.ticks.get("t_s", ()))


def _check_file(path: Path) -> None:
    if not path.exists():
        raise RecordError(f"{path}: file not found")
    if not path.is_file():
        raise RecordError(f"{path}: not a file")
    size = path.stat().st_size
    with path.open("rb") as f:
        head = f.read(len(MCAP_MAGIC))
        if head != MCAP_MAGIC:
            raise RecordError(f"{path}: not an MCAP file (it does not start with the MCAP magic)")
        f.seek(max(0, size - len(MCAP_MAGIC)))
        tail = f.read(len(MCAP_MAGIC))
    if size < 2 * len(MCAP_MAGIC) or tail != MCAP_MAGIC:
        raise RecordError(f"{path}: truncated MCAP file (no footer: the writer never finished it)")


def _num(v: Any) -> float:
    return float("nan") if v is None else float(v)


_TICK_FLOATS = {
    S.T_STATE: ("t_s", "v_mps", "w_radps", "var_yaw_rad2", "filtered_yaw_rad", "raw_yaw_rad", "true_yaw_rad",
                "true_v_mps", "true_w_radps", "cte_m", "goal_index"),
    S.T_COMMAND: ("v_mps", "w_radps", "wanted_v_mps", "wanted_w_radps", "left_level", "right_level"),
}  # fmt: skip
_TICK_STRINGS = {S.T_STATE: ("fix_mode", "phase"), S.T_SAFETY: ("action", "reason")}


@contextlib.contextmanager
def open_record(path: str | Path) -> Iterator[tuple[Any, dict[str, dict[str, str]]]]:
    """An MCAP reader of a forestnav record and its metadata records by name.

    Whatever goes wrong while the caller reads inside the `with` becomes one RecordError naming the file.
    """
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    p = Path(path)
    _check_file(p)
    try:
        with p.open("rb") as f:
            reader = make_reader(f)
            metadata = {meta.name: dict(meta.metadata) for meta in reader.iter_metadata()}
            if S.RUN_METADATA not in metadata:
                raise RecordError(f"{p}: an MCAP file, but not a forestnav record (no {S.RUN_METADATA} metadata)")
            yield reader, metadata
    except RecordError:
        raise
    except (McapError, ValueError, KeyError, TypeError, EOFError, OSError) as err:
        # json.JSONDecodeError is a ValueError; a damaged chunk raises from the decompressor or struct
        raise RecordError(f"{p}: cannot read the record ({type(err).__name__}: {err})") from None
    except Exception as err:  # zstandard.ZstdError, struct.error: damage inside an otherwise framed file
        raise RecordError(f"{p}: damaged MCAP file ({type(err).__name__}: {err})") from None


def read_record(path: str | Path) -> Record:
    """Read a whole record; raises RecordError for anything but a complete forestnav record."""
    p = Path(path)
    with open_record(p) as (reader, metadata):
        rec = _decode(p, metadata[S.RUN_METADATA], reader.iter_messages(log_time_order=True))
        rec.setup = metadata.get(S.SETUP_METADATA)
        return rec


def _decode(p: Path, run_info: dict[str, str], messages: Any) -> Record:
    counts: Counter[str] = Counter()
    cols: dict[str, list[Any]] = {}
    gnss: dict[str, list[Any]] = {"t_s": [], "lat": [], "lon": [], "mode": [], "h_sigma_m": []}
    mission = None
    refs: list[dict[str, Any]] = []
    logs: list[dict[str, Any]] = []
    boxes: list[tuple[float, list[dict[str, float]]]] = []
    grids: list[GridSnapshot] = []
    summary: dict[str, Any] | None = None
    error: str | None = None
    interrupted = False
    for _schema, channel, message in messages:
        topic = channel.topic
        counts[topic] += 1
        m = json.loads(message.data)
        t_s = message.log_time * 1e-9
        if topic == S.T_POSE or topic == S.T_TRUE_POSE:
            pre = "est_" if topic == S.T_POSE else "true_"
            pos = m["pose"]["position"]
            cols.setdefault(pre + "x_m", []).append(_num(pos["x"]))
            cols.setdefault(pre + "y_m", []).append(_num(pos["y"]))
            cols.setdefault(pre + "t_s", []).append(t_s)
        elif topic in (S.T_STATE, S.T_COMMAND, S.T_SAFETY):
            prefix = "" if topic == S.T_STATE else ("cmd_" if topic == S.T_COMMAND else "")
            for k in _TICK_FLOATS.get(topic, ()):
                cols.setdefault(prefix + k if k != "t_s" else k, []).append(_num(m[k]))
            for k in _TICK_STRINGS.get(topic, ()):
                cols.setdefault(k, []).append(m[k] if m[k] is not None else "")
            if topic == S.T_STATE:
                cols.setdefault("cov_xx_m2", []).append(_num(m["cov_xy_m2"][0]))
                cols.setdefault("cov_yy_m2", []).append(_num(m["cov_xy_m2"][2]))
                cols.setdefault("valid", []).append(bool(m["valid"]))
            if topic == S.T_SAFETY:
                cols.setdefault("estop_pressed", []).append(bool(m["estop_pressed"]))
                cols.setdefault("person_in_radius", []).append(bool(m["person_in_radius"]))
                cols.setdefault("nearest_person_m", []).append(_num(m["nearest_person_m"]))
        elif topic == S.T_GNSS:
            gnss["t_s"].append(t_s)
            gnss["lat"].append(m["latitude"])
            gnss["lon"].append(m["longitude"])
        elif topic == S.T_GNSS_STATUS:
            gnss["mode"].append(m["mode"])
            gnss["h_sigma_m"].append(m["h_sigma_m"])
        elif topic == S.T_MISSION:
            mission = m
        elif topic == S.T_REFERENCE:
            refs.append(m)
        elif topic == S.T_LOG:
            logs.append({"t_s": t_s, "level": m["level"], "name": m.get("name", ""), "message": m["message"]})
        elif topic == S.T_BOXES:
            boxes.append((t_s, m["boxes"]))
        elif topic == S.T_GRID:
            grids.append(_grid(m, t_s))
        elif topic == S.T_SUMMARY:
            summary, error, interrupted = m.get("summary") or None, m.get("error"), bool(m.get("interrupted"))
    if counts[S.T_SUMMARY] == 0:
        raise RecordError(f"{p}: incomplete forestnav record (no run summary: the recorder was not closed)")
    ticks: dict[str, Any] = {}
    for k, v in cols.items():
        ticks[k] = (
            v if v and isinstance(v[0], str) else np.asarray(v, dtype=float if not isinstance(v[0], bool) else bool)
        )
    gn: dict[str, Any] = {k: (np.asarray(v, dtype=float) if k in ("t_s", "lat", "lon", "h_sigma_m") else v)
                          for k, v in gnss.items()}  # fmt: skip
    return Record(
        path=p,
        run_info=run_info,
        mission=mission,
        ticks=ticks,
        gnss=gn,
        references=refs,
        logs=logs,
        boxes=boxes,
        grids=grids,
        summary=summary,
        error=error,
        interrupted=interrupted,
        counts=dict(counts),
    )


def _grid(m: dict[str, Any], t_s: float) -> GridSnapshot:
    cols = int(m["column_count"])
    data = np.frombuffer(base64.b64decode(m["data"]), dtype=np.uint8)
    if cols <= 0 or data.size % cols:
        raise RecordError(f"grid message at {t_s:.2f} s: {data.size} cells do not fill rows of {cols}")
    pos = m["pose"]["position"]
    res = float(m["cell_size"]["x"])
    return GridSnapshot(t_s, data.reshape(-1, cols).copy(), float(pos["x"]), float(pos["y"]), res)
