"""Host link against the firmware emulator over a real pty pair, with a simulated clock.

Real time only bounds how long we wait for bytes to cross the pty; no assertion is
about wall-clock durations.
"""

from __future__ import annotations

import contextlib
import os
import re
import select
from collections.abc import Callable, Iterator

import pytest

from forestnav.actuation import protocol as p
from forestnav.actuation.emulator import FirmwareEmulator, PtyEmulatorRunner
from forestnav.actuation.link import LinkConfig, LinkLostError, LinkState, LinkStatus, SerialLink
from forestnav.core.errors import ConfigError, LinkError
from forestnav.core.types import TrackLevels

pytestmark = pytest.mark.skipif(not hasattr(os, "openpty"), reason="needs a pty")

TICK_S = 0.05  # 20 Hz control loop
QUIET_S = 0.02  # real time with no bytes moving after which an exchange is over


def t_of(i: int) -> float:
    return i * 50 / 1000.0


def levels_of(i: int) -> TrackLevels:
    return TrackLevels(70 + i % 30, -(85 + i % 15))


@pytest.fixture
def pair() -> Iterator[tuple[SerialLink, PtyEmulatorRunner]]:
    runner = PtyEmulatorRunner(FirmwareEmulator())
    link = SerialLink.open(runner.slave_path, now_s=0.0)
    try:
        yield link, runner
    finally:
        link.close()
        runner.close()


def settle(link: SerialLink, now_s: float, pump: Callable[[float], object], mcu_fd: int | None) -> LinkStatus:
    """Move bytes both ways at a fixed simulated time until the pty stays quiet."""
    host_fd = link.port.fileno()
    for _ in range(200):
        fds = [host_fd] if mcu_fd is None else [host_fd, mcu_fd]
        ready, _, _ = select.select(fds, [], [], QUIET_S)
        if not ready:
            break
        if mcu_fd in ready:
            pump(now_s)
        if host_fd in ready:
            link.poll(now_s)
    return link.status(now_s)


def tick(link: SerialLink, runner: PtyEmulatorRunner, i: int) -> LinkStatus:
    link.send_levels(levels_of(i), t_of(i))
    if runner.answering:
        return settle(link, t_of(i), runner.pump, runner.master_fd)
    runner.emulator.step(t_of(i))  # the firmware still runs; only the cable is cut
    return settle(link, t_of(i), runner.pump, None)


def test_host_and_emulator_exchange_commands_acks_and_telemetry_over_a_pty(
        pair: tuple[SerialLink, PtyEmulatorRunner]) -> None:
    link, runner = pair
    statuses = [tick(link, runner, i) for i in range(41)]  # 0.00 .. 2.00 s
    st = statuses[-1]
    assert all(s.state is LinkState.UP for s in statuses)
    assert st.sent == 41 and st.acked == 41 and st.missed_acks == 0 and st.nacked == 0
    assert link.unexpected_acks == 0
    assert st.telemetry_received == 20
    assert st.decoder.rejected == 0 and st.decoder.discarded_bytes == 0
    assert runner.emulator.applied == levels_of(40)
    assert st.telemetry is not None
    assert st.applied == levels_of(40)
    assert st.telemetry.uptime_ms == 2000
    assert st.telemetry.last_command_seq == 40
    assert st.telemetry.counters.rx_ok == 41
    assert st.telemetry.watchdog is p.WatchdogState.ACTIVE


def test_host_reports_link_loss_when_the_emulator_stops_answering(
        pair: tuple[SerialLink, PtyEmulatorRunner]) -> None:
    link, runner = pair
    for i in range(21):  # answered up to t = 1.00 s
        assert tick(link, runner, i).ok
    runner.answering = False
    states = {i: tick(link, runner, i) for i in range(21, 32)}
    assert states[25].state is LinkState.UP  # 0.25 s of silence
    assert states[26].state is LinkState.LOST  # 0.30 s = link_timeout_s
    assert "no frame from the microcontroller" in states[26].reason
    assert states[26].loss_events == 1
    with pytest.raises(LinkLostError, match=re.escape("link lost at t=1.300")):
        link.require_up(t_of(26))
    # the firmware on the other side of the cut cable zeroes on its own 0.5 s after the last command
    assert states[29].state is LinkState.LOST
    assert runner.emulator.watchdog_state is p.WatchdogState.TRIPPED
    assert runner.emulator.applied == TrackLevels(0, 0)


def test_link_comes_back_up_when_answers_resume(pair: tuple[SerialLink, PtyEmulatorRunner]) -> None:
    link, runner = pair
    for i in range(11):
        tick(link, runner, i)
    runner.answering = False
    for i in range(11, 21):
        tick(link, runner, i)
    assert link.status(t_of(20)).state is LinkState.LOST
    runner.answering = True
    st = tick(link, runner, 21)
    assert st.state is LinkState.UP
    assert st.loss_events == 1
    assert runner.emulator.applied == levels_of(21)


def test_link_is_lost_when_telemetry_arrives_but_commands_are_not_acknowledged(
        pair: tuple[SerialLink, PtyEmulatorRunner]) -> None:
    link, runner = pair
    emu = runner.emulator

    def deaf_pump(now_s: float) -> None:  # the MCU's receive line is broken, its transmit works
        with contextlib.suppress(BlockingIOError):
            os.read(runner.master_fd, 4096)
        os.write(runner.master_fd, emu.step(now_s))

    states = []
    for i in range(8):
        link.send_levels(levels_of(i), t_of(i))
        deaf_pump(t_of(i))
        states.append(settle(link, t_of(i), deaf_pump, runner.master_fd))
    assert states[2].state is LinkState.UP  # telemetry at 0.1 s, oldest unacked 0.1 s old
    assert states[5].state is LinkState.UP
    assert states[6].state is LinkState.LOST  # command seq 0 unacknowledged for 0.3 s
    assert states[6].reason == "frame seq 0 sent 0.300 s ago is not acknowledged"
    assert states[6].telemetry_received == 3
    assert states[6].acked == 0


