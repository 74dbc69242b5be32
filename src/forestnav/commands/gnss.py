"""`forestnav gnss FILE --format nmea|sbp [--json]`: what a receiver recording holds, decoded by the drivers.

Prints fixes by mode, the fix rate and gaps, heading sentences and the input the driver
rejected, by reason. Times are the receiver's own: NMEA time of day (continued across
midnight) and SBP GPS time of week, in seconds.

- ``rate_hz`` is 1 / the median of the positive intervals between consecutive fixes (null
  with fewer than two fixes).
- A gap is an interval between consecutive fixes longer than GAP_FACTOR (1.5) times that
  median period, so one missed epoch is already a gap while jitter of up to half a period
  is not; each is ``{"from_s", "to_s", "duration_s"}``. An interval that goes backwards (a
  receiver restart, a week rollover) is counted in ``time_steps_back``, not a gap.

With ``--json`` the last stdout line is one JSON object: ``fixes, by_mode, rate_hz, gaps,
headings, rejected, positions`` ([t_s, lat, lon, mode_label] per fix), plus ``imu``,
``mag``, ``garbage_bytes`` for SBP and ``ignored`` for NMEA. The file must be a regular
file (a FIFO or a device could block or never end); one that decodes to nothing is refused.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import stat
import statistics
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from forestnav.core.errors import ForestnavError
from forestnav.core.types import FixMode, GnssFix, GnssHeading, Imu, MagField, Measurement

NAME = "gnss"
HELP = "summarise a GNSS receiver recording (NMEA or SBP): fixes by mode, rate, gaps, headings, rejects"
FORMATS = ("nmea", "sbp")
GAP_FACTOR = 1.5  # an interval longer than this many median periods is a gap
DIGITS = 6  # rate (Hz) and gap durations (s) are rounded to this many decimals: receiver clocks tick in ms
CHUNK_BYTES = 1 << 16


class RecordingError(ForestnavError):
    """The recording is missing, not a regular file, unreadable, of an unknown format, or holds nothing."""


@dataclass
class Decoded:
    """Everything the drivers made of one recording."""

    fixes: list[GnssFix] = field(default_factory=list)
    headings: list[GnssHeading] = field(default_factory=list)
    imu: int = 0
    mag: int = 0
    rejected: dict[str, int] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)
    size_bytes: int = 0


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", type=Path, help="recorded receiver output (raw bytes as the receiver sent them)")
    p.add_argument("--format", required=True, help="nmea (NMEA 0183 text) or sbp (Swift Binary Protocol)")
    p.add_argument("--json", action="store_true", help="end with the summary as one JSON line")


def decode_file(path: Path, fmt: str) -> Decoded:
    """Read a regular file in chunks through the format's driver (receiver-time stamps)."""
    from forestnav.drivers.nmea import NmeaParser
    from forestnav.drivers.sbp import SbpParser

    if fmt not in FORMATS:
        raise RecordingError(f"{path}: unknown format {fmt!r}; known: {', '.join(FORMATS)}")
    parser: NmeaParser | SbpParser = NmeaParser() if fmt == "nmea" else SbpParser()
    out = Decoded()
    fd = _open_regular(path)
    with os.fdopen(fd, "rb") as f:
        while True:
            try:
                chunk = f.read(CHUNK_BYTES)
            except OSError as err:
                raise RecordingError(f"{path}: cannot read: {err.strerror or err}") from None
            if not chunk:
                break
            out.size_bytes += len(chunk)
            _collect(out, parser.feed(chunk))
    out.rejected = dict(sorted(parser.rejected.items()))
    if isinstance(parser, NmeaParser):
        out.extra = {"ignored": dict(sorted(parser.ignored.items())), "heading_duplicates": parser.heading_duplicates}
    else:
        out.extra = {"imu": out.imu, "mag": out.mag, "garbage_bytes": parser.garbage_bytes}
    if not (out.fixes or out.headings or out.imu or out.mag):
        what = "no NMEA fix or heading" if fmt == "nmea" else "no SBP position, IMU or magnetometer message"
        rejected = f" (rejected: {_counts_text(out.rejected)})" if out.rejected else ""
        raise RecordingError(f"{path}: {what} in {out.size_bytes} bytes{rejected}; is --format {fmt} right?")
    return out


