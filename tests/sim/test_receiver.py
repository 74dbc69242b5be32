"""Receiver encoders round-trip through the real drivers to the same values, within each encoding's resolution."""

from __future__ import annotations

import math

import numpy as np
import pytest

from forestnav.core.angles import angle_diff
from forestnav.core.errors import ConfigError
from forestnav.core.types import FixMode, GnssFix, GnssHeading, Imu, MagField
from forestnav.drivers.nmea import NmeaParser
from forestnav.drivers.sbp import FRD_TO_FLU, G_MPS2, SbpParser
from forestnav.geo.frames import LocalFrame
from forestnav.sim import receiver as rx

FRAME = LocalFrame(40.2033, -8.4103)
UTC0_S = 1_700_000_000.0  # 2023-11-14 22:13:20 UTC
TOW0_S = 345_600.0  # Thursday 00:00 GPS time
MINUTE_STEP_M = 1e-8 / 60.0 * 111_320.0  # 1e-8 arc minute of latitude, in metres (1.9e-5 m)


def parse_nmea(data: bytes) -> tuple[NmeaParser, list[object]]:
    p = NmeaParser()
    out: list[object] = []
    for i in range(0, len(data), 11):  # chunked, as bytes arrive from a socket
        out += p.feed(data[i : i + 11])
    return p, out


def random_fixes(rng: np.random.Generator, n: int) -> list[GnssFix]:
    modes = [FixMode.SINGLE, FixMode.DGPS, FixMode.RTK_FLOAT, FixMode.RTK_FIXED]
    out = []
    for k in range(n):
        lat, lon = FRAME.to_wgs84(float(rng.uniform(-500, 500)), float(rng.uniform(-500, 500)))
        if k % 4 == 1:
            lat, lon = -lat, -lon + 20.0  # southern and eastern hemispheres too
        out.append(GnssFix(0.0, lat, lon, float(rng.uniform(-50, 2000)), modes[k % 4], float(rng.uniform(0.01, 2))))
    return out


def test_gga_positions_modes_and_time_survive_the_nmea_driver() -> None:
    fixes = random_fixes(np.random.default_rng(1), 200)
    data = b"".join(rx.gga(f, UTC0_S + 0.1 * k) for k, f in enumerate(fixes))
    p, out = parse_nmea(data)
    assert (p.accepted, p.rejected_total) == (200, 0)
    assert len(out) == 200
    worst_m = 0.0
    for k, (sent, got) in enumerate(zip(fixes, out, strict=True)):
        assert isinstance(got, GnssFix)
        assert got.mode == sent.mode
        dlat_m = abs(got.lat_deg - sent.lat_deg) * 111_320.0
        dlon_m = abs(got.lon_deg - sent.lon_deg) * 111_320.0 * math.cos(math.radians(sent.lat_deg))
        worst_m = max(worst_m, dlat_m, dlon_m)
        assert got.alt_m == pytest.approx(sent.alt_m, abs=5e-4)  # 1 mm printed
        tod = (UTC0_S + 0.1 * k) % 86400.0
        assert got.t_s == pytest.approx(tod, abs=0.005)  # time of day to 0.01 s
    assert worst_m <= MINUTE_STEP_M / 2 + 1e-9  # half of 1e-8 arc minute: 0.01 mm, far inside 1 mm


def test_gga_time_rounds_into_the_next_day_and_a_no_fix_has_no_position() -> None:
    fix = GnssFix(0.0, 40.2, -8.4, 50.0, FixMode.RTK_FIXED, 0.02)
    line = rx.gga(fix, 86_399.996)
    assert line.startswith(b"$GNGGA,000000.00,")  # rounded once: never 23:59:60
    p = NmeaParser()
    assert p.feed(rx.gga(GnssFix(0.0, 40.2, -8.4, 50.0, FixMode.NONE, math.inf), 10.0)) == []
    assert dict(p.rejected) == {"no_fix": 1}


