"""DeviceSource over a real loopback TCP server run by the test.

The source's clock is a fake the test sets, so every stamp and the lost-after threshold are
asserted as numbers; real time only bounds how long the test waits for the reader thread.
"""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Callable, Iterator

import pytest

from forestnav.core.errors import DriverError
from forestnav.core.types import Measurement, PersonDetection, PersonDetections
from forestnav.drivers.detections import DetectionParser, encode_people
from forestnav.drivers.streams import ByteSource, open_source
from forestnav.runtime.sources import DeviceSource, counters_dict

REOPEN_S = 0.05
LOST_S = 0.3
WAIT_S = 10.0  # a bound on real time for the reader thread to catch up; never asserted


class FakeClock:
    def __init__(self, t_s: float = 0.0) -> None:
        self.t_s = t_s

    def __call__(self) -> float:
        return self.t_s


def wait_until(cond: Callable[[], bool], timeout_s: float = WAIT_S) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.002)
    return cond()


class Server:
    """A loopback TCP server: one client at a time, accepted when the test asks."""

    def __init__(self) -> None:
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.sock.settimeout(WAIT_S)
        self.port = self.sock.getsockname()[1]
        self.url = f"tcp://127.0.0.1:{self.port}"
        self.conn: socket.socket | None = None

    def accept(self) -> socket.socket:
        self.conn, _ = self.sock.accept()
        return self.conn

    def drop_client(self) -> None:
        if self.conn is not None:
            self.conn.close()
            self.conn = None

    def close(self) -> None:
        self.drop_client()
        self.sock.close()


@pytest.fixture
def server() -> Iterator[Server]:
    srv = Server()
    try:
        yield srv
    finally:
        srv.close()


def people(t_s: float, *xy: tuple[float, float]) -> PersonDetections:
    return PersonDetections(t_s, tuple(PersonDetection(x, y) for x, y in xy))


class Collector:
    """Polls a source the way the loop does and keeps everything delivered."""

    def __init__(self, src: DeviceSource) -> None:
        self.src = src
        self.got: list[Measurement] = []

    def until(self, n: int) -> list[Measurement]:
        def enough() -> bool:
            self.got += self.src.poll(0.0)
            return len(self.got) >= n

        assert wait_until(enough), f"only {len(self.got)} of {n} measurements arrived"
        return self.got


def started(name: str, url: str, clock: FakeClock, *,
            opener: Callable[[str], ByteSource] | None = None) -> DeviceSource:
    src = DeviceSource(name, url, DetectionParser("people"), clock, reopen_interval_s=REOPEN_S,
                       lost_after_s=LOST_S, opener=opener)
    src.start()
    return src


def test_measurements_are_stamped_with_the_clock_at_arrival(server: Server) -> None:
    clock = FakeClock(12.5)
    src = started("people", server.url, clock)
    try:
        conn = server.accept()
        conn.sendall(encode_people(people(0.0, (4.0, -1.0))) + encode_people(people(0.0)))
        got = Collector(src).until(2)
        assert got == [people(12.5, (4.0, -1.0)), people(12.5)]  # the sender's t_s is not on the wire
        clock.t_s = 13.25
        conn.sendall(encode_people(people(0.0, (2.0, 2.0))))
        assert Collector(src).until(1) == [people(13.25, (2.0, 2.0))]
        c = src.counters()
        assert (c.accepted, c.reopens, c.errors, c.connected) == (3, 0, 0, True)
        assert c.bytes_read == len(encode_people(people(0.0, (4.0, -1.0)))) + len(encode_people(people(0.0))) + len(
            encode_people(people(0.0, (2.0, 2.0))))
    finally:
        src.close()


def test_a_peer_that_closes_is_reopened_and_data_after_the_reopen_arrives(server: Server) -> None:
    clock = FakeClock(1.0)
    src = started("people", server.url, clock)
    try:
        conn = server.accept()
        conn.sendall(encode_people(people(0.0, (1.0, 1.0))))
        assert Collector(src).until(1) == [people(1.0, (1.0, 1.0))]
        conn.sendall(b'{"people": [[7.0, ')  # half a line, then the peer goes away
        server.drop_client()
        conn = server.accept()  # the source's reconnect, reopen_interval_s after the loss
        assert wait_until(lambda: src.reopens == 1)
        clock.t_s = 2.0
        conn.sendall(encode_people(people(0.0, (3.0, 0.5))))
        assert Collector(src).until(1) == [people(2.0, (3.0, 0.5))]  # the half line did not join it
        c = src.counters()
        assert (c.reopens, c.errors, c.accepted, c.rejected, c.connected) == (1, 1, 2, {}, True)
        assert c.last_error == f"{server.url}: the peer closed the stream"
        assert not src.failed
        assert counters_dict(c)["reopens"] == 1
    finally:
        src.close()


