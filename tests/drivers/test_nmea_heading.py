"""Dual-antenna heading from NMEA (HDT, THS) against gpsd's decoding of real receiver logs, and THS by hand."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from forestnav.core.angles import enu_yaw_to_compass
from forestnav.core.types import FixMode, GnssFix, GnssHeading, Measurement
from forestnav.drivers.nmea import NmeaParser

DATA = Path(__file__).resolve().parents[1] / "data" / "gnss" / "nmea"


def gpsd_headings(chk: Path) -> list[tuple[float, float | None]]:
    """gpsd's heading per epoch: (heading_deg, time of day or None) of the ATT reports after each HDT/THS.

    gpsd may repeat an epoch's ATT report while the epoch completes (with more fields each
    time); those after the same echoed heading sentence are one heading.
    """
    out: list[tuple[float, float | None]] = []
    open_group = False
    for line in chk.read_text().splitlines():
        if line.startswith("$") and line[3:6] in ("HDT", "THS"):
            open_group = True
        elif line.startswith("{") and '"class":"ATT"' in line:
            att = json.loads(line)
            tod = None
            if "time" in att:
                hh, mm, ss = att["time"][11:-1].split(":")
                tod = int(hh) * 3600 + int(mm) * 60 + float(ss)
            if open_group and "heading" in att:
                out.append((att["heading"], tod))
                open_group = False
            elif out and tod is not None and out[-1][1] is None and out[-1][0] == att.get("heading"):
                out[-1] = (out[-1][0], tod)  # a repeated report of the same epoch, now with its time
    return out


def gpsd_fixes_per_epoch(chk: Path) -> dict[str, tuple[float, float, int]]:
    """gpsd's TPV fixes, one per reported time (gpsd prints status only when it is not 1)."""
    out = {}
    for line in chk.read_text().splitlines():
        if line.startswith("{") and '"class":"TPV"' in line:
            tpv = json.loads(line)
            if "lat" in tpv and "time" in tpv:
                out[tpv["time"]] = (tpv["lat"], tpv["lon"], tpv.get("status", 1))
    return out


def parse_in_chunks(data: bytes, chunk: int = 13) -> tuple[NmeaParser, list[Measurement]]:
    p = NmeaParser()
    out: list[Measurement] = []
    for i in range(0, len(data), chunk):
        out += p.feed(data[i : i + chunk])
    return p, out


@pytest.mark.parametrize(
    ("name", "n_headings", "duplicates", "rejected"),
    [
        ("hemi", 4, 0, {"no_heading": 211, "no_fix": 194, "no_satellites": 15}),
        ("skytraq-PX1172RH_DS", 9, 9, {"garbage": 3}),  # the three gpsd JSON header lines
    ],
)
def test_headings_match_gpsd_att_reports(name: str, n_headings: int, duplicates: int, rejected: dict[str, int]) -> None:
    log = DATA / f"{name}.log"
    parser, out = parse_in_chunks(log.read_bytes())
    heads = [m for m in out if isinstance(m, GnssHeading)]
    ref = gpsd_headings(log.with_suffix(".log.chk"))
    assert len(heads) == len(ref) == n_headings == parser.headings
    assert parser.heading_duplicates == duplicates
    assert dict(parser.rejected) == rejected
    for h, (deg, tod) in zip(heads, ref, strict=True):
        assert math.degrees(enu_yaw_to_compass(h.yaw_rad)) == pytest.approx(deg, abs=1e-9)  # gpsd prints 3 decimals
        assert math.isnan(h.sigma_rad)  # neither sentence carries one
        if tod is not None:
            assert h.t_s == pytest.approx(tod)  # stamped with the epoch's receiver time, as gpsd does


def test_hemisphere_headings_take_the_time_of_the_preceding_fix() -> None:
    _, out = parse_in_chunks((DATA / "hemi.log").read_bytes())
    heads = [m for m in out if isinstance(m, GnssHeading)]
    # $GPHDT,274.07 follows the GGA and ZDA of 19:40:58.00; the next follows the GGA of 19:40:58.50
    assert [h.t_s for h in heads] == [70858.0, 70858.5, 70859.0, 70859.5]
    assert math.degrees(heads[0].yaw_rad) == pytest.approx(90.0 - 274.07 + 360.0)  # 274.07 deg: facing ~west


