"""Swift Binary Protocol driver (Piksi Multi / Duro), decoding with the `sbp` package.

Frame: 0x55, msg_type u16 LE, sender u16 LE, length u8, payload, CRC-16/CCITT (XModem)
over type..payload. The framer is incremental and resynchronises on garbage by scanning
for the next preamble; a frame whose CRC fails is skipped one byte at a time, so a real
frame hidden behind a false preamble in noise is still found (as libsbp's Framer does).

Messages used (libsbp spec):
- MSG_POS_LLH (0x020A) -> GnssFix; flags bits 0-2: 0 invalid, 1 SPP, 2 DGNSS, 3 float
  RTK, 4 fixed RTK, 5 dead reckoning, 6 SBAS; h_accuracy in mm; tow in ms of GPS week.
- MSG_IMU_AUX (0x0901): imu_conf bits 0-3 accelerometer range (+-2/4/8/16 g), bits 4-7
  gyroscope range (+-2000/1000/500/250/125 deg/s); raw counts are int16 full scale.
- MSG_IMU_RAW (0x0900) -> Imu, scaled by the last IMU_AUX's ranges (rejected until one has
  arrived, unless default ranges are given).
- MSG_MAG_RAW (0x0902) -> MagField, in microtesla.

Axes: IMU and magnetometer vectors are rotated by ``sensor_to_body`` (a 3x3 matrix, rows =
body axes in sensor coordinates) into the body frame (x forward, y left, z up). The
recorded Duro lying flat reads -g on z, i.e. its sensor axes are x forward, y right, z down:
pass ``FRD_TO_FLU`` for such a mount.
"""

from __future__ import annotations

import math
import struct
from collections import Counter

from sbp.imu import SBP_MSG_IMU_AUX, SBP_MSG_IMU_RAW, MsgImuAux, MsgImuRaw
from sbp.mag import SBP_MSG_MAG_RAW, MsgMagRaw
from sbp.msg import SBP, SBP_PREAMBLE, crc16
from sbp.navigation import SBP_MSG_POS_LLH, MsgPosLLH

from forestnav.core.types import FixMode, GnssFix, Imu, MagField, Measurement

G_MPS2 = 9.80665
HEADER_LEN = 6  # preamble, type, sender, length
CRC_LEN = 2

POS_FIX_MODE = {
    0: FixMode.NONE,
    1: FixMode.SINGLE,
    2: FixMode.DGPS,
    3: FixMode.RTK_FLOAT,
    4: FixMode.RTK_FIXED,
    5: FixMode.NONE,  # dead reckoning is no GNSS fix; the EKF does its own
    6: FixMode.DGPS,  # SBAS-corrected, reported as differential like gpsd does
}
ACC_RANGE_G = {0: 2.0, 1: 4.0, 2: 8.0, 3: 16.0}
GYRO_RANGE_DPS = {0: 2000.0, 1: 1000.0, 2: 500.0, 3: 250.0, 4: 125.0}
Matrix3 = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]
IDENTITY_AXES: Matrix3 = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
FRD_TO_FLU: Matrix3 = ((1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, -1.0))
TOW_TIME_STATUS_SHIFT = 30  # IMU_RAW tow bits 30-31: 0 GPS time, 1 local CPU time, 2 unknown


