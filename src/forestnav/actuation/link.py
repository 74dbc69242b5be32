"""Host side of the serial link to the microcontroller (protocol in docs/protocol.md).

The navigator calls `send_levels(levels, now_s)` once per tick and stops the machine
when the returned status is not `ok`. Nothing here reads a clock or blocks: reads are
non-blocking (pyserial timeout=0) and every time-based decision uses the `now_s` given.
"""

from __future__ import annotations

import enum
from collections import OrderedDict
from dataclasses import dataclass

import serial

from forestnav.actuation import protocol as p
from forestnav.actuation.link_config import LinkConfig
from forestnav.core.errors import LinkError
from forestnav.core.types import TrackLevels


class LinkState(enum.Enum):
    CONNECTING = "connecting"  # opened, nothing heard yet, still within the timeout
    UP = "up"
    LOST = "lost"


class LinkLostError(LinkError):
    """The microcontroller stopped answering; the machine must be stopped."""

    def __init__(self, reason: str, now_s: float) -> None:
        self.reason = reason
        self.now_s = now_s
        super().__init__(f"serial link lost at t={now_s:.3f} s: {reason}")


@dataclass(frozen=True, slots=True)
class LinkStatus:
    state: LinkState
    reason: str  # empty unless LOST
    now_s: float
    last_rx_age_s: float | None  # since the last valid frame from the microcontroller
    telemetry: p.Telemetry | None  # the latest one received
    telemetry_received: int
    sent: int  # frames written (commands + heartbeats)
    acked: int
    nacked: int  # acknowledged with a non-OK status
    missed_acks: int  # frames overtaken by a later ack, i.e. lost on the way
    loss_events: int
    decoder: p.DecoderCounters  # host-side reject counters for frames from the microcontroller
    mcu_restarts: int = 0  # times the telemetry's uptime went back: the microcontroller rebooted

    @property
    def ok(self) -> bool:
        """True when commands are getting through; CONNECTING is not ok (nothing confirmed yet)."""
        return self.state is LinkState.UP

    @property
    def applied(self) -> TrackLevels | None:
        """Levels the microcontroller reported it is driving, from the latest telemetry."""
        return None if self.telemetry is None else self.telemetry.applied


def uptime_went_back(old_ms: int, new_ms: int) -> bool:
    """The uptime counter ran backwards: a restart, not the 2**32 ms wrap of millis() (49.7 days)."""
    return (new_ms - old_ms) % 2**32 >= 2**31