def test_rmc_speed_and_course_and_gst_sigma_reach_the_fix() -> None:
    fix = GnssFix(0.0, 40.2033, -8.4103, 120.0, FixMode.RTK_FIXED, 0.0137)
    rows = []
    for k, (speed, course) in enumerate([(0.0, 0.0), (1.234567, 1.0), (2.5, -2.9), (0.31, math.pi / 2)]):
        t = UTC0_S + k
        rows += [rx.rmc(fix, t, speed, course), rx.gst(t, fix.h_sigma_m, 0.03), rx.gga(fix, t)]
    p, out = parse_nmea(b"".join(rows))
    assert p.rejected_total == 0 and len(out) == 4
    for got, (speed, course) in zip(out, [(0.0, 0.0), (1.234567, 1.0), (2.5, -2.9), (0.31, math.pi / 2)], strict=True):
        assert isinstance(got, GnssFix)
        assert got.speed_mps == pytest.approx(speed, abs=0.0005 * rx.KNOT_MPS + 1e-12)  # 0.001 kn printed
        assert got.course_rad is not None
        assert abs(angle_diff(got.course_rad, course)) <= math.radians(0.0005) + 1e-12  # 0.001 deg printed
        assert got.h_sigma_m == pytest.approx(0.0137, abs=0.0005)  # 1 mm printed
    assert rx.rmc(fix, UTC0_S).split(b",")[9] == b"141123"  # 2023-11-14 22:13:20 UTC as ddmmyy
    assert rx.rmc(fix, UTC0_S).split(b",")[12].startswith(b"R*")  # mode indicator R: RTK fixed


def test_hdt_and_ths_headings_round_trip_and_a_pair_counts_once() -> None:
    fix = GnssFix(0.0, 40.2033, -8.4103, 120.0, FixMode.RTK_FIXED, 0.02)
    yaws = np.random.default_rng(2).uniform(-math.pi, math.pi, 50)
    data = b""
    for k, yaw in enumerate(yaws):
        h = GnssHeading(0.0, float(yaw), math.nan)
        data += rx.gga(fix, UTC0_S + k) + rx.ths(h) + rx.hdt(h)  # a receiver that sends both
    p, out = parse_nmea(data)
    heads = [m for m in out if isinstance(m, GnssHeading)]
    assert (p.headings, p.heading_duplicates, p.rejected_total) == (50, 50, 0)
    for k, (h, yaw) in enumerate(zip(heads, yaws, strict=True)):
        assert abs(angle_diff(h.yaw_rad, float(yaw))) <= math.radians(0.0005) + 1e-12  # 0.001 deg printed
        assert h.t_s == pytest.approx((UTC0_S + k) % 86400.0)  # the GGA's epoch
    # a THS that says dead reckoning gives no heading, and neither does the HDT repeating it
    h = GnssHeading(0.0, 0.5, math.nan)
    p, out = parse_nmea(rx.gga(fix, UTC0_S) + rx.ths(h, mode="E") + rx.hdt(h))
    assert [m for m in out if isinstance(m, GnssHeading)] == []
    assert dict(p.rejected) == {"heading_invalid": 2}
    assert rx.hdt(GnssHeading(0.0, math.nan, math.nan)).startswith(b"$GNHDT,,T*")
    with pytest.raises(ConfigError, match="THS mode"):
        rx.ths(h, mode="X")


def test_pos_llh_round_trips_exactly_with_flags_accuracy_and_tow() -> None:
    fixes = random_fixes(np.random.default_rng(3), 100)
    data = b"".join(rx.sbp_pos_llh(f, TOW0_S + 0.1 * k) for k, f in enumerate(fixes))
    p = SbpParser()
    out = p.feed(data)
    assert (p.accepted, p.rejected_total) == (100, 0)
    for k, (sent, got) in enumerate(zip(fixes, out, strict=True)):
        assert isinstance(got, GnssFix)
        assert (got.lat_deg, got.lon_deg, got.alt_m, got.mode) == (sent.lat_deg, sent.lon_deg, sent.alt_m, sent.mode)
        assert got.h_sigma_m == pytest.approx(sent.h_sigma_m, abs=0.0005)  # mm
        assert got.t_s == pytest.approx(TOW0_S + 0.1 * k, abs=0.0005)  # ms
    p = SbpParser()
    assert p.feed(rx.sbp_pos_llh(GnssFix(0.0, 1.0, 2.0, 3.0, FixMode.NONE, math.nan), TOW0_S)) == []
    assert dict(p.rejected) == {"no_fix": 1}


