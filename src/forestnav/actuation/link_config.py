"""The serial link's timing, apart from the link (which needs pyserial) so a profile can hold it."""

from __future__ import annotations

from dataclasses import dataclass

from forestnav.actuation import protocol as p
from forestnav.core.errors import ConfigError


@dataclass(frozen=True, slots=True)
class LinkConfig:
    link_timeout_s: float = 0.3  # no frame or no ack of ours for this long -> LOST (3 telemetry periods)
    heartbeat_interval_s: float = 0.1  # a heartbeat goes out when nothing else was sent for this long
    rx_gap_timeout_s: float = p.RX_GAP_TIMEOUT_MS / 1000.0
    baudrate: int = p.BAUD_RATE
    write_timeout_s: float = 0.05  # a blocked write (nobody reading) fails instead of stalling a tick

    def __post_init__(self) -> None:
        for name in ("link_timeout_s", "heartbeat_interval_s", "rx_gap_timeout_s", "write_timeout_s"):
            if not getattr(self, name) > 0.0:
                raise ConfigError(f"link.{name} must be > 0 s, got {getattr(self, name)}")
        if self.heartbeat_interval_s >= self.link_timeout_s:
            raise ConfigError(
                f"link.heartbeat_interval_s ({self.heartbeat_interval_s}) must be below "
                f"link.link_timeout_s ({self.link_timeout_s}) or an idle link would always time out"
            )
