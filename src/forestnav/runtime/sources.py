"""Devices as control-loop sources: a reader thread per device, reopened when it goes away.

Each `DeviceSource` owns one byte stream (a serial device or a TCP stream) and its parser. Its
thread reads, parses and stamps every measurement with the loop's clock at arrival, so a slow or
dead device never holds up a control tick; `poll()` hands over what arrived since the last tick.
A device that errors or closes is reopened every `reopen_interval_s`; one that has been away for
`lost_after_s` is reported `failed`, which the drive loop treats as an unrecoverable fault. A device
that stays open but sends nothing or only garbage delivers no measurements, so the navigator's
staleness limits stop the machine exactly as in the simulator.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from forestnav.core.errors import DriverError
from forestnav.core.types import Measurement
from forestnav.drivers.streams import ByteSource, Parser, open_source


@dataclass(frozen=True)
class SourceCounters:
    name: str
    url: str
    connected: bool
    bytes_read: int
    accepted: int
    rejected: dict[str, int]
    reopens: int
    errors: int
    last_error: str


class DeviceSource:
    """One device: `start()` the reader thread, `poll(now_s)` each tick, `close()` at the end."""

    def __init__(
        self,
        name: str,
        url: str,
        parser: Parser,
        clock: Callable[[], float],
        *,
        baudrate: int = 115200,
        reopen_interval_s: float = 0.5,
        lost_after_s: float = 30.0,
        opener: Callable[[str], ByteSource] | None = None,
    ) -> None:
        self.name = name
        self.url = url
        self.parser = parser
        self.clock = clock
        self.reopen_interval_s = reopen_interval_s
        self.lost_after_s = lost_after_s
        self._open = opener or (lambda u: open_source(u, baudrate=baudrate, timeout_s=0.05))
        self._lock = threading.Lock()
        self._pending: list[Measurement] = []
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._source: ByteSource | None = None
        self.bytes_read = 0
        self.reopens = 0
        self.errors = 0
        self.last_error = ""
        self._lost_since_s: float | None = None
        self.failed = False

    def open(self) -> None:
        """The first open, in the caller's thread: a missing device or a wrong URL is an error now."""
        self._source = self._open(self.url)

    def start(self) -> None:
        if self._source is None:
            self.open()
        self._thread = threading.Thread(target=self._run, name=f"forestnav-{self.name}", daemon=True)
        self._thread.start()

    @property
    def connected(self) -> bool:
        return self._source is not None

    def poll(self, now_s: float) -> list[Measurement]:
        with self._lock:
            out, self._pending = self._pending, []
        return out

    def counters(self) -> SourceCounters:
        rejected = getattr(self.parser, "rejected", {})
        return SourceCounters(
            name=self.name,
            url=self.url,
            connected=self.connected,
            bytes_read=self.bytes_read,
            accepted=self.parser.accepted,
            rejected=dict(rejected),
            reopens=self.reopens,
            errors=self.errors,
            last_error=self.last_error,
        )

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
        self._drop()

    # ------------------------------------------------------------------ the reader thread

    def _run(self) -> None:
        while not self._stop.is_set():
            src = self._source
            if src is None:
                self._reopen()
                continue
            try:
                data = src.read(4096)
            except DriverError as err:
                self._lost(str(err))
                continue
            except Exception as err:  # e.g. pyserial on a port closed under it: a dead reader thread would
                # leave the device silent for good and never `failed`
                self._lost(f"{self.url}: read failed: {type(err).__name__}: {err}")
                continue
            if not data:
                if getattr(src, "closed_by_peer", False):
                    self._lost(f"{self.url}: the peer closed the stream")
                continue
            now = self.clock()
            self.bytes_read += len(data)
            self._lost_since_s = None  # back only once bytes flow: a port that accepts and closes is still away
            try:
                out = self.parser.feed(data, now)
            except Exception as err:  # a parser must not raise on input; if one does, the device is lost, not the run
                self._lost(f"{self.url}: parser failed: {type(err).__name__}: {err}")
                continue
            if out:
                with self._lock:
                    self._pending.extend(out)

    def _lost(self, reason: str) -> None:
        self.errors += 1
        self.last_error = reason
        self._drop()
        if self._lost_since_s is None:
            self._lost_since_s = self.clock()
        self._check_lost()

    def _check_lost(self) -> None:
        if self._lost_since_s is not None and self.clock() - self._lost_since_s >= self.lost_after_s:
            self.failed = True

    def _drop(self) -> None:
        src, self._source = self._source, None
        if src is not None:
            with contextlib.suppress(OSError):
                src.close()

    def _reopen(self) -> None:
        if self._stop.wait(self.reopen_interval_s):
            return
        try:
            self._source = self._open(self.url)
        except DriverError as err:
            self.last_error = str(err)
            self._check_lost()
            return
        if self._stop.is_set():  # close() ran while this open was under way: nobody would close it later
            self._drop()
            return
        self.reopens += 1
        reset = getattr(self.parser, "reset_stream", None)
        if reset is not None:
            reset()  # a half sentence from before the break must not join the first one after it


def counters_dict(c: SourceCounters) -> dict[str, Any]:
    return {
        "url": c.url, "connected": c.connected, "bytes": c.bytes_read, "accepted": c.accepted,
        "rejected": c.rejected, "reopens": c.reopens, "errors": c.errors, "last_error": c.last_error,
    }  # fmt: skip
