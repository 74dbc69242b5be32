"""NMEA 0183 receiver driver: GGA (+ RMC, VTG, GST) -> GnssFix, HDT and THS -> GnssHeading, with pynmea2.

One GnssFix per GGA (the sentence that carries the fix quality); RMC and VTG of the same
epoch add speed and course over ground, GST adds the receiver's own position sigma. The
parser is incremental and never raises on bad input: garbage, truncated lines and bad
checksums are skipped and counted by reason, as gpsd's packet layer does.

GGA quality indicator -> FixMode: 4 RTK fixed, 5 RTK float, 2 DGPS (and 9 SBAS, which
gpsd also reports as DGPS), 1 and 6 (dead reckoning) single, 0 no fix. A GGA that claims a
fix from zero satellites in use is a coasting position, not a fix (gpsd drops it too).

Dual-antenna heading (NMEA 0183 v4.10): ``$--HDT,heading,T`` (true heading, no validity
flag) and ``$--THS,heading,mode`` (mode A autonomous, E estimated, M manual, S simulator,
V not valid; only A gives a heading). pynmea2 does not know THS, so it is read here. Neither
sentence carries a time: a heading is stamped with the caller's t_s, or with the receiver
time of the last timed sentence (GGA, RMC, GST). Receivers that send both print the same
heading twice per epoch; the second of such a pair is one measurement repeated, so it is
counted (``heading_duplicates``) but not emitted, and an HDT that repeats a THS marked not
valid is rejected with it.
"""

from __future__ import annotations

import math
from collections import Counter

import pynmea2

from forestnav.core.angles import compass_to_enu_yaw
from forestnav.core.types import FixMode, GnssFix, GnssHeading, Measurement

KNOT_MPS = 1852.0 / 3600.0
MAX_LINE_BYTES = 1024  # a line longer than this without a newline is garbage, not NMEA (82 by the standard)
DAY_S = 86400.0
THS_VALID_MODE = "A"  # autonomous; E, M, S and V are estimates, operator input, simulation or invalid
THS_MODES = frozenset("AEMSV")

GGA_QUALITY = {
    0: FixMode.NONE,
    1: FixMode.SINGLE,
    2: FixMode.DGPS,
    4: FixMode.RTK_FIXED,
    5: FixMode.RTK_FLOAT,
    6: FixMode.SINGLE,
    9: FixMode.DGPS,
}
# 1-sigma horizontal error per mode at HDOP 1, used when no GST sentence gives the receiver's own
NOMINAL_SIGMA_M = {
    FixMode.RTK_FIXED: 0.02,
    FixMode.RTK_FLOAT: 0.4,
    FixMode.DGPS: 0.7,
    FixMode.SINGLE: 1.5,
    FixMode.NONE: math.inf,
}


def _time_of_day_s(t: object) -> float | None:
    if t is None or not hasattr(t, "hour"):
        return None
    return t.hour * 3600.0 + t.minute * 60.0 + t.second + t.microsecond * 1e-6  # type: ignore[attr-defined]


