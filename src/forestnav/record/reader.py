"""Reading a forestnav MCAP record back: per-tick arrays, events, map, summary.

`read_record` loads a whole record; `RecordStream` reads it in chunks of ticks, so that a consumer
(`forestnav report`) needs memory for one chunk however long the run was. Both decode the same way.

Anything that is not a complete forestnav record raises `RecordError` with one line saying
what is wrong (not MCAP, truncated, another program's MCAP, undecodable message).
"""

from __future__ import annotations

import base64
import contextlib
import json
import struct
import zlib
from collections.abc import Callable, Collection, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
import numpy.typing as npt

from forestnav.record import sink as S
from forestnav.record.writer import RecordError

MCAP_MAGIC = b"\x89MCAP0\r\n"
FloatArray = npt.NDArray[np.float64]
CHUNK_TICKS = 10_000  # ticks a RecordStream chunk holds: ~10 MB while it is decoded, 8 min of a 20 Hz run
TICK_TOPICS = (S.T_POSE, S.T_TRUE_POSE, S.T_STATE, S.T_COMMAND, S.T_SAFETY)
# what read_record and RecordStream decode by default; the others (the inputs, people, scene updates) are counted only
DECODED_TOPICS = frozenset(
    (*TICK_TOPICS, S.T_GNSS, S.T_GNSS_STATUS, S.T_MISSION, S.T_REFERENCE, S.T_LOG, S.T_BOXES, S.T_GRID, S.T_SUMMARY)
)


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


@dataclass
class Chunk:
    """Consecutive ticks of a record and what was recorded among them, in the order it was written."""

    ticks: dict[str, Any]  # as Record.ticks, for this chunk's ticks (empty in a last chunk without ticks)
    gnss: dict[str, Any]
    references: list[dict[str, Any]]
    logs: list[dict[str, Any]]
    boxes: list[tuple[float, list[dict[str, float]]]]
    grids: list[GridSnapshot]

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
    with _opened(path) as (_f, reader, metadata):
        yield reader, metadata


@contextlib.contextmanager
def _opened(path: str | Path) -> Iterator[tuple[IO[bytes], Any, dict[str, dict[str, str]]]]:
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
            yield f, reader, metadata
    except RecordError:
        raise
    except (McapError, ValueError, KeyError, TypeError, EOFError, OSError) as err:
        # json.JSONDecodeError is a ValueError; a damaged chunk raises from the decompressor or struct
        raise RecordError(f"{p}: cannot read the record ({type(err).__name__}: {err})") from None
    except Exception as err:  # zstandard.ZstdError, struct.error: damage inside an otherwise framed file
        raise RecordError(f"{p}: damaged MCAP file ({type(err).__name__}: {err})") from None


_RECORD_HEAD = struct.Struct("<BQ")  # opcode, record length
_MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_OP_MESSAGE = 0x05


def _chunk_records(chunk: Any, p: Path) -> bytes:
    """The records of one MCAP chunk, decompressed and checked against the chunk's CRC."""
    if chunk.compression == "zstd":
        import zstandard

        data: bytes = zstandard.decompress(chunk.data, chunk.uncompressed_size)
    elif chunk.compression == "lz4":
        import lz4.frame

        data = lz4.frame.decompress(chunk.data)
    elif chunk.compression == "":
        data = chunk.data
    else:
        raise RecordError(f"{p}: a chunk compressed with {chunk.compression!r}, which this reader does not know")
    if chunk.uncompressed_crc != 0 and zlib.crc32(data) != chunk.uncompressed_crc:
        raise RecordError(f"{p}: damaged MCAP file (a chunk fails its CRC check)")
    return data


