"""A forestnav MCAP record as a ROS 1 bag or a ROS 2 bag of standard messages (`forestnav export`).

Topics written (rosbags writes them: no ROS install needed):

| topic | type | from the record |
|---|---|---|
| `/gps/fix` | `sensor_msgs/NavSatFix` | every `GnssFix` input, frame `gnss_antenna` |
| `/imu/data` | `sensor_msgs/Imu` | every `Imu` input (body FLU), frame `base_link`; no orientation (covariance[0] -1) |
| `/imu/mag` | `sensor_msgs/MagneticField` | every `MagField` input, µT × 1e-6 = T, frame `base_link` |
| `/odom` | `nav_msgs/Odometry` | the estimate each tick, frame `odom` (the mission's local ENU), child `base_link` |
| `/cmd_vel` | `geometry_msgs/Twist` | the command each tick (v, w) |
| `/truth/pose` | `geometry_msgs/PoseStamped` | the simulator's true pose each tick, when recorded, frame `odom` |
| `/forestnav/setup`, `/forestnav/inputs`, `/forestnav/decision` | `std_msgs/String` | the contract (bags.contract) |

NavSatFix status from the fix mode as the ROS node publishes it (`forestnav.ros.convert.navsat_status`): none -> -1
STATUS_NO_FIX, single -> 0 STATUS_FIX, dgps -> 1 STATUS_SBAS_FIX, rtk_float and rtk_fixed -> 2 STATUS_GBAS_FIX
(service GPS). The covariance is diagonal from h_sigma_m (east and north h_sigma², up 4 h_sigma², as the record's
`/gnss/fix` holds it) with `position_covariance_type` 2 DIAGONAL_KNOWN, or zeros with type 0 UNKNOWN when
h_sigma_m is not finite. Read back (the node, bags.replay), status 2 is rtk_fixed when h_sigma ≤
`convert.RTK_FIXED_SIGMA_M` (0.05 m), else rtk_float.

Times: ROS time = `EPOCH_NS` + the record's time. A message's bag time is the record's log time (the tick
that handed it to the navigator); a header stamp is the measurement's own time (a sensor's stamp) or, for
/odom and /truth/pose, the tick's. ROS 1 writes `OUT.bag` (".bag" added when missing); ROS 2 writes a bag
directory `OUT` with MCAP storage (rosbags writes it; rosbag2 format version 8, which Humble's reader takes)
and the Humble message definitions. The record is read message by message (bounded memory).
"""

from __future__ import annotations

import contextlib
import json
import math
import shutil
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from forestnav.bags import contract as C
from forestnav.core.errors import ConfigError, ForestnavError
from forestnav.core.inputs import check_out_file
from forestnav.core.types import GnssFix, Imu, MagField
from forestnav.record import sink as S
from forestnav.record.replay import recorded_decision, tick_inputs
from forestnav.record.writer import RecordError
from forestnav.ros.convert import navsat_status

EPOCH_S = 1_700_000_000  # ROS time of a record's t = 0 s: 2023-11-14T22:13:20Z (a record's clock starts at 0)
EPOCH_NS = EPOCH_S * 1_000_000_000
FORMATS = ("ros1", "ros2")

T_FIX = "/gps/fix"
T_IMU = "/imu/data"
T_MAG = "/imu/mag"
T_ODOM = "/odom"
T_CMD_VEL = "/cmd_vel"
T_TRUTH = "/truth/pose"
FRAME_LOCAL = "odom"  # the mission's local ENU frame about the datum (forestnav's estimate is GNSS-fused: no drift)
FRAME_BASE = "base_link"
FRAME_GNSS = "gnss_antenna"

NAVSATFIX = "sensor_msgs/msg/NavSatFix"
IMU = "sensor_msgs/msg/Imu"
MAGNETICFIELD = "sensor_msgs/msg/MagneticField"
ODOMETRY = "nav_msgs/msg/Odometry"
TWIST = "geometry_msgs/msg/Twist"
POSESTAMPED = "geometry_msgs/msg/PoseStamped"
STRING = "std_msgs/msg/String"