class SbpParser:
    """Incremental SBP parser: ``feed(bytes) -> list[GnssFix | Imu | MagField]``.

    Counters: ``accepted`` (frames with a valid CRC that were decoded, of any type),
    ``rejected`` (Counter by reason: ``crc``, ``null_frame`` (all-zero header, which passes the
    CRC), ``decode``, ``no_fix`` (POS_LLH with an invalid
    fix), ``no_imu_ranges`` (IMU_RAW before any IMU_AUX)), ``garbage_bytes`` (bytes skipped
    while hunting for a preamble), ``by_type`` (accepted frames per message type).

    Time: ``feed(data, t_s)`` stamps every measurement with the caller's receive time;
    without it, with the receiver's time of week in seconds (IMU and magnetometer on the
    clock their tow says, which may be the receiver's CPU clock).
    """

    def __init__(
        self,
        default_acc_range_g: float | None = None,
        default_gyro_range_dps: float | None = None,
        sensor_to_body: Matrix3 = IDENTITY_AXES,
    ) -> None:
        self._axes = sensor_to_body
        self._default_ranges = (
            (default_acc_range_g, default_gyro_range_dps)
            if default_acc_range_g is not None and default_gyro_range_dps is not None
            else None
        )
        self.reset()

    def reset(self) -> None:
        self._buf = bytearray()
        self.accepted = 0
        self.rejected: Counter[str] = Counter()
        self.by_type: Counter[int] = Counter()
        self.garbage_bytes = 0
        self._ranges = self._default_ranges

    def reset_stream(self) -> None:
        """Forget a partial message (the stream was reopened); the counters go on."""
        self._buf = bytearray()

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())

    def feed(self, data: bytes, t_s: float | None = None) -> list[Measurement]:
        buf = self._buf
        buf.extend(data)
        out: list[Measurement] = []
        i = 0
        n = len(buf)
        while True:
            j = buf.find(SBP_PREAMBLE.to_bytes(1, "little"), i)
            if j < 0:
                self.garbage_bytes += n - i
                i = n
                break
            self.garbage_bytes += j - i
            i = j
            if n - i < HEADER_LEN:
                break
            msg_type, sender, length = struct.unpack_from("<HHB", buf, i + 1)
            end = i + HEADER_LEN + length + CRC_LEN
            if end > n:
                break  # wait for the rest of the frame
            (crc,) = struct.unpack_from("<H", buf, end - CRC_LEN)
            if crc16(bytes(buf[i + 1 : end - CRC_LEN])) != crc:
                self.rejected["crc"] += 1
                i += 1  # resync: the real frame may start inside what looked like this one
                continue
            if msg_type == 0 and sender == 0 and length == 0:
                # eight bytes 55 00..00 pass the CRC (CRC of zeros is 0): a zero run, not a message
                self.rejected["null_frame"] += 1
                i += 1
                continue
            payload = bytes(buf[i + HEADER_LEN : end - CRC_LEN])
            i = end
            self.accepted += 1
            self.by_type[msg_type] += 1
            meas = self._decode(SBP(msg_type, sender, length, payload, crc), t_s)
            if meas is not None:
                out.append(meas)
        del buf[:i]
        return out

    def _decode(self, frame: SBP, t_s: float | None) -> Measurement | None:
        try:
            if frame.msg_type == SBP_MSG_POS_LLH:
                return self._pos(MsgPosLLH(frame), t_s)
            if frame.msg_type == SBP_MSG_IMU_AUX:
                aux = MsgImuAux(frame)
                acc = ACC_RANGE_G.get(aux.imu_conf & 0x0F)
                gyro = GYRO_RANGE_DPS.get((aux.imu_conf >> 4) & 0x0F)
                if acc is None or gyro is None:
                    self.rejected["decode"] += 1
                else:
                    self._ranges = (acc, gyro)
                return None
            if frame.msg_type == SBP_MSG_IMU_RAW:
                return self._imu(MsgImuRaw(frame), t_s)
            if frame.msg_type == SBP_MSG_MAG_RAW:
                mag = MsgMagRaw(frame)
                t = t_s if t_s is not None else _tow_s(mag.tow, mag.tow_f)
                return MagField(t_s=t, field_ut=self._rotate(float(mag.mag_x), float(mag.mag_y), float(mag.mag_z)))
        except Exception:  # the sbp package raises construct errors of many kinds on short payloads
            self.rejected["decode"] += 1
        return None

    def _pos(self, msg: MsgPosLLH, t_s: float | None) -> GnssFix | None:
        mode = POS_FIX_MODE.get(msg.flags & 0x07, FixMode.NONE)
        if mode == FixMode.NONE:
            self.rejected["no_fix"] += 1
            return None
        sigma = msg.h_accuracy / 1000.0 if msg.h_accuracy > 0 else math.nan
        return GnssFix(
            t_s=t_s if t_s is not None else msg.tow / 1000.0,
            lat_deg=float(msg.lat),
            lon_deg=float(msg.lon),
            alt_m=float(msg.height),
            mode=mode,
            h_sigma_m=sigma,
        )

    def _imu(self, msg: MsgImuRaw, t_s: float | None) -> Imu | None:
        if self._ranges is None:
            self.rejected["no_imu_ranges"] += 1
            return None
        acc_g, gyro_dps = self._ranges
        ka = acc_g * G_MPS2 / 32768.0
        kg = math.radians(gyro_dps) / 32768.0
        t = t_s if t_s is not None else _tow_s(msg.tow, msg.tow_f)
        return Imu(
            t_s=t,
            gyro_radps=self._rotate(msg.gyr_x * kg, msg.gyr_y * kg, msg.gyr_z * kg),
            accel_mps2=self._rotate(msg.acc_x * ka, msg.acc_y * ka, msg.acc_z * ka),
        )

    def _rotate(self, x: float, y: float, z: float) -> tuple[float, float, float]:
        a = self._axes
        return (
            a[0][0] * x + a[0][1] * y + a[0][2] * z,
            a[1][0] * x + a[1][1] * y + a[1][2] * z,
            a[2][0] * x + a[2][1] * y + a[2][2] * z,
        )


def _tow_s(tow: int, tow_f: int) -> float:
    """Seconds from an IMU/MAG tow (ms, top two bits time status) and its 1/256 ms fraction."""
    return ((tow & ((1 << TOW_TIME_STATUS_SHIFT) - 1)) + tow_f / 256.0) / 1000.0