def test_a_server_that_never_comes_back_fails_the_source_after_lost_after_s(server: Server) -> None:
    clock = FakeClock(0.0)  # lost at 0.0: the threshold is then exactly LOST_S on the clock
    attempts: list[str] = []

    def opener(url: str) -> ByteSource:
        attempts.append(url)
        return open_source(url, timeout_s=0.05)

    src = started("people", server.url, clock, opener=opener)
    try:
        server.accept()
        server.close()  # the client and the listening socket: reconnects are refused from now on
        assert wait_until(lambda: src.errors == 1)  # the loss was seen at clock 0.0
        n = len(attempts)
        assert wait_until(lambda: len(attempts) >= n + 3)
        assert not src.failed  # refused three times, but no time has passed on the source's clock
        clock.t_s = LOST_S - 0.01
        n = len(attempts)
        assert wait_until(lambda: len(attempts) >= n + 2)
        assert not src.failed
        clock.t_s = LOST_S
        assert wait_until(lambda: src.failed)
        assert src.reopens == 0 and not src.connected
        assert src.last_error.startswith(f"{server.url}: cannot connect")
        assert src.poll(clock.t_s) == []
    finally:
        src.close()


def test_a_port_that_accepts_and_closes_at_once_still_counts_as_away_and_fails_the_source() -> None:
    """A device whose server takes the connection and drops it (sim-machine's lost stream) never sends a byte:
    the reopens succeed, but the device is away all the same, and lost_after_s ends it."""
    clock = FakeClock(0.0)
    lsn = socket.socket()
    lsn.bind(("127.0.0.1", 0))
    lsn.listen(8)
    url = f"tcp://127.0.0.1:{lsn.getsockname()[1]}"
    stop = threading.Event()

    def slam() -> None:
        lsn.settimeout(0.05)
        while not stop.is_set():
            try:
                conn, _ = lsn.accept()
            except TimeoutError:
                continue
            conn.close()

    t = threading.Thread(target=slam, daemon=True)
    t.start()
    src = started("people", url, clock)
    try:
        assert wait_until(lambda: src.reopens >= 3)  # it keeps getting in ...
        assert not src.failed
        clock.t_s = LOST_S
        assert wait_until(lambda: src.failed)  # ... yet nothing ever came: away since the first loss
    finally:
        src.close()
        stop.set()
        t.join(2.0)
        lsn.close()


def test_a_device_sending_only_garbage_delivers_nothing_and_counts_rejects(server: Server) -> None:
    src = started("people", server.url, FakeClock(5.0))
    try:
        conn = server.accept()
        junk = b"\x00\xff not json\n" * 40 + b'{"people": 3}\n' * 5 + b'{"people": [[1, "x"]]}\n' * 2
        conn.sendall(junk)
        assert wait_until(lambda: src.parser.rejected_total == 47)
        assert src.poll(5.0) == []
        c = src.counters()
        assert c.accepted == 0
        assert c.rejected == {"json": 40, "shape": 5, "numbers": 2}
        assert c.bytes_read == len(junk)
        assert (c.errors, c.reopens, c.connected) == (0, 0, True)  # a babbling device is not a lost one
    finally:
        src.close()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_open_of_a_refused_port_raises_with_the_url() -> None:
    url = f"tcp://127.0.0.1:{free_port()}"
    src = DeviceSource("gnss", url, DetectionParser("boxes"), FakeClock())
    with pytest.raises(DriverError, match=f"^{url}: cannot connect"):
        src.open()
    with pytest.raises(DriverError, match=url):
        src.start()  # start() opens first, in the caller's thread
    assert src._thread is None


def test_open_of_a_missing_serial_device_raises_with_the_path() -> None:
    path = "/dev/forestnav-no-such-device"
    src = DeviceSource("imu", path, DetectionParser("boxes"), FakeClock())
    with pytest.raises(DriverError, match=f"^{path}: cannot open serial port"):
        src.open()


def test_close_joins_the_reader_thread(server: Server) -> None:
    src = started("people", server.url, FakeClock())
    server.accept()
    thread = src._thread
    assert thread is not None and thread.is_alive()
    assert thread.name == "forestnav-people"
    src.close()
    assert not thread.is_alive()
    assert not src.connected
    assert not any(t is thread for t in threading.enumerate())


def test_close_while_reconnecting_joins_the_thread(server: Server) -> None:
    src = started("people", server.url, FakeClock())
    server.accept()
    server.close()
    assert wait_until(lambda: src.errors == 1)
    src.close()  # the thread is between refused reconnects
    assert src._thread is not None and not src._thread.is_alive()
    assert not src.connected
