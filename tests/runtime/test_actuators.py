"""LinkActuator against the firmware emulator over a real pty, pumped by the test on a simulated clock.

Real time only bounds how long we wait for bytes to cross the pty; every assertion is about ticks,
levels and counts.
"""

from __future__ import annotations

import io
import os
import select
from collections.abc import Iterator

import pytest
import serial

from forestnav.actuation import protocol as p
from forestnav.actuation.emulator import FirmwareEmulator, PtyEmulatorRunner
from forestnav.core.errors import LinkError
from forestnav.core.types import LinkHealth, TrackLevels
from forestnav.runtime.actuators import DryRunActuator, LinkActuator

pytestmark = pytest.mark.skipif(not hasattr(os, "openpty"), reason="needs a pty")

DT = 0.05  # 20 Hz
REOPEN_S = 0.5
WAIT_S = 5.0  # a bound on real time for bytes to cross the pty; never asserted
ZERO = TrackLevels(0, 0)


def t_of(k: int) -> float:
    return round(k * DT, 9)


def levels_of(k: int) -> TrackLevels:
    return TrackLevels(70 + k, -(80 + k))


def readable(fd: int) -> bool:
    ready, _, _ = select.select([fd], [], [], WAIT_S)
    return bool(ready)


@pytest.fixture
def runner() -> Iterator[PtyEmulatorRunner]:
    r = PtyEmulatorRunner(FirmwareEmulator())
    try:
        yield r
    finally:
        r.close()


def tick(act: LinkActuator, runner: PtyEmulatorRunner, k: int, levels: TrackLevels | None = None) -> LinkHealth:
    """One control tick: the levels out, then the firmware's loop at the same time (it runs with or without a host)."""
    health = act.send(levels_of(k) if levels is None else levels, t_of(k))
    sent = act.link is not None
    if sent:
        assert readable(runner.master_fd)
    got = runner.pump(t_of(k))
    if sent and got and act.link is not None:
        assert readable(act.link.port.fileno())  # the acks are there for the next tick's read
    return health


def test_the_link_comes_up_after_the_first_acks_and_the_emulator_applies_the_levels(
        runner: PtyEmulatorRunner) -> None:
    act = LinkActuator(runner.slave_path, 0.0, reopen_interval_s=REOPEN_S)
    try:
        healths = []
        for k in range(10):
            healths.append(tick(act, runner, k))
            assert runner.emulator.applied == levels_of(k)
        assert healths[0] == LinkHealth(0.0, False, "")  # connecting: nothing heard yet
        assert all(h.ok and h.reason == "" for h in healths[1:])  # the acks of tick 0, read at tick 1
        assert [h.t_s for h in healths] == [t_of(k) for k in range(10)]
        c = act.counters()
        assert (c["sent"], c["acked"], c["nacked"], c["missed_acks"], c["loss_events"], c["reopens"]) == (
            10, 9, 0, 0, 0, 0)  # the tenth ack is read by the next send
        assert c["state"] == "up" and c["url"] == runner.slave_path
        assert runner.emulator.watchdog_state is p.WatchdogState.ACTIVE
    finally:
        act.close(t_of(10))


def test_close_sends_zero_levels_and_closes_the_port(runner: PtyEmulatorRunner) -> None:
    act = LinkActuator(runner.slave_path, 0.0)
    for k in range(4):
        tick(act, runner, k)
    assert runner.emulator.applied == levels_of(3)
    port = act.link.port if act.link is not None else None
    act.close(t_of(4))
    assert act.link is None and port is not None and not port.is_open
    runner.pump(t_of(4))
    assert runner.emulator.applied == ZERO
    assert runner.emulator.counters().rx_ok == 6  # four commands and the two zeros
    assert runner.emulator.watchdog_state is p.WatchdogState.ACTIVE  # zeroed by command, not by the watchdog
    act.close(t_of(5))  # a second close does nothing


