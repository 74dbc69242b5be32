"""Byte sources (serial port, TCP stream) and the loop that feeds them to an incremental parser.

``open_source("tcp://host:port")`` or ``open_source("/dev/ttyUSB0", baudrate=115200)``
(also ``serial:///dev/ttyUSB0?baud=115200``) returns a ByteSource; ``StreamReader`` pairs a
source with a parser (NmeaParser, SbpParser) and turns each ``poll(now_s)`` into the
measurements that arrived. Nothing here reads a clock: the receive time is passed in.
"""

from __future__ import annotations

import socket
from collections.abc import Sequence
from typing import Protocol
from urllib.parse import parse_qs, urlparse

import serial

from forestnav.core.errors import DriverError
from forestnav.core.types import Measurement


class Parser(Protocol):
    """An incremental parser: bytes in, measurements out; counts what it accepts and rejects."""

    accepted: int

    @property
    def rejected_total(self) -> int: ...

    def feed(self, data: bytes, t_s: float | None = None) -> list[Measurement]: ...


class ByteSource(Protocol):
    def read(self, max_bytes: int) -> bytes:
        """Up to max_bytes; b"" when nothing arrived within the source's timeout."""
        ...

    def close(self) -> None: ...


class SerialSource:
    """A serial port through pyserial (a real port or a pty)."""

    def __init__(self, port: str, baudrate: int = 115200, timeout_s: float = 0.05) -> None:
        try:
            self._port = serial.Serial(port=port, baudrate=baudrate, timeout=timeout_s)
        except (serial.SerialException, OSError, ValueError) as err:
            raise DriverError(f"{port}: cannot open serial port: {err}") from None
        self.name = port

    def read(self, max_bytes: int) -> bytes:
        try:
            waiting = self._port.in_waiting
            return bytes(self._port.read(max(1, min(max_bytes, waiting)) if waiting else 1))
        except (serial.SerialException, OSError) as err:
            raise DriverError(f"{self.name}: read failed: {err}") from None

    def close(self) -> None:
        self._port.close()


class TcpSource:
    """A TCP client stream (e.g. a Duro's or an NTRIP-style server's port)."""

    def __init__(self, host: str, port: int, timeout_s: float = 0.05, connect_timeout_s: float = 5.0) -> None:
        self.name = f"tcp://{host}:{port}"
        try:
            self._sock = socket.create_connection((host, port), timeout=connect_timeout_s)
        except OSError as err:
            raise DriverError(f"{self.name}: cannot connect: {err}") from None
        self._sock.settimeout(timeout_s)
        self.closed_by_peer = False

    def read(self, max_bytes: int) -> bytes:
        if self.closed_by_peer:
            return b""
        try:
            data = self._sock.recv(max_bytes)
        except TimeoutError:
            return b""
        except OSError as err:
            raise DriverError(f"{self.name}: read failed: {err}") from None
        if not data:
            self.closed_by_peer = True
        return data

    def close(self) -> None:
        self._sock.close()


def open_source(url: str, baudrate: int = 115200, timeout_s: float = 0.05) -> SerialSource | TcpSource:
    """Open ``tcp://host:port``, ``serial:///dev/X?baud=N`` or a plain device path."""
    parsed = urlparse(url)
    if parsed.scheme == "tcp":
        if not parsed.hostname or parsed.port is None:
            raise DriverError(f"{url}: expected tcp://host:port")
        return TcpSource(parsed.hostname, parsed.port, timeout_s=timeout_s)
    if parsed.scheme == "serial":
        baud = parse_qs(parsed.query).get("baud", [str(baudrate)])[0]
        try:
            rate = int(baud)
        except ValueError:
            raise DriverError(f"{url}: baud must be an integer, got {baud!r}") from None
        return SerialSource(parsed.path, baudrate=rate, timeout_s=timeout_s)
    if parsed.scheme in ("", "file") or parsed.scheme.lower().startswith("com"):
        return SerialSource(url, baudrate=baudrate, timeout_s=timeout_s)
    raise DriverError(f"{url}: unknown stream scheme {parsed.scheme!r} (use tcp:// or a serial device)")


class StreamReader:
    """Reads what a source has and feeds it to the parser."""

    def __init__(self, source: ByteSource, parser: Parser, chunk_bytes: int = 4096) -> None:
        self.source = source
        self.parser = parser
        self.chunk_bytes = chunk_bytes
        self.bytes_read = 0

    def poll(self, now_s: float | None = None, max_reads: int = 16) -> list[Measurement]:
        """Read until the source is idle (or max_reads chunks); stamp with now_s when given."""
        out: list[Measurement] = []
        for _ in range(max_reads):
            data = self.source.read(self.chunk_bytes)
            if not data:
                break
            self.bytes_read += len(data)
            out.extend(self.parser.feed(data, now_s))
        return out

    def close(self) -> None:
        self.source.close()


def feed_all(parser: Parser, chunks: Sequence[bytes]) -> list[Measurement]:
    """Feed pre-split chunks to a parser (tests and replays of recorded files)."""
    out: list[Measurement] = []
    for chunk in chunks:
        out.extend(parser.feed(chunk))
    return out


def replay_stamp(now_s: float, t0_s: float, t_first_s: float | None, t_s: float, speed: float | None,
                 delivered: bool) -> float | None:
    """When a recorded item stamped `t_s` is due on the loop's clock, or None when it is not yet: `speed`
    recorded seconds per loop second from `t0_s` (the replay's start) and `t_first_s` (the first item);
    `speed=None` delivers one item per poll (`delivered`: one went out already), stamped with the poll."""
    if speed is None:
        return None if delivered else now_s
    assert t_first_s is not None
    stamp = t0_s + (t_s - t_first_s) / speed
    return stamp if stamp <= now_s else None