SERVICE_GPS = 1
COVARIANCE_TYPE_UNKNOWN, COVARIANCE_TYPE_DIAGONAL_KNOWN = 0, 2
UNKNOWN_VARIANCE = 1e6  # Odometry z, roll and pitch: not estimated (robot_localization's convention for 2-D)
_READ_TOPICS = (S.T_INPUTS, S.T_POSE, S.T_TRUE_POSE, S.T_STATE, S.T_COMMAND, S.T_SAFETY)


def bag_path(fmt: str, out: str | Path) -> Path:
    """Where `export --to fmt OUT` writes: OUT.bag for ROS 1 (OUT when it ends in .bag), the directory OUT for ROS 2."""
    p = Path(out)
    if fmt == "ros1" and p.suffix != ".bag":
        return p.with_name(p.name + ".bag")
    return p


def check_out(fmt: str, out: str | Path) -> Path:
    """The bag's path once it does not exist and its folder can be written; ConfigError otherwise (before the work)."""
    if fmt not in FORMATS:
        raise ConfigError(f"--to {fmt!r}: expected one of {', '.join(FORMATS)}")
    p = bag_path(fmt, out)
    if fmt == "ros2" and p.suffix == ".bag":
        raise ConfigError(f"{p}: a ROS 2 bag is a directory, and a name ending in .bag reads as a ROS 1 bag")
    if p.exists() or p.is_symlink():
        raise ConfigError(f"{p}: exists; not overwriting it (remove it or give another name)")
    check_out_file(p, "OUT")  # the folder exists and takes a new entry (probed, then removed)
    return p


def ros_ns(t_s: float | None, fallback_ns: int) -> int:
    """A record time as ROS time (ns); a missing or non-finite time takes the fallback (a bag time)."""
    if t_s is None or not math.isfinite(t_s):
        return fallback_ns
    return max(0, EPOCH_NS + round(t_s * 1e9))


def _f(v: Any) -> float:
    return math.nan if v is None else float(v)


class BagWriter:
    """A ROS 1 or ROS 2 bag being written with rosbags: one connection a topic, messages counted a topic."""

    def __init__(self, fmt: str, path: Path) -> None:
        from rosbags.typesys import Stores, get_typestore

        self.fmt, self.path = fmt, path
        self.ros1 = fmt == "ros1"
        self.typestore = get_typestore(Stores.ROS1_NOETIC if self.ros1 else Stores.ROS2_HUMBLE)
        self.types: Mapping[str, Any] = self.typestore.types
        self._seq_header = "seq" in {f[0] for f in self.typestore.fielddefs["std_msgs/msg/Header"][1]}
        self._serialize: Callable[[Any, str], Any] = (
            self.typestore.serialize_ros1 if self.ros1 else self.typestore.serialize_cdr
        )
        self._conns: dict[str, Any] = {}
        self.msgtypes: dict[str, str] = {}
        self.counts: dict[str, int] = {}
        if self.ros1:
            from rosbags.rosbag1 import Writer as Writer1

            self._writer: Any = Writer1(path)
            self.storage = "ros1"
        else:
            from rosbags.rosbag2 import StoragePlugin
            from rosbags.rosbag2 import Writer as Writer2

            self._writer = Writer2(path, version=8, storage_plugin=StoragePlugin.MCAP)
            self.storage = "mcap"
        self._opened = False

    def open(self) -> None:
        try:
            self._writer.open()
        except Exception as err:  # rosbags' WriterError, or the OSError of a folder gone
            raise RecordError(f"{self.path}: cannot write the bag ({type(err).__name__}: {err})") from None
        self._opened = True

    def header(self, stamp_ns: int, frame: str) -> Any:
        T = self.types
        stamp = T["builtin_interfaces/msg/Time"](sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)
        if self._seq_header:
            return T["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=frame)
        return T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)

    def write(self, topic: str, msgtype: str, bag_ns: int, msg: Any, *, latching: bool = False) -> None:
        try:
            conn = self._conns.get(topic)
            if conn is None:
                kw = {"latching": 1} if self.ros1 and latching else {}
                conn = self._conns[topic] = self._writer.add_connection(topic, msgtype, typestore=self.typestore, **kw)
                self.msgtypes[topic] = msgtype
                self.counts[topic] = 0
            if self._seq_header and hasattr(msg, "header"):
                msg.header.seq = self.counts[topic]  # ROS 1 numbers a topic's messages from 0
            self._writer.write(conn, bag_ns, self._serialize(msg, msgtype))
        except ForestnavError:
            raise
        except Exception as err:  # a full disk (OSError), a value the message type cannot hold (serde errors)
            raise RecordError(f"{self.path}: cannot write a {topic} message ({type(err).__name__}: {err})") from None
        self.counts[topic] += 1

    def close(self) -> None:
        try:
            self._writer.close()
        except Exception as err:
            raise RecordError(f"{self.path}: cannot finish the bag ({type(err).__name__}: {err})") from None

    def abort(self) -> None:
        """Drop the half-written bag: a bag that was never finished must not look like one that was."""
        if self._opened:
            with contextlib.suppress(Exception):  # the bag is removed next; what matters is the first error
                self._writer.abort()
        if self.path.is_dir() and not self.path.is_symlink():
            shutil.rmtree(self.path, ignore_errors=True)
        elif self.path.exists():
            self.path.unlink(missing_ok=True)


