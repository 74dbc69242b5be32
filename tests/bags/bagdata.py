"""Foreign bags written with rosbags for the bag tests: a straight drive east, and odd messages among it."""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from forestnav.geo.frames import LocalFrame

DATUM = (40.2033, -8.4103)
EPOCH_NS = 1_700_000_000 * 10**9  # the foreign bags' t = 0
Cli = Callable[..., tuple[int, list[str], str]]  # the `cli` fixture: argv -> (exit code, stdout lines, stderr)


@dataclass
class Msg:
    """One message of a foreign bag: its topic, kind (fix, imu, mag, text), time [s from EPOCH] and fields."""

    topic: str
    kind: str
    t_s: float
    lat: float = math.nan
    lon: float = math.nan
    status: int = 2
    frame: str = ""
    stamped: bool = True  # False: header stamp 0 (the bag's receive time must do)
    sigma_m: float = 0.02
    text: str = ""


def straight_drive(
    speed_mps: float = 0.5,
    duration_s: float = 20.0,
    fix_hz: int = 10,
    imu_hz: int = 100,
    mag_hz: int = 50,
    fix_topic: str = "/gps/fix",
) -> list[Msg]:
    """A machine driving east from the datum: RTK fixes, a level IMU at rest in yaw, a compass saying east."""
    frame = LocalFrame(*DATUM)
    out = []
    for i in range(round(duration_s * fix_hz)):
        t = i / fix_hz
        lat, lon = frame.to_wgs84(speed_mps * t, 0.0)
        out.append(Msg(fix_topic, "fix", t, lat, lon, frame="gps"))
    out += [Msg("/imu/data", "imu", i / imu_hz, frame="imu_link") for i in range(round(duration_s * imu_hz))]
    out += [Msg("/imu/mag", "mag", i / mag_hz, frame="imu_link") for i in range(round(duration_s * mag_hz))]
    return out


def write_bag(fmt: str, path: Path, msgs: Iterable[Msg], *, latency_s: float = 0.002) -> Path:
    """A ROS 1 .bag or a ROS 2 bag directory of `msgs`, received `latency_s` after their stamps."""
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC if fmt == "ros1" else Stores.ROS2_HUMBLE)
    T = ts.types
    serialize = ts.serialize_ros1 if fmt == "ros1" else ts.serialize_cdr
    if fmt == "ros1":
        from rosbags.rosbag1 import Writer as Writer1

        writer: Any = Writer1(path)
    else:
        from rosbags.rosbag2 import Writer as Writer2

        writer = Writer2(path, version=8)
    conv = LocalFrame(*DATUM).convergence_rad

    def header(ns: int, frame: str) -> Any:
        stamp = T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
        if fmt == "ros1":
            return T["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=frame)
        return T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)

    def vec(x: float, y: float, z: float) -> Any:
        return T["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)

    types = {"fix": "sensor_msgs/msg/NavSatFix", "imu": "sensor_msgs/msg/Imu",
             "mag": "sensor_msgs/msg/MagneticField", "text": "std_msgs/msg/String"}  # fmt: skip
    conns: dict[str, Any] = {}
    with writer:
        for m in sorted(msgs, key=lambda m: m.t_s):
            ty = types[m.kind]
            if m.topic not in conns:
                conns[m.topic] = writer.add_connection(m.topic, ty, typestore=ts)
            ns = EPOCH_NS + round(m.t_s * 1e9)
            h = header(ns if m.stamped else 0, m.frame)
            if m.kind == "fix":
                var = m.sigma_m**2
                msg = T[ty](
                    header=h, status=T["sensor_msgs/msg/NavSatStatus"](status=m.status, service=1),
                    latitude=m.lat, longitude=m.lon, altitude=100.0,
                    position_covariance=np.array([var, 0, 0, 0, var, 0, 0, 0, 4 * var]), position_covariance_type=2,
                )  # fmt: skip
            elif m.kind == "imu":
                msg = T[ty](
                    header=h, orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
                    orientation_covariance=np.array([-1.0] + [0.0] * 8), angular_velocity=vec(0.0, 0.0, 0.0),
                    angular_velocity_covariance=np.zeros(9), linear_acceleration=vec(0.0, 0.0, 9.81),
                    linear_acceleration_covariance=np.zeros(9),
                )  # fmt: skip
            elif m.kind == "mag":
                north = math.pi / 2 + conv  # body +y (left) points north when the machine faces grid east
                msg = T[ty](
                    header=h,
                    magnetic_field=vec(25e-6 * math.cos(north), 25e-6 * math.sin(north), -40e-6),
                    magnetic_field_covariance=np.zeros(9),
                )
            else:
                msg = T[ty](data=m.text)
            writer.write(conns[m.topic], ns + round(latency_s * 1e9), serialize(msg, ty))
    return path


def last_json(lines: list[str]) -> dict[str, Any]:
    return json.loads(lines[-1])