class SerialLink:
    """Commands out with sequence numbers, acks and telemetry in, link supervision."""

    def __init__(self, port: serial.SerialBase, now_s: float, config: LinkConfig | None = None) -> None:
        self.config = config if config is not None else LinkConfig()
        self._port = port
        self._decoder = p.FrameDecoder(accept=p.MCU_TO_HOST)
        self._start_s = now_s
        self._tx_seq = 0
        self._last_tx_s: float | None = None
        self._last_rx_s: float | None = None
        self._last_byte_s: float | None = None
        self._outstanding: OrderedDict[int, tuple[int, float]] = OrderedDict()  # seq -> (type, sent_s)
        self._telemetry: p.Telemetry | None = None
        self._telemetry_received = 0
        self._write_error: str | None = None  # cleared by the next write that succeeds
        self._read_error: str | None = None
        self._state = LinkState.CONNECTING
        self._reason = ""
        self._sent = 0
        self._acked = 0
        self._nacked = 0
        self._missed = 0
        self._unexpected_acks = 0
        self._invalid_messages = 0
        self._loss_events = 0
        self._mcu_restarts = 0
        self._restart_s: float | None = None  # host time a reboot was seen; LOST for link_timeout_s after
        self._restart_note = ""

    @classmethod
    def open(cls, url: str, now_s: float, config: LinkConfig | None = None) -> SerialLink:
        """Open a device path or any pyserial URL (`loop://`, `socket://host:port`, a pty path)."""
        cfg = config if config is not None else LinkConfig()
        try:
            port = serial.serial_for_url(url, baudrate=cfg.baudrate, timeout=0,
                                         write_timeout=cfg.write_timeout_s)
        except (serial.SerialException, OSError, ValueError) as err:
            raise LinkError(f"cannot open serial port {url!r}: {err}") from err
        return cls(port, now_s, cfg)

    @property
    def port(self) -> serial.SerialBase:
        return self._port

    @property
    def unexpected_acks(self) -> int:
        """Acks for a frame we are not waiting for (already acked, or never sent)."""
        return self._unexpected_acks

    @property
    def invalid_messages(self) -> int:
        return self._invalid_messages

    # ------------------------------------------------------------------ per tick

    def send_levels(self, levels: TrackLevels, now_s: float) -> LinkStatus:
        """Send one track-level command (levels in -255..255, else ValueError) and update health."""
        frame = p.encode_command(levels, self._tx_seq)
        self._write(frame, p.MsgType.COMMAND, now_s)
        return self.poll(now_s)

    def poll(self, now_s: float) -> LinkStatus:
        """Read what arrived, send a heartbeat if the line was idle, and evaluate the link."""
        self._read(now_s)
        if self._last_tx_s is None or now_s - self._last_tx_s >= self.config.heartbeat_interval_s:
            self._write(p.encode_heartbeat(self._tx_seq), p.MsgType.HEARTBEAT, now_s)
        return self.status(now_s)

    def status(self, now_s: float) -> LinkStatus:
        self._evaluate(now_s)
        return LinkStatus(
            state=self._state,
            reason=self._reason,
            now_s=now_s,
            last_rx_age_s=None if self._last_rx_s is None else now_s - self._last_rx_s,
            telemetry=self._telemetry,
            telemetry_received=self._telemetry_received,
            sent=self._sent,
            acked=self._acked,
            nacked=self._nacked,
            missed_acks=self._missed,
            loss_events=self._loss_events,
            decoder=self._decoder.counters,
            mcu_restarts=self._mcu_restarts,
        )

    def require_up(self, now_s: float) -> LinkStatus:
        """Like status(), but raises LinkLostError when the link is lost."""
        st = self.status(now_s)
        if st.state is LinkState.LOST:
            raise LinkLostError(st.reason, now_s)
        return st

    def close(self) -> None:
        self._port.close()

    def __enter__(self) -> SerialLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ internals

    def _write(self, frame: bytes, msg_type: p.MsgType, now_s: float) -> None:
        seq = self._tx_seq
        self._tx_seq = (seq + 1) % p.SEQ_MODULUS
        self._last_tx_s = now_s
        self._sent += 1
        if seq in self._outstanding:  # 256 frames unanswered: the old entry can no longer be matched
            del self._outstanding[seq]
            self._missed += 1
        self._outstanding[seq] = (int(msg_type), now_s)
        try:
            self._port.write(frame)
        except (serial.SerialException, OSError) as err:  # SerialTimeoutException is a SerialException
            self._write_error = f"write failed: {err}"
        else:
            self._write_error = None

    def _read(self, now_s: float) -> None:
        try:
            data = self._port.read(4096)
        except (serial.SerialException, OSError) as err:
            self._read_error = f"read failed: {err}"
            return
        self._read_error = None
        frames: list[p.Frame] = []
        if (self._decoder.has_partial and self._last_byte_s is not None
                and now_s - self._last_byte_s >= self.config.rx_gap_timeout_s):
            frames += self._decoder.flush_partial()
        if data:
            self._last_byte_s = now_s
            frames += self._decoder.feed(data)
        for frame in frames:
            try:
                msg = p.parse_message(frame)
            except p.ProtocolError:
                self._invalid_messages += 1  # CRC-valid but meaningless (unknown status or state id)
                continue
            self._last_rx_s = now_s
            if isinstance(msg, p.Ack):
                self._on_ack(msg)
            elif isinstance(msg, p.Telemetry):
                if self._telemetry is not None and uptime_went_back(self._telemetry.uptime_ms, msg.uptime_ms):
                    self._on_restart(self._telemetry.uptime_ms, msg.uptime_ms, now_s)
                self._telemetry = msg
                self._telemetry_received += 1

    def _on_ack(self, ack: p.Ack) -> None:
        entry = self._outstanding.get(ack.acked_seq)
        if entry is None or entry[0] != ack.acked_type:
            self._unexpected_acks += 1
            return
        # the firmware answers in order, so anything sent before this frame is lost
        while True:
            seq, _ = self._outstanding.popitem(last=False)
            if seq == ack.acked_seq:
                break
            self._missed += 1
        if ack.status is p.AckStatus.OK:
            self._acked += 1
        else:
            self._nacked += 1

    def _on_restart(self, old_ms: int, new_ms: int, now_s: float) -> None:
        # A reboot (brown-out, the AVR watchdog) mid-run is a fault even though commands go through
        # again at once: report it and hold the link LOST for a timeout so the machine stops and
        # the navigator restarts from rest instead of carrying on as if nothing happened.
        self._mcu_restarts += 1
        self._restart_s = now_s
        self._restart_note = f"microcontroller restarted (uptime {old_ms} ms, then {new_ms} ms)"
        self._decoder.reset_sequence()  # its frame numbering starts again at 0

    def _evaluate(self, now_s: float) -> None:
        timeout = self.config.link_timeout_s
        reason = ""
        if self._write_error is not None or self._read_error is not None:
            reason = self._write_error or self._read_error or ""
        elif self._restart_s is not None and now_s - self._restart_s < timeout:
            reason = self._restart_note
        elif self._last_rx_s is None:
            if now_s - self._start_s >= timeout:
                reason = f"no frame from the microcontroller {now_s - self._start_s:.3f} s after opening"
        elif now_s - self._last_rx_s >= timeout:
            reason = f"no frame from the microcontroller for {now_s - self._last_rx_s:.3f} s"
        elif self._outstanding:
            seq, (_, sent_s) = next(iter(self._outstanding.items()))
            if now_s - sent_s >= timeout:
                reason = f"frame seq {seq} sent {now_s - sent_s:.3f} s ago is not acknowledged"
        if reason:
            if self._state is not LinkState.LOST:
                self._loss_events += 1
                self._decoder.reset_sequence()  # the microcontroller may reboot and restart at 0
            self._state = LinkState.LOST
            self._reason = reason
        elif self._last_rx_s is not None:
            self._state = LinkState.UP
            self._reason = ""