def _open_regular(path: Path) -> int:
    """Open for reading without blocking on a FIFO, then refuse anything that is not a regular file."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except FileNotFoundError:
        raise RecordingError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise RecordingError(f"{path}: is a directory, not a recording") from None
    except OSError as err:
        raise RecordingError(f"{path}: cannot open: {err.strerror or err}") from None
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        kinds = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"))
        kind = next((name for test, name in kinds if test(mode)), "a device or socket")
        raise RecordingError(f"{path}: is {kind}, not a regular file; record the stream to a file first")
    os.set_blocking(fd, True)
    return fd


def _collect(out: Decoded, measurements: list[Measurement]) -> None:
    for m in measurements:
        if isinstance(m, GnssFix):
            out.fixes.append(m)
        elif isinstance(m, GnssHeading):
            out.headings.append(m)
        elif isinstance(m, Imu):
            out.imu += 1
        elif isinstance(m, MagField):
            out.mag += 1


def timing(times_s: list[float]) -> tuple[float | None, list[dict[str, float]], int]:
    """(median fix rate in Hz, gaps longer than GAP_FACTOR median periods, intervals that went backwards)."""
    diffs = [b - a for a, b in itertools.pairwise(times_s)]
    forward = [d for d in diffs if d > 0.0]
    if not forward:
        return None, [], sum(d < 0.0 for d in diffs)
    period = statistics.median(forward)
    gaps = [
        {"from_s": a, "to_s": b, "duration_s": round(b - a, DIGITS)}
        for a, b in itertools.pairwise(times_s)
        if b - a > GAP_FACTOR * period
    ]
    return round(1.0 / period, DIGITS), gaps, sum(d < 0.0 for d in diffs)


def summary(decoded: Decoded) -> dict[str, Any]:
    by_mode = Counter(f.mode.label for f in decoded.fixes)
    rate_hz, gaps, back = timing([f.t_s for f in decoded.fixes])
    return {
        "fixes": len(decoded.fixes),
        "by_mode": {m.label: by_mode[m.label] for m in sorted(FixMode, reverse=True) if by_mode[m.label]},
        "rate_hz": rate_hz,
        "gaps": gaps,
        "headings": len(decoded.headings),
        "rejected": decoded.rejected,
        "positions": [[f.t_s, f.lat_deg, f.lon_deg, f.mode.label] for f in decoded.fixes],
        "time_steps_back": back,
        **decoded.extra,
    }


def _counts_text(counts: dict[str, int]) -> str:
    return ", ".join(f"{k} {v}" for k, v in sorted(counts.items(), key=lambda kv: (-kv[1], kv[0])))


def human(path: Path, fmt: str, s: dict[str, Any]) -> list[str]:
    lines = [f"{path} ({fmt}, {s['fixes']} fixes)"]
    if s["fixes"]:
        t0, t1 = s["positions"][0][0], s["positions"][-1][0]
        rate = f"{s['rate_hz']:.3g} Hz (median)" if s["rate_hz"] is not None else "no rate (one fix)"
        lines.append(f"  fixes: {_counts_text(s['by_mode'])}; {rate}; receiver time {t0:.2f} .. {t1:.2f} s")
    if s["gaps"]:
        shown = ", ".join(f"{g['from_s']:.2f} -> {g['to_s']:.2f} s ({g['duration_s']:.2f} s)" for g in s["gaps"][:5])
        more = f" and {len(s['gaps']) - 5} more" if len(s["gaps"]) > 5 else ""
        lines.append(f"  gaps (> {GAP_FACTOR} median periods): {len(s['gaps'])}: {shown}{more}")
    elif s["fixes"] > 1:
        lines.append(f"  gaps (> {GAP_FACTOR} median periods): none")
    if s["time_steps_back"]:
        lines.append(f"  receiver time stepped back {s['time_steps_back']} times")
    if fmt == "nmea":
        dup = f" (+{s['heading_duplicates']} repeated by a second sentence)" if s["heading_duplicates"] else ""
        lines.append(f"  headings (HDT/THS): {s['headings']}{dup}")
        if s["ignored"]:
            lines.append(f"  other sentences (not used): {_counts_text(s['ignored'])}")
    else:
        lines.append(f"  imu samples: {s['imu']}, magnetometer samples: {s['mag']}")
    lines.append(f"  rejected: {_counts_text(s['rejected']) if s['rejected'] else 'none'}")
    return lines


def run(args: argparse.Namespace) -> int:
    fmt = str(args.format).lower()
    decoded = decode_file(args.file, fmt)
    s = summary(decoded)
    for line in human(args.file, fmt, s):
        print(line)
    if args.json:
        print(json.dumps(s))
    return 0
