"""What a simulated receiver sends: measurements encoded as NMEA 0183 sentences and SBP frames.

Pure functions, bytes out, for a simulated machine that streams over TCP or a pty to the
real drivers (forestnav.drivers.nmea / .sbp). Times are passed in: ``utc_s`` is POSIX time
(seconds since 1970-01-01 UTC; NMEA prints its time of day, RMC also its date) and ``tow_s``
is the GPS time of week in seconds (SBP).

Resolution (what a round trip through the drivers keeps):
- GGA/RMC positions: 8 decimals of arc minutes, 1e-8' = 1.9e-5 m of latitude (the standard's
  4 decimals would be 0.19 m; high-precision receivers print 7 or 8); altitude 1 mm.
- NMEA time of day 0.01 s; RMC speed 0.001 kn (0.5 mm/s), course and HDT/THS heading 0.001 deg;
  GST sigmas 1 mm.
- SBP POS_LLH: lat, lon, height as doubles (exact); tow 1 ms; h_accuracy 1 mm.
- SBP IMU_RAW: int16 counts of the full scale that IMU_AUX announces (acc_range_g * g / 32768,
  gyro_range_dps / 32768); tow to 1/256 ms. MAG_RAW: int16 microtesla, 1 uT.

Sentence layouts follow NMEA 0183 v4.10 (GGA, RMC, GST, HDT, THS) and frame layouts the
libsbp specification (MSG_POS_LLH 0x020A, MSG_IMU_RAW 0x0900, MSG_IMU_AUX 0x0901,
MSG_MAG_RAW 0x0902), encoded with the `sbp` package.
"""

from __future__ import annotations

import datetime as dt
import math

from sbp.imu import MsgImuAux, MsgImuRaw
from sbp.mag import MsgMagRaw
from sbp.navigation import MsgPosLLH

from forestnav.core.angles import enu_yaw_to_compass
from forestnav.core.errors import ConfigError
from forestnav.core.types import FixMode, GnssFix, GnssHeading, Imu, MagField
from forestnav.drivers.sbp import ACC_RANGE_G, G_MPS2, GYRO_RANGE_DPS, IDENTITY_AXES, Matrix3

KNOT_MPS = 1852.0 / 3600.0
DAY_CS = 8_640_000  # centiseconds in a day: NMEA prints time of day to 0.01 s
WEEK_MS = 604_800_000
MINUTE_DECIMALS = 8
DEFAULT_SENDER = 0x42

GGA_QUALITY = {FixMode.NONE: 0, FixMode.SINGLE: 1, FixMode.DGPS: 2, FixMode.RTK_FIXED: 4, FixMode.RTK_FLOAT: 5}
RMC_MODE = {FixMode.NONE: "N", FixMode.SINGLE: "A", FixMode.DGPS: "D", FixMode.RTK_FIXED: "R", FixMode.RTK_FLOAT: "F"}
POS_LLH_FLAGS = {FixMode.NONE: 0, FixMode.SINGLE: 1, FixMode.DGPS: 2, FixMode.RTK_FLOAT: 3, FixMode.RTK_FIXED: 4}
THS_MODES = ("A", "E", "M", "S", "V")


# ---------------------------------------------------------------------------------------- NMEA


def nmea_sentence(body: str) -> bytes:
    """``$body*hh\\r\\n``: the checksum is the XOR of every character between '$' and '*'."""
    checksum = 0
    for ch in body.encode("ascii"):
        checksum ^= ch
    return f"${body}*{checksum:02X}\r\n".encode("ascii")


def _utc_cs(utc_s: float) -> int:
    return round(utc_s * 100.0)


def _hhmmss(cs: int) -> str:
    tod = cs % DAY_CS  # rounded once, so 23:59:59.996 prints as 00:00:00.00 and never as 59:60
    hh, rest = divmod(tod, 360_000)
    mm, rest = divmod(rest, 6_000)
    ss, hundredths = divmod(rest, 100)
    return f"{hh:02d}{mm:02d}{ss:02d}.{hundredths:02d}"