def _raw_messages(f: IO[bytes], reader: Any, p: Path, wanted: Collection[str], counts: dict[str, int],
                  on_bytes: Callable[[int], None] | None) -> Iterator[tuple[str, int, bytes]]:  # fmt: skip
    """(topic, log time [ns], data) of the wanted topics in file order, counting every topic's messages.

    File order is the order the recorder wrote (its own time order). The chunks are parsed here from the
    MCAP specification's record layout (https://mcap.dev/spec: opcode, u64 length; Message = u16 channel,
    u32 sequence, u64 log time, u64 publish time, data), skipping unwanted messages without decoding them:
    the mcap package's per-record objects and its log-time heap cost ten times more a message.
    """
    from mcap.data_stream import ReadDataStream
    from mcap.records import Chunk as McapChunk

    summary = reader.get_summary()
    if summary is None or not summary.chunk_indexes:  # an unindexed file: the mcap package's linear reader
        for _schema, channel, message in reader.iter_messages(log_time_order=False):
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic in wanted:
                yield channel.topic, message.log_time, message.data
        return
    topics = {cid: ch.topic for cid, ch in summary.channels.items()}
    keep = {cid: t for cid, t in topics.items() if t in wanted}
    by_id = dict.fromkeys(topics, 0)
    unpack_record, unpack_message = _RECORD_HEAD.unpack_from, _MESSAGE_HEAD.unpack_from
    head = _RECORD_HEAD.size
    try:
        for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            f.seek(index.chunk_start_offset + head)
            data = _chunk_records(McapChunk.read(ReadDataStream(f)), p)
            if on_bytes is not None:
                on_bytes(index.chunk_start_offset + index.chunk_length)
            pos, end = 0, len(data)
            while pos < end:
                op, length = unpack_record(data, pos)
                pos += head
                if op == _OP_MESSAGE:
                    cid, _seq, log_time, _pub = unpack_message(data, pos)
                    by_id[cid] += 1
                    topic = keep.get(cid)
                    if topic is not None:
                        yield topic, log_time, data[pos + 22 : pos + length]
                pos += length
            if pos != end:
                raise RecordError(f"{p}: damaged MCAP file (a chunk's last record runs past its end)")
    finally:
        for cid, n in by_id.items():
            if n:
                counts[topics[cid]] = counts.get(topics[cid], 0) + n


def _batch(raw: list[bytes]) -> list[Any]:
    """Many JSON messages decoded in one call: a third less time than one json.loads each."""
    return json.loads(b"[" + b",".join(raw) + b"]") if raw else []


def _floats(values: list[Any]) -> FloatArray:
    return np.asarray(values, dtype=float)  # JSON null (None) becomes NaN


def _texts(values: list[Any]) -> list[str]:
    return [v if v is not None else "" for v in values]


class _Columns:
    """One chunk's messages, kept as JSON text until the chunk is complete, then decoded topic by topic."""

    def __init__(self) -> None:
        self.raw: dict[str, list[bytes]] = {t: [] for t in (*TICK_TOPICS, S.T_GNSS, S.T_GNSS_STATUS, S.T_BOXES)}
        self.times: dict[str, list[float]] = {S.T_TRUE_POSE: [], S.T_POSE: [], S.T_GNSS: [], S.T_BOXES: []}
        self.refs: list[dict[str, Any]] = []
        self.logs: list[dict[str, Any]] = []
        self.grids: list[GridSnapshot] = []

    @property
    def n_states(self) -> int:
        return len(self.raw[S.T_STATE])

    def chunk(self, p: Path) -> Chunk:
        raw = self.raw
        counts = {t: len(raw[t]) for t in TICK_TOPICS if raw[t]}
        if any(n != len(raw[S.T_STATE]) for n in counts.values()):
            text = ", ".join(f"{n} {t}" for t, n in counts.items())
            raise RecordError(f"{p}: the per-tick messages do not line up ({text} in one stretch of the record)")
        ticks: dict[str, Any] = {}
        for topic, pre in ((S.T_POSE, "est_"), (S.T_TRUE_POSE, "true_")):
            if raw[topic]:
                pos = [m["pose"]["position"] for m in _batch(raw[topic])]
                ticks[pre + "x_m"] = _floats([q["x"] for q in pos])
                ticks[pre + "y_m"] = _floats([q["y"] for q in pos])
                ticks[pre + "t_s"] = _floats(self.times[topic])
        for topic in (S.T_STATE, S.T_COMMAND, S.T_SAFETY):
            ms = _batch(raw[topic])
            raw[topic] = []  # the text can go once decoded
            if not ms:
                continue
            prefix = "cmd_" if topic == S.T_COMMAND else ""
            for k in _TICK_FLOATS.get(topic, ()):
                ticks[prefix + k if k != "t_s" else k] = _floats([m[k] for m in ms])
            for k in _TICK_STRINGS.get(topic, ()):
                ticks[k] = _texts([m[k] for m in ms])
            if topic == S.T_STATE:
                cov = [m["cov_xy_m2"] for m in ms]
                ticks["cov_xx_m2"] = _floats([c[0] for c in cov])
                ticks["cov_yy_m2"] = _floats([c[2] for c in cov])
                ticks["valid"] = np.asarray([bool(m["valid"]) for m in ms], dtype=bool)
            if topic == S.T_SAFETY:
                ticks["estop_pressed"] = np.asarray([bool(m["estop_pressed"]) for m in ms], dtype=bool)
                ticks["person_in_radius"] = np.asarray([bool(m["person_in_radius"]) for m in ms], dtype=bool)
                ticks["nearest_person_m"] = _floats([m["nearest_person_m"] for m in ms])
        fixes, status = _batch(raw[S.T_GNSS]), _batch(raw[S.T_GNSS_STATUS])
        gnss: dict[str, Any] = {
            "t_s": _floats(self.times[S.T_GNSS]),
            "lat": _floats([m["latitude"] for m in fixes]),
            "lon": _floats([m["longitude"] for m in fixes]),
            "mode": [m["mode"] for m in status],
            "h_sigma_m": _floats([m["h_sigma_m"] for m in status]),
        }
        boxes = [(t, m["boxes"]) for t, m in zip(self.times[S.T_BOXES], _batch(raw[S.T_BOXES]), strict=True)]
        return Chunk(ticks, gnss, self.refs, self.logs, boxes, self.grids)