def test_corrupted_commands_on_the_wire_are_counted_by_both_ends(
        pair: tuple[SerialLink, PtyEmulatorRunner]) -> None:
    link, runner = pair
    emu = runner.emulator
    hit = {3, 13, 23, 33}

    for i in range(41):
        link.send_levels(levels_of(i), t_of(i))
        data = bytearray()
        for _ in range(50):  # one command frame per tick (no heartbeats at 20 Hz); bounded wait
            if len(data) >= 11:
                break
            select.select([runner.master_fd], [], [], 0.1)
            with contextlib.suppress(BlockingIOError):
                data += os.read(runner.master_fd, 4096)
        assert len(data) == 11
        if i in hit:
            data[6] ^= 0x40  # one payload bit flipped in the cable
        os.write(runner.master_fd, emu.feed(bytes(data), t_of(i)))
        settle(link, t_of(i), runner.pump, runner.master_fd)

    st = link.status(t_of(40))
    assert st.state is LinkState.UP
    assert st.sent == 41 and st.acked == 37 and st.missed_acks == 4
    assert emu.counters().bad_crc == 4 and emu.counters().rx_ok == 37
    assert st.telemetry is not None and st.telemetry.counters.bad_crc == 4


def test_loopback_url_hears_only_its_own_frames_and_never_comes_up() -> None:
    link = SerialLink.open("loop://", now_s=0.0)
    try:
        statuses = [link.send_levels(levels_of(i), t_of(i)) for i in range(7)]
    finally:
        link.close()
    assert statuses[0].state is LinkState.CONNECTING
    assert statuses[5].state is LinkState.CONNECTING
    assert statuses[6].state is LinkState.LOST
    assert statuses[6].reason == "no frame from the microcontroller 0.300 s after opening"
    # every echoed command is CRC-valid but of the host's own direction
    assert statuses[6].decoder.unknown_type == 7
    assert not statuses[6].ok


def test_heartbeat_is_sent_when_no_command_went_out_for_the_interval(
        pair: tuple[SerialLink, PtyEmulatorRunner]) -> None:
    link, runner = pair
    link.send_levels(TrackLevels(0, 0), 0.0)
    settle(link, 0.0, runner.pump, runner.master_fd)
    for t in (0.05, 0.1, 0.15, 0.2):
        link.poll(t)
        settle(link, t, runner.pump, runner.master_fd)
    st = link.status(0.2)
    assert st.sent == 3  # command at 0.0, heartbeats at 0.1 and 0.2
    assert st.acked == 3
    assert st.state is LinkState.UP
    assert runner.emulator.counters().rx_ok == 3


def test_opening_a_missing_port_raises_link_error() -> None:
    with pytest.raises(LinkError, match="cannot open serial port '/nonexistent/ttyACM9'"):
        SerialLink.open("/nonexistent/ttyACM9", now_s=0.0)


def test_link_config_rejects_heartbeat_slower_than_timeout() -> None:
    with pytest.raises(ConfigError, match="heartbeat_interval_s"):
        LinkConfig(link_timeout_s=0.2, heartbeat_interval_s=0.2)
    with pytest.raises(ConfigError, match=re.escape("link.link_timeout_s must be > 0")):
        LinkConfig(link_timeout_s=0.0)


def test_a_microcontroller_reboot_mid_run_is_reported_and_holds_the_link_lost_for_a_timeout(
        pair: tuple[SerialLink, PtyEmulatorRunner]) -> None:
    link, runner = pair
    for i in range(41):  # up to t = 2.00 s, uptime 2000 ms
        assert tick(link, runner, i).ok
    runner.emulator = FirmwareEmulator()  # brown-out or the AVR watchdog: it boots again at 2.05 s
    states = {i: tick(link, runner, i) for i in range(41, 60)}
    # its first frames carry sequence numbers the host has seen: rejected until the numbering catches up
    assert states[46].state is LinkState.UP and states[46].decoder.out_of_order == 8
    first = states[47]  # 2.35 s: the first telemetry accepted says 300 ms of uptime
    assert first.state is LinkState.LOST and first.mcu_restarts == 1
    assert first.reason == "microcontroller restarted (uptime 2000 ms, then 300 ms)"
    assert all(states[i].state is LinkState.LOST for i in range(47, 53))  # held for link_timeout_s
    assert all(states[i].state is LinkState.UP for i in range(54, 60))
    assert states[59].mcu_restarts == 1 and states[59].loss_events == 1
    assert runner.emulator.applied == levels_of(59)


@pytest.mark.parametrize(
    ("old_ms", "new_ms", "restarted"),
    [(100_000, 50, True), (2000, 300, True), (2000, 2100, False), (2000, 2000, False),
     (2**32 - 10, 5, False),  # millis() wrapped after 49.7 days
     (5, 2**32 - 10, True)],
)
def test_uptime_going_back_is_a_restart_but_the_millis_wrap_is_not(old_ms: int, new_ms: int, restarted: bool) -> None:
    from forestnav.actuation.link import uptime_went_back

    assert uptime_went_back(old_ms, new_ms) is restarted