class NmeaParser:
    """Incremental NMEA parser: ``feed(bytes) -> list[GnssFix | GnssHeading]``.

    Counters: ``accepted`` (sentences used), ``rejected`` (Counter by reason: ``checksum``,
    ``truncated`` (no checksum field), ``garbage`` (no sentence in the line), ``parse``
    (fields that cannot be read), ``no_fix`` (GGA with quality 0 or no position),
    ``no_satellites`` (GGA with a fix quality but zero satellites in use), ``no_heading``
    (HDT/THS with an empty heading), ``heading_invalid`` (THS mode other than A),
    ``no_time`` (a heading before any receiver time, when no t_s is passed)), ``ignored``
    (valid sentences of other types, by type), ``headings`` (GnssHeading emitted),
    ``heading_duplicates`` (the second sentence of an HDT/THS pair, accepted, not emitted).

    Time: ``feed(data, t_s)`` stamps fixes and headings with the caller's receive time;
    without it, with the receiver's UTC time of day (seconds, continued across midnight).
    """

    def __init__(self, max_course_age_s: float = 1.0) -> None:
        self.max_course_age_s = max_course_age_s
        self.reset()

    def reset(self) -> None:
        self._buf = bytearray()
        self.accepted = 0
        self.rejected: Counter[str] = Counter()
        self.ignored: Counter[str] = Counter()
        self._last_tod_s: float | None = None
        self._day_offset_s = 0.0
        self._course: tuple[float, float | None, float | None] | None = None  # (tod, speed, course)
        self._gst: tuple[float, float] | None = None  # (tod, sigma)
        self.headings = 0
        self.heading_duplicates = 0
        self._epoch_tod_s: float | None = None  # raw time of day of the last timed sentence: the epoch
        self._epoch_t_s: float | None = None  # the same, continued across midnight: the heading stamp
        self._last_heading: tuple[str, float | None, float, bool] | None = None  # (type, epoch, deg, emitted)

    def reset_stream(self) -> None:
        """Forget a partial message (the stream was reopened); the counters go on."""
        self._buf = bytearray()

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())

    def feed(self, data: bytes, t_s: float | None = None) -> list[Measurement]:
        self._buf.extend(data)
        out: list[Measurement] = []
        while True:
            nl = self._buf.find(b"\n")
            if nl < 0:
                if len(self._buf) > MAX_LINE_BYTES:
                    self.rejected["garbage"] += 1
                    # keep a trailing partial sentence, if any, so a '$' late in the junk still parses
                    start = self._buf.rfind(b"$")
                    self._buf = self._buf[start:] if start > len(self._buf) - 100 else bytearray()
                break
            line = bytes(self._buf[:nl])
            del self._buf[: nl + 1]
            meas = self._line(line, t_s)
            if meas is not None:
                out.append(meas)
        return out

    def _line(self, raw: bytes, t_s: float | None) -> Measurement | None:
        raw = raw.strip(b"\r\n\x00 ")
        if not raw or raw.startswith(b"#"):
            return None  # empty lines and log comments are not messages
        start = raw.rfind(b"$")  # noise before the sentence on the same line is skipped
        if start < 0:
            self.rejected["garbage"] += 1
            return None
        try:
            text = raw[start:].decode("ascii")
        except UnicodeDecodeError:
            self.rejected["garbage"] += 1
            return None
        star = text.rfind("*")
        if star < 0 or len(text) - star - 1 != 2:
            self.rejected["truncated"] += 1
            return None
        if text[3:7] == "THS,":
            return self._ths(text, star, t_s)
        try:
            msg = pynmea2.parse(text, check=True)
        except pynmea2.ChecksumError:
            self.rejected["checksum"] += 1
            return None
        except (pynmea2.ParseError, ValueError, TypeError, AttributeError):
            self.rejected["parse"] += 1
            return None
        try:
            if isinstance(msg, pynmea2.types.talker.GGA):
                return self._gga(msg, t_s)
            if isinstance(msg, pynmea2.types.talker.RMC):
                self._rmc(msg)
                return None
            if isinstance(msg, pynmea2.types.talker.VTG):
                self._vtg(msg)
                return None
            if isinstance(msg, pynmea2.types.talker.GST):
                self._gst_msg(msg)
                return None
            if isinstance(msg, pynmea2.types.talker.HDT):
                return self._heading("HDT", msg.data[0] if msg.data else "", t_s)
        except (ValueError, TypeError, AttributeError):
            self.rejected["parse"] += 1
            return None
        self.ignored[getattr(msg, "sentence_type", "?")] += 1
        return None

    def _continuous_tod(self, tod: float) -> float:
        """Time of day made continuous across midnight."""
        if self._last_tod_s is not None and tod + self._day_offset_s < self._last_tod_s - DAY_S / 2:
            self._day_offset_s += DAY_S
        t = tod + self._day_offset_s
        self._last_tod_s = t
        return t

    def _note_epoch(self, tod: float | None) -> None:
        """Remember a timed sentence's time as the current epoch (without moving the fixes' clock)."""
        if tod is None:
            return
        t = tod + self._day_offset_s
        if self._last_tod_s is not None and t < self._last_tod_s - DAY_S / 2:
            t += DAY_S
        self._epoch_tod_s, self._epoch_t_s = tod, t

    def _gga(self, msg: pynmea2.GGA, t_s: float | None) -> GnssFix | None:
        quality = int(msg.gps_qual) if msg.gps_qual not in (None, "") else 0
        mode = GGA_QUALITY.get(quality, FixMode.NONE)
        tod = _time_of_day_s(msg.timestamp)
        if mode == FixMode.NONE or not msg.lat or not msg.lon:
            self._note_epoch(tod)
            self.rejected["no_fix"] += 1
            return None
        if msg.num_sats not in (None, "") and int(msg.num_sats) == 0:
            self._note_epoch(tod)
            self.rejected["no_satellites"] += 1
            return None
        t_dev = self._continuous_tod(tod) if tod is not None else None
        if tod is not None and t_dev is not None:
            self._epoch_tod_s, self._epoch_t_s = tod, t_dev
        lat, lon = float(msg.latitude), float(msg.longitude)
        alt = float(msg.altitude) if msg.altitude not in (None, "") else math.nan
        hdop = float(msg.horizontal_dil) if msg.horizontal_dil not in (None, "") else 1.0
        sigma = NOMINAL_SIGMA_M[mode] * max(hdop, 0.5)
        if self._gst is not None and tod is not None and abs(self._gst[0] - tod) < 1e-3:
            sigma = self._gst[1]
        speed = course = None
        if self._course is not None and tod is not None and abs(self._course[0] - tod) <= self.max_course_age_s:
            _, speed, course = self._course
        self.accepted += 1
        stamp = t_s if t_s is not None else (t_dev if t_dev is not None else 0.0)
        return GnssFix(
            t_s=stamp,
            lat_deg=lat,
            lon_deg=lon,
            alt_m=alt,
            mode=mode,
            h_sigma_m=sigma,
            speed_mps=speed,
            course_rad=course,
        )

    def _set_course(self, tod: float | None, speed_kn: object, track_deg: object) -> None:
        if tod is None:
            tod = self._last_tod_s - self._day_offset_s if self._last_tod_s is not None else None
        if tod is None:
            return
        speed = float(speed_kn) * KNOT_MPS if speed_kn not in (None, "") else None  # type: ignore[arg-type]
        course = (
            compass_to_enu_yaw(math.radians(float(track_deg)))  # type: ignore[arg-type]
            if track_deg not in (None, "")
            else None
        )
        self._course = (tod, speed, course)

    def _rmc(self, msg: pynmea2.RMC) -> None:
        self.accepted += 1
        self._note_epoch(_time_of_day_s(msg.timestamp))
        if msg.status != "A":
            return  # a void RMC carries no motion
        self._set_course(_time_of_day_s(msg.timestamp), msg.spd_over_grnd, msg.true_course)

    def _vtg(self, msg: pynmea2.VTG) -> None:
        self.accepted += 1
        self._set_course(None, msg.spd_over_grnd_kts, msg.true_track)

    def _gst_msg(self, msg: pynmea2.GST) -> None:
        self.accepted += 1
        tod = _time_of_day_s(msg.timestamp)
        self._note_epoch(tod)
        if tod is None or msg.std_dev_latitude in (None, "") or msg.std_dev_longitude in (None, ""):
            return
        self._gst = (
            tod,
            math.hypot(float(msg.std_dev_latitude), float(msg.std_dev_longitude)) / math.sqrt(2),
        )

    def _ths(self, text: str, star: int, t_s: float | None) -> GnssHeading | None:
        """``$--THS,heading,mode*hh``, which pynmea2 does not parse."""
        body = text[1:star]
        checksum = 0
        for ch in body.encode("ascii"):
            checksum ^= ch
        try:
            expected = int(text[star + 1 :], 16)
        except ValueError:
            self.rejected["checksum"] += 1
            return None
        if checksum != expected:
            self.rejected["checksum"] += 1
            return None
        fields = body.split(",")
        if len(fields) != 3 or fields[2] not in THS_MODES:
            self.rejected["parse"] += 1
            return None
        heading, mode = fields[1], fields[2]
        if mode != THS_VALID_MODE:
            deg = _heading_deg(heading)
            if deg is not None:  # an HDT repeating this heading in the same epoch is not valid either
                self._last_heading = ("THS", self._epoch_tod_s, deg, False)
            self.rejected["heading_invalid"] += 1
            return None
        return self._heading("THS", heading, t_s)

    def _heading(self, kind: str, heading: str, t_s: float | None) -> GnssHeading | None:
        """One true heading (degrees clockwise from north, as text) -> GnssHeading, or a counted rejection."""
        if heading == "":
            self.rejected["no_heading"] += 1
            return None
        deg = _heading_deg(heading)
        if deg is None:
            self.rejected["parse"] += 1
            return None
        last, epoch = self._last_heading, self._epoch_tod_s
        if last is not None and last[0] != kind and last[1] == epoch and last[2] == deg:
            self._last_heading = None  # a pair is consumed: the next sentence starts a new one
            if last[3]:
                self.accepted += 1
                self.heading_duplicates += 1
            else:
                self.rejected["heading_invalid"] += 1
            return None
        stamp = t_s if t_s is not None else self._epoch_t_s
        if stamp is None:
            self.rejected["no_time"] += 1
            return None
        self._last_heading = (kind, epoch, deg, True)
        self.accepted += 1
        self.headings += 1
        return GnssHeading(t_s=stamp, yaw_rad=compass_to_enu_yaw(math.radians(deg)), sigma_rad=math.nan)


def _heading_deg(text: str) -> float | None:
    """A heading field in degrees [0, 360], or None when it is not a number in that range."""
    try:
        deg = float(text)
    except ValueError:
        return None
    return deg if 0.0 <= deg <= 360.0 else None