@pytest.mark.parametrize("name", ["hemi", "skytraq-PX1172RH_DS"])
def test_fixes_of_the_heading_logs_match_gpsd_tpvs(name: str) -> None:
    log = DATA / f"{name}.log"
    _, out = parse_in_chunks(log.read_bytes())
    fixes = [m for m in out if isinstance(m, GnssFix)]
    ref = list(gpsd_fixes_per_epoch(log.with_suffix(".log.chk")).values())
    assert len(fixes) == len(ref) == {"hemi": 6, "skytraq-PX1172RH_DS": 9}[name]
    status = {1: FixMode.SINGLE, 2: FixMode.DGPS, 3: FixMode.RTK_FIXED, 4: FixMode.RTK_FLOAT}
    for fix, (lat, lon, st) in zip(fixes, ref, strict=True):
        assert np.abs(np.subtract((fix.lat_deg, fix.lon_deg), (lat, lon))).max() < 2e-9  # gpsd prints 9 decimals
        assert fix.mode == status[st]


def sentence(body: str) -> bytes:
    cs = 0
    for ch in body.encode():
        cs ^= ch
    return f"${body}*{cs:02X}\r\n".encode()


GGA = sentence("GNGGA,120000.00,4012.19800000,N,00824.61800000,W,4,14,0.7,50.000,M,,M,,")


def test_ths_is_read_only_in_autonomous_mode() -> None:
    p = NmeaParser()
    out = p.feed(
        GGA + sentence("GNTHS,123.45,A") + b"".join(sentence(f"GNTHS,123.{k},{m}") for k, m in enumerate("EMSV"))
    )
    heads = [m for m in out if isinstance(m, GnssHeading)]
    assert len(heads) == 1
    assert math.degrees(heads[0].yaw_rad) == pytest.approx(90.0 - 123.45)
    assert heads[0].t_s == 12 * 3600.0
    assert p.rejected == {"heading_invalid": 4}
    assert (p.accepted, p.headings) == (2, 1)  # the GGA and the one valid THS


def test_bad_ths_and_hdt_are_counted_by_reason() -> None:
    p = NmeaParser()
    lines = [
        GGA,
        sentence("GNTHS,,A"),  # valid mode but no heading
        sentence("GNTHS,,V"),
        sentence("GNHDT,,T"),
        sentence("GNTHS,12.0"),  # no mode field
        sentence("GNTHS,12.0,X"),  # unknown mode
        sentence("GNTHS,abc,A"),
        sentence("GNTHS,361.0,A"),  # beyond a full turn
        sentence("GNTHS,12.0,A").replace(b"*", b"0*"),  # checksum now wrong
        b"$GNTHS,12.0,A*ZZ\r\n",  # checksum not hex
    ]
    out = p.feed(b"".join(lines))
    assert [type(m) for m in out] == [GnssFix]  # only the GGA
    assert dict(p.rejected) == {"no_heading": 2, "heading_invalid": 1, "parse": 4, "checksum": 2}
    assert p.headings == 0


def test_a_heading_before_any_receiver_time_needs_the_callers_time() -> None:
    p = NmeaParser()
    assert p.feed(sentence("GPHDT,10.0,T")) == []
    assert p.rejected == {"no_time": 1}
    (h,) = p.feed(sentence("GPHDT,10.0,T"), t_s=3.5)
    assert isinstance(h, GnssHeading) and h.t_s == 3.5
    assert math.degrees(h.yaw_rad) == pytest.approx(80.0)


def test_heading_time_continues_across_midnight() -> None:
    before = sentence("GNGGA,235959.90,4012.19800000,N,00824.61800000,W,4,14,0.7,50.000,M,,M,,")
    after = sentence("GNRMC,000000.00,A,4012.19800000,N,00824.61800000,W,0.0,0.0,150124,,,R")
    p = NmeaParser()
    out = p.feed(before + after + sentence("GNHDT,0.0,T"))
    assert [m.t_s for m in out] == [86399.9, 86400.0]  # the fix, then the heading on the next day
    assert isinstance(out[1], GnssHeading) and out[1].yaw_rad == pytest.approx(math.pi / 2)  # north


def test_hdt_only_receivers_give_every_heading_and_a_pair_gives_one() -> None:
    p = NmeaParser()
    # an HDT at 10 Hz between 1 Hz fixes: all distinct measurements, even within one epoch
    out = p.feed(GGA + b"".join(sentence(f"GNHDT,{40 + k * 0.1:.2f},T") for k in range(10)))
    assert sum(isinstance(m, GnssHeading) for m in out) == 10
    # THS + HDT of the same value: one measurement; a different value is another
    p = NmeaParser()
    out = p.feed(GGA + sentence("GNTHS,40.00,A") + sentence("GNHDT,40.00,T") + sentence("GNHDT,40.50,T"))
    assert sum(isinstance(m, GnssHeading) for m in out) == 2
    assert (p.headings, p.heading_duplicates, p.accepted) == (2, 1, 4)