# ---------------------------------------------------------------------------- standard messages


def _vec(T: Mapping[str, Any], x: float, y: float, z: float) -> Any:
    return T["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)


def _quat(T: Mapping[str, Any], z: float, w: float) -> Any:
    return T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=z, w=w)


def _pose(T: Mapping[str, Any], m: Mapping[str, Any]) -> Any:
    """A record's foxglove pose ({position, orientation}) as geometry_msgs/Pose."""
    pos, q = m["position"], m["orientation"]
    return T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](x=_f(pos["x"]), y=_f(pos["y"]), z=_f(pos.get("z", 0.0))),
        orientation=T["geometry_msgs/msg/Quaternion"](x=_f(q["x"]), y=_f(q["y"]), z=_f(q["z"]), w=_f(q["w"])),
    )


def navsatfix(bag: BagWriter, fix: GnssFix, stamp_ns: int) -> Any:
    T = bag.types
    sigma = fix.h_sigma_m
    if math.isfinite(sigma) and sigma >= 0.0:
        var = sigma * sigma
        cov, ctype = np.array([var, 0, 0, 0, var, 0, 0, 0, 4.0 * var], dtype=np.float64), COVARIANCE_TYPE_DIAGONAL_KNOWN
    else:
        cov, ctype = np.zeros(9, dtype=np.float64), COVARIANCE_TYPE_UNKNOWN
    return T[NAVSATFIX](
        header=bag.header(stamp_ns, FRAME_GNSS),
        status=T["sensor_msgs/msg/NavSatStatus"](status=navsat_status(fix.mode), service=SERVICE_GPS),
        latitude=fix.lat_deg, longitude=fix.lon_deg, altitude=fix.alt_m,
        position_covariance=cov, position_covariance_type=ctype,
    )  # fmt: skip


def imu(bag: BagWriter, m: Imu, stamp_ns: int) -> Any:
    T = bag.types
    no_orientation = np.zeros(9, dtype=np.float64)
    no_orientation[0] = -1.0  # sensor_msgs/Imu: element 0 at -1 says there is no orientation estimate
    return T[IMU](
        header=bag.header(stamp_ns, FRAME_BASE), orientation=_quat(T, 0.0, 1.0), orientation_covariance=no_orientation,
        angular_velocity=_vec(T, *m.gyro_radps), angular_velocity_covariance=np.zeros(9, dtype=np.float64),
        linear_acceleration=_vec(T, *m.accel_mps2), linear_acceleration_covariance=np.zeros(9, dtype=np.float64),
    )  # fmt: skip


