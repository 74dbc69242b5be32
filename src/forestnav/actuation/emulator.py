"""Python emulator of firmware/forestnav_mcu/forestnav_mcu.ino.

Same protocol, same constants, same loop order as the sketch (read serial, then the
watchdog, then periodic telemetry), with time passed in. Time is kept in integer
milliseconds because the firmware only has millis(); that also keeps the 500 ms
comparison free of floating-point edge cases.
"""

from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass

from forestnav.actuation import protocol as p
from forestnav.core.types import TrackLevels

ZERO_LEVELS = TrackLevels(0, 0)


def to_ms(now_s: float) -> int:
    return round(now_s * 1000.0)


@dataclass(frozen=True, slots=True)
class TrackPins:
    """What the sketch writes to one track's pins: PWM duty 0..255 and direction (True = forward)."""

    pwm: int
    forward: bool


def levels_to_pins(level: int) -> TrackPins:
    return TrackPins(abs(level), level >= 0)


class FirmwareEmulator:
    """The microcontroller: commands in, PWM out, acks and telemetry back."""

    def __init__(
        self,
        watchdog_timeout_ms: int = p.WATCHDOG_TIMEOUT_MS,
        telemetry_period_ms: int = p.TELEMETRY_PERIOD_MS,
        rx_gap_timeout_ms: int = p.RX_GAP_TIMEOUT_MS,
    ) -> None:
        self.watchdog_timeout_ms = watchdog_timeout_ms
        self.telemetry_period_ms = telemetry_period_ms
        self.rx_gap_timeout_ms = rx_gap_timeout_ms
        self._decoder = p.FrameDecoder(accept=p.HOST_TO_MCU)
        self._applied = ZERO_LEVELS
        self._state = p.WatchdogState.IDLE
        self._boot_ms: int | None = None
        self._last_cmd_ms: int | None = None
        self._last_frame_ms: int | None = None
        self._last_byte_ms: int | None = None
        self._last_telemetry_ms: int | None = None
        self._last_cmd_seq = 0
        self._tx_seq = 0
        self._range_rejects = 0
        self._watchdog_trips = 0

    # ------------------------------------------------------------------ observed state

    @property
    def applied(self) -> TrackLevels:
        return self._applied

    @property
    def left_pins(self) -> TrackPins:
        return levels_to_pins(self._applied.left)

    @property
    def right_pins(self) -> TrackPins:
        return levels_to_pins(self._applied.right)

    @property
    def watchdog_state(self) -> p.WatchdogState:
        return self._state

    @property
    def watchdog_trips(self) -> int:
        return self._watchdog_trips

    @property
    def last_command_ms(self) -> int | None:
        """The emulator clock's time of the last command applied (None before the first)."""
        return self._last_cmd_ms

    @property
    def decoder_counters(self) -> p.DecoderCounters:
        return self._decoder.counters

    def counters(self) -> p.McuCounters:
        c = self._decoder.counters
        return p.McuCounters(
            rx_ok=c.frames,
            bad_crc=c.bad_crc,
            oversize=c.oversize,
            truncated=c.truncated,
            out_of_order=c.out_of_order,
            bad_payload=c.unknown_type + c.bad_length + self._range_rejects,
            watchdog_trips=self._watchdog_trips,
        )

    # ------------------------------------------------------------------ the loop

    def feed(self, data: bytes, now_s: float) -> bytes:
        """Bytes arrived at now_s; returns what the firmware sends back (acks, then due telemetry)."""
        now_ms = to_ms(now_s)
        self._start(now_ms)
        out = bytearray()
        if data:
            if (self._last_byte_ms is not None and self._decoder.has_partial
                    and now_ms - self._last_byte_ms >= self.rx_gap_timeout_ms):
                out += self._handle(self._decoder.flush_partial(), now_ms)
            self._last_byte_ms = now_ms
            out += self._handle(self._decoder.feed(data), now_ms)
        out += self.step(now_s)
        return bytes(out)

    def step(self, now_s: float) -> bytes:
        """Advance the clock: inter-byte gap, output watchdog, sequence window, telemetry."""
        now_ms = to_ms(now_s)
        self._start(now_ms)
        out = bytearray()
        if (self._decoder.has_partial and self._last_byte_ms is not None
                and now_ms - self._last_byte_ms >= self.rx_gap_timeout_ms):
            out += self._handle(self._decoder.flush_partial(), now_ms)
        if (self._state is p.WatchdogState.ACTIVE and self._last_cmd_ms is not None
                and now_ms - self._last_cmd_ms >= self.watchdog_timeout_ms):
            self._applied = ZERO_LEVELS
            self._state = p.WatchdogState.TRIPPED
            self._watchdog_trips += 1
            out += self._telemetry(now_ms)  # tell the host at once, not at the next period
        if self._last_frame_ms is not None and now_ms - self._last_frame_ms >= self.watchdog_timeout_ms:
            self._decoder.reset_sequence()  # a silent host may have restarted with a new sequence
            self._last_frame_ms = None
        assert self._last_telemetry_ms is not None
        if now_ms - self._last_telemetry_ms >= self.telemetry_period_ms:
            out += self._telemetry(now_ms)
        return bytes(out)

    # ------------------------------------------------------------------ internals

    def _start(self, now_ms: int) -> None:
        if self._boot_ms is None:
            self._boot_ms = now_ms
            self._last_telemetry_ms = now_ms

    def _next_seq(self) -> int:
        seq = self._tx_seq
        self._tx_seq = (self._tx_seq + 1) % p.SEQ_MODULUS
        return seq

    def _handle(self, frames: list[p.Frame], now_ms: int) -> bytes:
        out = bytearray()
        for frame in frames:
            self._last_frame_ms = now_ms
            status = p.AckStatus.OK
            if frame.msg_type is p.MsgType.COMMAND:
                try:
                    msg = p.parse_message(frame)
                except p.ProtocolError:
                    status = p.AckStatus.LEVEL_OUT_OF_RANGE
                    self._range_rejects += 1
                else:
                    assert isinstance(msg, p.Command)
                    self._applied = msg.levels
                    self._state = p.WatchdogState.ACTIVE
                    self._last_cmd_ms = now_ms
                    self._last_cmd_seq = frame.seq
            out += p.encode_ack(p.Ack(frame.seq, int(frame.msg_type), status), self._next_seq())
        return bytes(out)

    def _telemetry(self, now_ms: int) -> bytes:
        assert self._boot_ms is not None
        self._last_telemetry_ms = now_ms
        age = 0xFFFF if self._last_cmd_ms is None else min(now_ms - self._last_cmd_ms, 0xFFFF)
        tel = p.Telemetry(self._applied, self._state, self._last_cmd_seq, now_ms - self._boot_ms, age,
                          self.counters())
        return p.encode_telemetry(tel, self._next_seq())