def test_a_failed_port_is_reported_then_reopened_after_the_interval_and_comes_back(
        runner: PtyEmulatorRunner) -> None:
    act = LinkActuator(runner.slave_path, 0.0, reopen_interval_s=REOPEN_S)
    try:
        for k in range(6):  # up to t = 0.25 s
            tick(act, runner, k)
        assert act.link is not None
        act.link.port.close()  # the USB adapter goes away under the link
        fail = tick(act, runner, 6)
        assert not fail.ok and fail.t_s == t_of(6)
        assert fail.reason.startswith("write failed:") and "not open" in fail.reason
        assert act.link is None and act.reopens == 0
        down = {k: tick(act, runner, k) for k in range(7, 16)}  # t = 0.35 .. 0.75 s: before the retry
        assert all(h == LinkHealth(t_of(k), False, fail.reason) for k, h in down.items())
        assert act.reopens == 0
        # the firmware, hearing nothing, zeroes on its own 0.5 s after the last command (t = 0.25 s)
        assert runner.emulator.watchdog_trips == 1 and runner.emulator.applied == ZERO
        back = tick(act, runner, 16)  # t = 0.80 s = the failure + reopen_interval_s
        assert act.reopens == 1 and act.link is not None
        assert back == LinkHealth(t_of(16), False, "")  # reopened, connecting
        assert runner.emulator.applied == levels_of(16)
        up = tick(act, runner, 17)
        assert up == LinkHealth(t_of(17), True, "")
        assert runner.emulator.applied == levels_of(17)
        c = act.counters()
        assert c["reopens"] == 1
        assert c["sent"] == 6 + 1 + 2  # the old link's frames, the failed write, the new link's two
    finally:
        act.close(t_of(18))


def test_a_write_that_raises_names_the_failure(runner: PtyEmulatorRunner) -> None:
    act = LinkActuator(runner.slave_path, 0.0, reopen_interval_s=REOPEN_S)
    try:
        for k in range(3):
            tick(act, runner, k)
        assert act.link is not None

        def unplugged(data: bytes) -> int:
            raise serial.SerialException("device unplugged")

        act.link.port.write = unplugged  # type: ignore[method-assign, assignment]
        health = act.send(levels_of(3), t_of(3))
        assert health == LinkHealth(t_of(3), False, "write failed: device unplugged")
        assert act.link is None
        assert act.send(levels_of(4), t_of(4)) == LinkHealth(t_of(4), False, "write failed: device unplugged")
    finally:
        act.close(t_of(5))


def test_a_port_that_is_gone_at_the_retry_is_retried_again_after_the_interval(runner: PtyEmulatorRunner) -> None:
    act = LinkActuator(runner.slave_path, 0.0, reopen_interval_s=REOPEN_S)
    tick(act, runner, 0)
    assert act.link is not None
    act.link.port.close()
    act.send(levels_of(1), t_of(1))
    runner.close()  # the pty disappears: /dev/pts/N no longer exists
    retry = act.send(levels_of(11), t_of(11))  # t = 0.55 s = the failure + reopen_interval_s
    assert not retry.ok and retry.reason.startswith(f"reopening {runner.slave_path}:")
    assert act.reopens == 0 and act.link is None
    assert act._next_try_s == pytest.approx(t_of(11) + REOPEN_S)
    act.close(t_of(12))  # nothing to zero, nothing raised


def test_a_missing_port_raises_link_error_at_construction() -> None:
    with pytest.raises(LinkError, match="/dev/forestnav-no-such-port"):
        LinkActuator("/dev/forestnav-no-such-port", 0.0)


def test_dry_run_prints_one_line_per_change_of_levels_and_supervises_no_link() -> None:
    out = io.StringIO()
    act = DryRunActuator(out)
    sequence = [ZERO, ZERO, TrackLevels(70, 70), TrackLevels(70, 70), TrackLevels(70, -70), ZERO, ZERO]
    results = [act.send(levels, t_of(k)) for k, levels in enumerate(sequence)]
    assert results == [None] * 7
    lines = out.getvalue().splitlines()
    assert lines == [
        "dry-run t=    0.00 s  levels left    0  right    0",
        "dry-run t=    0.10 s  levels left   70  right   70",
        "dry-run t=    0.20 s  levels left   70  right  -70",
        "dry-run t=    0.25 s  levels left    0  right    0",
    ]
    assert act.counters() == {"dry_run": True, "commands": 7, "nonzero_commands": 3}
    act.close(t_of(7))
    assert out.getvalue().count("\n") == 4