def magnetic_field(bag: BagWriter, m: MagField, stamp_ns: int) -> Any:
    T = bag.types
    bx, by, bz = (v * 1e-6 for v in m.field_ut)  # µT -> T
    return T[MAGNETICFIELD](
        header=bag.header(stamp_ns, FRAME_BASE), magnetic_field=_vec(T, bx, by, bz),
        magnetic_field_covariance=np.zeros(9, dtype=np.float64),
    )  # fmt: skip


def odometry(bag: BagWriter, pose: Mapping[str, Any], state: Mapping[str, Any], stamp_ns: int) -> Any:
    T = bag.types
    cov = np.zeros(36, dtype=np.float64)
    cxx, cxy, cyy = (_f(v) for v in state["cov_xy_m2"])
    cov[0], cov[1], cov[6], cov[7] = cxx, cxy, cxy, cyy
    cov[14] = cov[21] = cov[28] = UNKNOWN_VARIANCE
    cov[35] = _f(state["var_yaw_rad2"])
    twist = T["geometry_msgs/msg/Twist"](
        linear=_vec(T, _f(state["v_mps"]), 0.0, 0.0), angular=_vec(T, 0.0, 0.0, _f(state["w_radps"]))
    )
    return T[ODOMETRY](
        header=bag.header(stamp_ns, FRAME_LOCAL), child_frame_id=FRAME_BASE,
        pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=_pose(T, pose["pose"]), covariance=cov),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36, dtype=np.float64)),
    )  # fmt: skip


def cmd_vel(bag: BagWriter, command: Mapping[str, Any]) -> Any:
    T = bag.types
    return T[TWIST](linear=_vec(T, _f(command["v_mps"]), 0.0, 0.0), angular=_vec(T, 0.0, 0.0, _f(command["w_radps"])))


def pose_stamped(bag: BagWriter, pose: Mapping[str, Any], stamp_ns: int) -> Any:
    return bag.types[POSESTAMPED](header=bag.header(stamp_ns, FRAME_LOCAL), pose=_pose(bag.types, pose["pose"]))


def string(bag: BagWriter, text: str) -> Any:
    return bag.types[STRING](data=text)


# ---------------------------------------------------------------------------- the export


@dataclass(frozen=True)
class ExportResult:
    record: Path
    out: Path
    format: str  # ros1 or ros2
    storage: str  # ros1 (a .bag file) or mcap (a ROS 2 bag directory's storage)
    ticks: int
    topics: dict[str, tuple[str, int]]  # topic -> (message type, messages written)

    def to_json(self) -> dict[str, Any]:
        """`record, out, format, storage, ticks, messages` (all topics) and `topics: {topic: {type, count}}`."""
        return {
            "record": str(self.record),
            "out": str(self.out),
            "format": self.format,
            "storage": self.storage,
            "ticks": self.ticks,
            "messages": sum(n for _, n in self.topics.values()),
            "topics": {t: {"type": ty, "count": n} for t, (ty, n) in sorted(self.topics.items())},
        }


def _record_messages(reader: Any) -> Iterator[tuple[str, int, bytes]]:
    for _schema, channel, message in reader.iter_messages(topics=list(_READ_TOPICS), log_time_order=False):
        yield channel.topic, message.log_time, message.data  # file order: the order the run wrote them