class PtyEmulatorRunner:
    """Pumps a FirmwareEmulator over the master end of a pty with a simulated clock.

    The host opens the slave end (`slave_path`) with pyserial like a real /dev/ttyACM0.
    """

    def __init__(self, emulator: FirmwareEmulator | None = None) -> None:
        import tty

        self.emulator = emulator if emulator is not None else FirmwareEmulator()
        self.master_fd, self._slave_fd = os.openpty()
        tty.setraw(self._slave_fd)  # no echo or newline translation before pyserial configures it
        os.set_blocking(self.master_fd, False)
        self.slave_path = os.ttyname(self._slave_fd)
        self._tx_pending = bytearray()
        self.answering = True  # False: the firmware hangs (reads nothing, sends nothing)

    def pump(self, now_s: float) -> int:
        """Read whatever the host wrote, run the emulator at now_s, write its answer; returns bytes read."""
        if not self.answering:
            return 0
        data = bytearray()
        while True:
            try:
                chunk = os.read(self.master_fd, 4096)
            except BlockingIOError:
                break
            if not chunk:
                break
            data += chunk
        self._tx_pending += self.emulator.feed(bytes(data), now_s)
        while self._tx_pending:
            try:
                n = os.write(self.master_fd, self._tx_pending)
            except BlockingIOError:
                break  # the host is not reading: keep the rest for the next pump, like a UART FIFO
            del self._tx_pending[:n]
        return len(data)

    def close(self) -> None:
        for fd in (self.master_fd, self._slave_fd):
            with contextlib.suppress(OSError):
                os.close(fd)

    def __enter__(self) -> PtyEmulatorRunner:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
