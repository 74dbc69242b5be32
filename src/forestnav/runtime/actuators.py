"""The machine's actuator for the control loop: levels to the microcontroller over the serial link.

`LinkActuator` sends one command per tick through `SerialLink` and returns its health, which the
loop feeds to the next tick; a port that fails (a USB adapter unplugged) is closed and reopened
every `reopen_interval_s`, and while it is away the health says so (the machine is held by the
link-loss stop). `DryRunActuator` opens nothing: the levels are only printed when they change and
recorded, for a first run at the desk with the real receiver.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from typing import TextIO

from forestnav.actuation.link import LinkConfig, LinkStatus, SerialLink
from forestnav.core.errors import LinkError
from forestnav.core.types import LinkHealth, TrackLevels

ZERO = TrackLevels(0, 0)


class LinkActuator:
    def __init__(
        self,
        url: str,
        now_s: float,
        config: LinkConfig | None = None,
        *,
        reopen_interval_s: float = 0.5,
        opener: Callable[[str, float, LinkConfig | None], SerialLink] | None = None,
    ) -> None:
        self.url = url
        self.config = config
        self.reopen_interval_s = reopen_interval_s
        self._open = opener or (lambda u, t, c: SerialLink.open(u, t, c))
        self.link: SerialLink | None = self._open(url, now_s, config)  # a missing port is an error now
        self.last_status: LinkStatus | None = None
        self.reopens = 0
        self._next_try_s = 0.0
        self._last_reason = ""
        self._totals = {"sent": 0, "acked": 0, "nacked": 0, "missed_acks": 0, "loss_events": 0, "mcu_restarts": 0}

    def send(self, levels: TrackLevels, now_s: float) -> LinkHealth:
        if self.link is None and now_s >= self._next_try_s:
            self._reopen(now_s)
        if self.link is None:
            return LinkHealth(now_s, False, self._last_reason)
        try:
            status = self.link.send_levels(levels, now_s)
        except (LinkError, OSError) as err:
            return self._failed(now_s, f"serial port failed: {err}")
        self.last_status = status
        if not status.ok and status.reason.startswith(("write failed", "read failed")):
            return self._failed(now_s, status.reason)
        return LinkHealth(now_s, status.ok, status.reason)

    def counters(self) -> dict[str, object]:
        out: dict[str, object] = dict(self._totals)
        st = self.last_status
        if st is not None:
            for k in self._totals:
                out[k] = self._totals[k] + getattr(st, k)
            out["state"] = st.state.value
            out["telemetry_received"] = st.telemetry_received
            tel = st.telemetry
            if tel is not None:
                out["mcu_watchdog_trips"] = tel.counters.watchdog_trips
                out["mcu_bad_crc"] = tel.counters.bad_crc
        out["reopens"] = self.reopens
        out["url"] = self.url
        return out

    def close(self, now_s: float) -> None:
        """Zero the levels (twice: one frame may be lost) and close; the firmware's watchdog covers the rest."""
        if self.link is None:
            return
        for _ in range(2):
            try:
                self.link.send_levels(ZERO, now_s)
            except (LinkError, OSError, ValueError):
                break
        self.link.close()
        self.link = None

    def _failed(self, now_s: float, reason: str) -> LinkHealth:
        self._last_reason = reason
        self._fold_counters()
        if self.link is not None:
            with contextlib.suppress(OSError):
                self.link.close()
        self.link = None
        self._next_try_s = now_s + self.reopen_interval_s
        return LinkHealth(now_s, False, reason)

    def _fold_counters(self) -> None:
        st = self.last_status
        if st is not None:
            for k in self._totals:
                self._totals[k] += getattr(st, k)
        self.last_status = None

    def _reopen(self, now_s: float) -> None:
        try:
            self.link = self._open(self.url, now_s, self.config)
        except LinkError as err:
            self._last_reason = f"reopening {self.url}: {err}"
            self._next_try_s = now_s + self.reopen_interval_s
            return
        self.reopens += 1


class DryRunActuator:
    """No link: levels are printed when they change (and recorded by the loop's sinks)."""

    def __init__(self, out: TextIO) -> None:
        self.out = out
        self._last: TrackLevels | None = None
        self.commands = 0
        self.nonzero = 0

    def send(self, levels: TrackLevels, now_s: float) -> LinkHealth | None:
        self.commands += 1
        self.nonzero += levels != ZERO
        if levels != self._last:
            self._last = levels
            self.out.write(f"dry-run t={now_s:8.2f} s  levels left {levels.left:4d}  right {levels.right:4d}\n")
            self.out.flush()
        return None

    def counters(self) -> dict[str, object]:
        return {"dry_run": True, "commands": self.commands, "nonzero_commands": self.nonzero}

    def close(self, now_s: float) -> None:
        pass