def export_record(
    record: str | Path, fmt: str, out: str | Path, *, on_tick: Callable[[int], None] | None = None
) -> ExportResult:
    """Write the record as a bag at `check_out(fmt, out)`; RecordError (nothing left behind) when it cannot."""
    from forestnav.record.reader import open_record

    rec = Path(record)
    path = check_out(fmt, out)
    with open_record(rec) as (reader, metadata):
        setup = metadata.get(S.SETUP_METADATA)
        if setup is None:
            raise RecordError(
                f"{rec}: no {S.SETUP_METADATA} metadata: it was written by an older forestnav, which did not record"
                " the navigator's setup and inputs, and cannot be exported"
            )
        bag = BagWriter(fmt, path)
        bag.open()
        try:
            ticks = _export(rec, bag, setup, _record_messages(reader), on_tick)
            bag.close()
        except BaseException:
            bag.abort()
            raise
    if ticks == 0:
        _remove(path)
        raise RecordError(f"{rec}: no tick was recorded (no {S.T_INPUTS} messages): nothing to export")
    return ExportResult(rec, path, fmt, bag.storage, ticks, {t: (bag.msgtypes[t], n) for t, n in bag.counts.items()})


def _remove(path: Path) -> None:
    if path.is_dir():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)


def _export(
    rec: Path,
    bag: BagWriter,
    setup: Mapping[str, str],
    messages: Iterator[tuple[str, int, bytes]],
    on_tick: Callable[[int], None] | None,
) -> int:
    """Write the record's messages (file order) as the bag's; the number of ticks."""
    ticks = 0
    pose: dict[str, Any] | None = None
    state: dict[str, Any] | None = None
    command: dict[str, Any] | None = None
    for topic, log_ns, data in messages:
        bag_ns = EPOCH_NS + log_ns
        if topic == S.T_INPUTS:
            text = data.decode("utf-8")
            if ticks == 0:  # latched: a node subscribing late still gets it
                bag.write(C.SETUP_TOPIC, STRING, bag_ns, string(bag, C.setup_text_of(setup)), latching=True)
            bag.write(C.INPUTS_TOPIC, STRING, bag_ns, string(bag, text))
            try:
                _t, ms = tick_inputs(json.loads(text))
            except (KeyError, TypeError, ValueError) as err:
                raise RecordError(f"{rec}: tick {ticks}: cannot rebuild its inputs ({err})") from None
            for m in ms:
                if isinstance(m, Imu):
                    bag.write(T_IMU, IMU, bag_ns, imu(bag, m, ros_ns(m.t_s, bag_ns)))
                elif isinstance(m, GnssFix):
                    bag.write(T_FIX, NAVSATFIX, bag_ns, navsatfix(bag, m, ros_ns(m.t_s, bag_ns)))
                elif isinstance(m, MagField):
                    bag.write(T_MAG, MAGNETICFIELD, bag_ns, magnetic_field(bag, m, ros_ns(m.t_s, bag_ns)))
            ticks += 1
            if on_tick is not None:
                on_tick(ticks)
            continue
        msg = json.loads(data)
        if topic == S.T_POSE:
            pose = msg
        elif topic == S.T_TRUE_POSE:
            bag.write(T_TRUTH, POSESTAMPED, bag_ns, pose_stamped(bag, msg, bag_ns))
        elif topic == S.T_STATE:
            if pose is None:
                raise RecordError(f"{rec}: a {S.T_STATE} message at {log_ns * 1e-9:.3f} s without its {S.T_POSE}")
            state = msg
            bag.write(T_ODOM, ODOMETRY, bag_ns, odometry(bag, pose, msg, bag_ns))
            pose = None
        elif topic == S.T_COMMAND:
            command = msg
            bag.write(T_CMD_VEL, TWIST, bag_ns, cmd_vel(bag, msg))
        elif topic == S.T_SAFETY:
            if state is None or command is None:
                raise RecordError(
                    f"{rec}: a {S.T_SAFETY} message at {log_ns * 1e-9:.3f} s without its state and command"
                )
            k = bag.counts.get(C.DECISION_TOPIC, 0)
            try:
                decision = recorded_decision(k, state, command, msg)
            except RecordError as err:
                raise RecordError(f"{rec}: {err}") from None
            bag.write(C.DECISION_TOPIC, STRING, bag_ns, string(bag, C.decision_text_of(_f(state["t_s"]), decision)))
            state = command = None
    return ticks