def _ddmmyy(cs: int) -> str:
    day = dt.date(1970, 1, 1) + dt.timedelta(days=cs // DAY_CS)
    return day.strftime("%d%m%y")


def _angle(value_deg: float, deg_digits: int, hemispheres: str) -> tuple[str, str]:
    """Degrees -> (d..dmm.mmmmmmmm, hemisphere letter), rounded once in minutes so 60' never prints."""
    total_min = round(abs(value_deg) * 60.0, MINUTE_DECIMALS)
    deg, minutes = divmod(total_min, 60.0)
    text = f"{int(deg):0{deg_digits}d}{minutes:0{3 + MINUTE_DECIMALS}.{MINUTE_DECIMALS}f}"
    return text, hemispheres[0] if value_deg >= 0.0 else hemispheres[1]


def _position_fields(fix: GnssFix) -> str:
    lat, ns = _angle(fix.lat_deg, 2, "NS")
    lon, ew = _angle(fix.lon_deg, 3, "EW")
    return f"{lat},{ns},{lon},{ew}"


def _num(value: float | None, decimals: int) -> str:
    """A number field, empty when there is none (NMEA's null field)."""
    return "" if value is None or not math.isfinite(value) else f"{value:.{decimals}f}"


def _compass_deg(yaw_rad: float) -> float:
    return round(math.degrees(enu_yaw_to_compass(yaw_rad)), 3) % 360.0


def gga(fix: GnssFix, utc_s: float, n_sats: int = 14, hdop: float = 1.0, talker: str = "GN") -> bytes:
    """GGA: position and quality (4 RTK fixed, 5 float, 2 DGPS, 1 single, 0 none with empty position)."""
    quality = GGA_QUALITY[fix.mode]
    where = ",,," if fix.mode == FixMode.NONE else _position_fields(fix)
    sats = 0 if fix.mode == FixMode.NONE else n_sats
    body = f"{talker}GGA,{_hhmmss(_utc_cs(utc_s))},{where},{quality},{sats:02d},{hdop:.2f},{_num(fix.alt_m, 3)},M,,M,,"
    return nmea_sentence(body)


def rmc(
    fix: GnssFix, utc_s: float, speed_mps: float | None = None, course_rad: float | None = None, talker: str = "GN"
) -> bytes:
    """RMC: position, speed (knots) and course over ground (degrees from true north), date, mode indicator.

    The driver pairs speed and course with the GGA of the same epoch that follows the RMC.
    """
    cs = _utc_cs(utc_s)
    status = "V" if fix.mode == FixMode.NONE else "A"
    where = ",,," if fix.mode == FixMode.NONE else _position_fields(fix)
    speed = None if speed_mps is None else speed_mps / KNOT_MPS
    course = None if course_rad is None else _compass_deg(course_rad)
    body = (
        f"{talker}RMC,{_hhmmss(cs)},{status},{where},{_num(speed, 3)},{_num(course, 3)},{_ddmmyy(cs)},,,"
        f"{RMC_MODE[fix.mode]}"
    )
    return nmea_sentence(body)


def gst(utc_s: float, h_sigma_m: float, v_sigma_m: float | None = None, talker: str = "GN") -> bytes:
    """GST: the receiver's 1-sigma errors; h_sigma_m on each of latitude and longitude.

    The driver applies a GST to the GGA of the same epoch that follows it.
    """
    h = _num(h_sigma_m, 3)
    body = f"{talker}GST,{_hhmmss(_utc_cs(utc_s))},,{h},{h},0.0,{h},{h},{_num(v_sigma_m, 3)}"
    return nmea_sentence(body)


def hdt(heading: GnssHeading, talker: str = "GN") -> bytes:
    """HDT: true heading of the antenna baseline (degrees clockwise from north); empty when not a number."""
    deg = _compass_deg(heading.yaw_rad) if math.isfinite(heading.yaw_rad) else None
    return nmea_sentence(f"{talker}HDT,{_num(deg, 3)},T")


def ths(heading: GnssHeading, mode: str = "A", talker: str = "GN") -> bytes:
    """THS: true heading and its mode (A autonomous, E estimated, M manual, S simulator, V not valid)."""
    if mode not in THS_MODES:
        raise ConfigError(f"THS mode must be one of {', '.join(THS_MODES)}, got {mode!r}")
    deg = _compass_deg(heading.yaw_rad) if math.isfinite(heading.yaw_rad) else None
    return nmea_sentence(f"{talker}THS,{_num(deg, 3)},{mode}")


# ----------------------------------------------------------------------------------------- SBP


def _tow_ms(tow_s: float) -> int:
    return round(tow_s * 1000.0) % WEEK_MS


def _tow_ticks(tow_s: float) -> tuple[int, int]:
    """(tow ms, fraction in 1/256 ms) as IMU_RAW and MAG_RAW carry it, rounded to the nearest tick."""
    ticks = round(tow_s * 256_000.0) % (WEEK_MS * 256)
    return ticks // 256, ticks % 256


def _mm(value_m: float | None) -> int:
    """Accuracy in mm as a u16; 0 (the protocol's 'unknown') when there is none."""
    if value_m is None or not math.isfinite(value_m) or value_m < 0.0:
        return 0
    return min(65535, max(1, round(value_m * 1000.0)))


def _i16(counts: float) -> int:
    return max(-32768, min(32767, round(counts)))


def _to_sensor(m: Matrix3, v: tuple[float, float, float]) -> tuple[float, float, float]:
    """Body vector -> sensor axes: the transpose of the driver's sensor_to_body rotation."""
    return (
        m[0][0] * v[0] + m[1][0] * v[1] + m[2][0] * v[2],
        m[0][1] * v[0] + m[1][1] * v[1] + m[2][1] * v[2],
        m[0][2] * v[0] + m[1][2] * v[1] + m[2][2] * v[2],
    )


def imu_conf(acc_range_g: float, gyro_range_dps: float) -> int:
    """IMU_AUX imu_conf: accelerometer range code in bits 0-3, gyroscope range code in bits 4-7."""
    acc = {v: k for k, v in ACC_RANGE_G.items()}.get(acc_range_g)
    gyro = {v: k for k, v in GYRO_RANGE_DPS.items()}.get(gyro_range_dps)
    if acc is None:
        raise ConfigError(f"accelerometer range must be one of {sorted(ACC_RANGE_G.values())} g, got {acc_range_g}")
    if gyro is None:
        raise ConfigError(f"gyro range must be one of {sorted(GYRO_RANGE_DPS.values())} deg/s, got {gyro_range_dps}")
    return acc | (gyro << 4)


def sbp_pos_llh(
    fix: GnssFix,
    tow_s: float,
    v_sigma_m: float | None = None,
    n_sats: int = 14,
    sender: int = DEFAULT_SENDER,
) -> bytes:
    """MSG_POS_LLH: flags by fix mode (0 invalid, 1 SPP, 2 DGNSS, 3 float RTK, 4 fixed RTK), accuracy in mm."""
    return bytes(
        MsgPosLLH(
            sender=sender,
            tow=_tow_ms(tow_s),
            lat=fix.lat_deg,
            lon=fix.lon_deg,
            height=fix.alt_m,
            h_accuracy=_mm(fix.h_sigma_m),
            v_accuracy=_mm(v_sigma_m),
            n_sats=n_sats,
            flags=POS_LLH_FLAGS[fix.mode],
        ).to_binary()
    )


def sbp_imu_aux(acc_range_g: float, gyro_range_dps: float, temp: int = 0, sender: int = DEFAULT_SENDER) -> bytes:
    """MSG_IMU_AUX: the ranges the IMU_RAW counts are scaled by (imu_type 0: Bosch BMI160, as on a Duro)."""
    return bytes(
        MsgImuAux(sender=sender, imu_type=0, temp=temp, imu_conf=imu_conf(acc_range_g, gyro_range_dps)).to_binary()
    )


def sbp_imu_raw(
    imu: Imu,
    tow_s: float,
    acc_range_g: float,
    gyro_range_dps: float,
    sensor_to_body: Matrix3 = IDENTITY_AXES,
    sender: int = DEFAULT_SENDER,
) -> bytes:
    """MSG_IMU_RAW: body-frame gyro and accelerometer as int16 counts in the sensor's axes (GPS-time tow).

    ``sensor_to_body`` is the matrix the driver is given; counts saturate at the full scale.
    """
    imu_conf(acc_range_g, gyro_range_dps)  # refuse ranges IMU_AUX cannot announce
    ka = 32768.0 / (acc_range_g * G_MPS2)
    kg = 32768.0 / math.radians(gyro_range_dps)
    gx, gy, gz = _to_sensor(sensor_to_body, imu.gyro_radps)
    ax, ay, az = _to_sensor(sensor_to_body, imu.accel_mps2)
    tow, tow_f = _tow_ticks(tow_s)
    return bytes(
        MsgImuRaw(
            sender=sender,
            tow=tow,
            tow_f=tow_f,
            acc_x=_i16(ax * ka),
            acc_y=_i16(ay * ka),
            acc_z=_i16(az * ka),
            gyr_x=_i16(gx * kg),
            gyr_y=_i16(gy * kg),
            gyr_z=_i16(gz * kg),
        ).to_binary()
    )


def sbp_mag_raw(
    mag: MagField, tow_s: float, sensor_to_body: Matrix3 = IDENTITY_AXES, sender: int = DEFAULT_SENDER
) -> bytes:
    """MSG_MAG_RAW: body-frame field as int16 microtesla in the sensor's axes."""
    mx, my, mz = _to_sensor(sensor_to_body, mag.field_ut)
    tow, tow_f = _tow_ticks(tow_s)
    return bytes(
        MsgMagRaw(sender=sender, tow=tow, tow_f=tow_f, mag_x=_i16(mx), mag_y=_i16(my), mag_z=_i16(mz)).to_binary()
    )