class RecordStream:
    """A record read in chunks of about `chunk_ticks` ticks (None: one chunk, the whole record).

    `chunks()` yields them in the order they were written; the mission, run info and setup are known
    from the first chunk on, the summary, error and counts once the last chunk is out. Raises
    RecordError for anything but a complete forestnav record (the missing summary only at the end).
    `on_bytes(offset)` hears how far into the file the reading is (for a progress bar).
    """

    def __init__(
        self,
        path: str | Path,
        *,
        chunk_ticks: int | None = CHUNK_TICKS,
        topics: Collection[str] = DECODED_TOPICS,
        on_bytes: Callable[[int], None] | None = None,
    ) -> None:
        self.path = Path(path)
        self.chunk_ticks = chunk_ticks
        self.topics = frozenset(topics)
        self.on_bytes = on_bytes
        self.run_info: dict[str, str] = {}
        self.setup: dict[str, str] | None = None
        self.mission: dict[str, Any] | None = None
        self.summary: dict[str, Any] | None = None
        self.error: str | None = None
        self.interrupted = False
        self.counts: dict[str, int] = {}
        self.n_ticks = 0
        self.size_bytes = self.path.stat().st_size if self.path.is_file() else 0

    def chunks(self) -> Iterator[Chunk]:
        p = self.path
        with _opened(p) as (f, reader, metadata):
            self.run_info = metadata[S.RUN_METADATA]
            self.setup = metadata.get(S.SETUP_METADATA)
            cols = _Columns()
            limit = self.chunk_ticks
            for topic, log_time, data in _raw_messages(f, reader, p, self.topics, self.counts, self.on_bytes):
                if topic == S.T_POSE and limit is not None and cols.n_states >= limit:
                    # a pose opens a tick: the chunk so far holds whole ticks
                    chunk = cols.chunk(p)
                    self.n_ticks += chunk.n_ticks
                    yield chunk
                    cols = _Columns()
                self._message(cols, topic, log_time * 1e-9, data)
            if self.counts.get(S.T_SUMMARY, 0) == 0:
                raise RecordError(f"{p}: incomplete forestnav record (no run summary: the recorder was not closed)")
            chunk = cols.chunk(p)
            self.n_ticks += chunk.n_ticks
            yield chunk

    def _message(self, c: _Columns, topic: str, t_s: float, data: bytes) -> None:
        raw = c.raw.get(topic)
        if raw is not None:  # the many messages: decoded when the chunk is complete
            raw.append(data)
            times = c.times.get(topic)
            if times is not None:
                times.append(t_s)
            return
        m = json.loads(data)
        if topic == S.T_MISSION:
            self.mission = m
        elif topic == S.T_REFERENCE:
            c.refs.append(m)
        elif topic == S.T_LOG:
            c.logs.append({"t_s": t_s, "level": m["level"], "name": m.get("name", ""), "message": m["message"]})
        elif topic == S.T_GRID:
            c.grids.append(_grid(m, t_s))
        elif topic == S.T_SUMMARY:
            self.summary, self.error = m.get("summary") or None, m.get("error")
            self.interrupted = bool(m.get("interrupted"))


def read_record(path: str | Path) -> Record:
    """Read a whole record; raises RecordError for anything but a complete forestnav record."""
    stream = RecordStream(path, chunk_ticks=None)
    (whole,) = list(stream.chunks())
    return Record(
        path=stream.path,
        run_info=stream.run_info,
        mission=stream.mission,
        ticks=whole.ticks,
        gnss=whole.gnss,
        references=whole.references,
        logs=whole.logs,
        boxes=whole.boxes,
        grids=whole.grids,
        summary=stream.summary,
        error=stream.error,
        interrupted=stream.interrupted,
        counts=dict(stream.counts),
        setup=stream.setup,
    )


def _grid(m: dict[str, Any], t_s: float) -> GridSnapshot:
    cols = int(m["column_count"])
    data = np.frombuffer(base64.b64decode(m["data"]), dtype=np.uint8)
    if cols <= 0 or data.size % cols:
        raise RecordError(f"grid message at {t_s:.2f} s: {data.size} cells do not fill rows of {cols}")
    pos = m["pose"]["position"]
    res = float(m["cell_size"]["x"])
    return GridSnapshot(t_s, data.reshape(-1, cols).copy(), float(pos["x"]), float(pos["y"]), res)
