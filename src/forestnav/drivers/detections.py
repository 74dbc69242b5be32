"""Detection streams: LiDAR obstacle boxes and person detections as JSON lines (docs/detections.md).

One message per line, UTF-8 JSON:

    {"boxes": [[x_m, y_m, length_m, width_m, yaw_rad], ...]}     one clustering message, LiDAR frame
    {"people": [[x_m, y_m], ...]}                                 one person-detector message, camera frame

An empty list is a message too: it says the sensor is alive and sees nothing, which is what keeps
the machine from a stale-input stop. A perception node (the thesis's adaptive_clustering boxes, a
YOLO person detector) writes them to a TCP port; the parser is incremental and never raises on bad
input: a line that is not JSON (`json`), not the expected shape (`shape`), not rows of finite numbers
(`numbers`), a box without a positive length and width (`box_size`) or longer than MAX_LINE_BYTES
(`too_long`, however it was split into reads) is skipped and counted by that reason.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from typing import Any

from forestnav.core.types import Measurement, ObstacleBox, ObstacleBoxes, PersonDetection, PersonDetections

MAX_LINE_BYTES = 1 << 16  # a line longer than this (newline not counted) is rejected as too_long
KINDS = ("boxes", "people")


def encode_boxes(msg: ObstacleBoxes) -> bytes:
    rows = [[b.x_m, b.y_m, b.length_m, b.width_m, b.yaw_rad] for b in msg.boxes]
    return (json.dumps({"boxes": rows}) + "\n").encode()


def encode_people(msg: PersonDetections) -> bytes:
    return (json.dumps({"people": [[p.x_m, p.y_m] for p in msg.people]}) + "\n").encode()


class DetectionParser:
    """Incremental parser of one detection stream (`kind` "boxes" or "people"); stamps with the receive time."""

    def __init__(self, kind: str) -> None:
        if kind not in KINDS:
            raise ValueError(f"kind must be one of {', '.join(KINDS)}, got {kind!r}")
        self.kind = kind
        self._buf = bytearray()
        self.accepted = 0
        self.rejected: Counter[str] = Counter()
        self._skipping = False  # inside a line already rejected as too long, up to its newline

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())

    def reset_stream(self) -> None:
        """Forget a partial line (the device was reopened: what came before the break cannot continue)."""
        self._buf.clear()
        self._skipping = False

    def feed(self, data: bytes, t_s: float | None = None) -> list[Measurement]:
        self._buf.extend(data)
        out: list[Measurement] = []
        buf = self._buf
        while True:
            nl = buf.find(b"\n")
            if nl < 0:
                if len(buf) > MAX_LINE_BYTES:  # over-long already: count it once, drop it up to its newline
                    if not self._skipping:
                        self.rejected["too_long"] += 1
                        self._skipping = True
                    buf.clear()
                break
            if self._skipping or nl > MAX_LINE_BYTES:  # the same verdict however the line was split into chunks
                if not self._skipping:
                    self.rejected["too_long"] += 1
                self._skipping = False
                del buf[: nl + 1]
                continue
            line = bytes(buf[:nl]).strip()
            del buf[: nl + 1]
            if line:
                m = self._line(line, 0.0 if t_s is None else t_s)
                if m is not None:
                    out.append(m)
        return out

    def _line(self, line: bytes, t_s: float) -> Measurement | None:
        try:
            msg = json.loads(line)
        except (ValueError, RecursionError):  # RecursionError: "[[[[..." nested past the interpreter's limit
            self.rejected["json"] += 1
            return None
        items = msg.get(self.kind) if isinstance(msg, dict) else None
        if not isinstance(items, list):
            self.rejected["shape"] += 1
            return None
        width = 5 if self.kind == "boxes" else 2
        rows: list[list[float]] = []
        for item in items:
            row = _numbers(item, width)
            if row is None:
                self.rejected["numbers"] += 1
                return None
            if self.kind == "boxes" and not (row[2] > 0.0 and row[3] > 0.0):
                self.rejected["box_size"] += 1
                return None
            rows.append(row)
        self.accepted += 1
        if self.kind == "boxes":
            return ObstacleBoxes(t_s, tuple(ObstacleBox(*r) for r in rows))
        return PersonDetections(t_s, tuple(PersonDetection(r[0], r[1]) for r in rows))


def _numbers(item: Any, width: int) -> list[float] | None:
    if not isinstance(item, list) or len(item) != width:
        return None
    out = []
    for v in item:
        if isinstance(v, bool) or not isinstance(v, int | float):
            return None
        try:
            f = float(v)  # an integer of 400 digits overflows here rather than in math.isfinite
        except OverflowError:
            return None
        if not math.isfinite(f):
            return None
        out.append(f)
    return out