@pytest.mark.parametrize(
    ("acc_g", "gyro_dps", "axes"), [(4.0, 250.0, FRD_TO_FLU), (16.0, 2000.0, None), (2.0, 125.0, None)]
)
def test_imu_raw_round_trips_within_one_count(acc_g: float, gyro_dps: float, axes: object) -> None:
    rng = np.random.default_rng(4)
    kw = {} if axes is None else {"sensor_to_body": axes}
    gyro_count = math.radians(gyro_dps) / 32768.0
    acc_count = acc_g * G_MPS2 / 32768.0
    sent = []
    data = rx.sbp_imu_aux(acc_g, gyro_dps)
    for k in range(300):
        g = tuple(float(v) for v in rng.uniform(-0.9, 0.9, 3) * math.radians(gyro_dps))
        a = tuple(float(v) for v in rng.uniform(-0.9, 0.9, 3) * acc_g * G_MPS2)
        imu = Imu(0.0, g, a)  # type: ignore[arg-type]
        t = TOW0_S + k * 0.01 + 1.3e-6 * k  # not on the ms grid: the fraction carries it
        sent.append((t, imu))
        data += rx.sbp_imu_raw(imu, t, acc_g, gyro_dps, **kw)  # type: ignore[arg-type]
    p = SbpParser(**kw)  # type: ignore[arg-type]
    out = p.feed(data)
    assert (p.accepted, p.rejected_total, len(out)) == (301, 0, 300)
    for (t, imu), got in zip(sent, out, strict=True):
        assert isinstance(got, Imu)
        assert np.abs(np.subtract(got.gyro_radps, imu.gyro_radps)).max() <= 0.5 * gyro_count + 1e-12
        assert np.abs(np.subtract(got.accel_mps2, imu.accel_mps2)).max() <= 0.5 * acc_count + 1e-12
        assert abs(got.t_s - t) <= 0.5 / 256.0 / 1000.0 + 1e-9  # tow to 1/256 ms


def test_imu_counts_saturate_at_full_scale_and_unknown_ranges_are_refused() -> None:
    p = SbpParser()
    imu = Imu(0.0, (0.0, 0.0, math.radians(400.0)), (0.0, 0.0, 10 * G_MPS2))
    (got,) = p.feed(rx.sbp_imu_aux(4.0, 250.0) + rx.sbp_imu_raw(imu, TOW0_S, 4.0, 250.0))
    assert isinstance(got, Imu)
    assert math.degrees(got.gyro_radps[2]) == pytest.approx(250.0 * 32767 / 32768)
    assert got.accel_mps2[2] == pytest.approx(4.0 * G_MPS2 * 32767 / 32768)
    assert rx.imu_conf(4.0, 250.0) == 0x31  # as a Duro announces +-4 g, +-250 deg/s
    with pytest.raises(ConfigError, match="accelerometer range"):
        rx.sbp_imu_aux(3.0, 250.0)
    with pytest.raises(ConfigError, match="gyro range"):
        rx.sbp_imu_raw(imu, TOW0_S, 4.0, 300.0)


def test_mag_raw_round_trips_within_half_a_microtesla() -> None:
    rng = np.random.default_rng(5)
    sent = [MagField(0.0, tuple(float(v) for v in rng.uniform(-60, 60, 3))) for _ in range(100)]  # type: ignore[arg-type]
    data = b"".join(rx.sbp_mag_raw(m, TOW0_S + 0.05 * k, FRD_TO_FLU) for k, m in enumerate(sent))
    out = SbpParser(sensor_to_body=FRD_TO_FLU).feed(data)
    assert len(out) == 100
    for k, (m, got) in enumerate(zip(sent, out, strict=True)):
        assert isinstance(got, MagField)
        assert np.abs(np.subtract(got.field_ut, m.field_ut)).max() <= 0.5 + 1e-12
        assert got.t_s == pytest.approx(TOW0_S + 0.05 * k, abs=2e-6)
