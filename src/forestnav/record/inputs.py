"""The `/navigator/inputs` channel: every measurement handed to a tick, losslessly, so a record replays.

Three steps, one per place they run:

- `encode(m)` (the control loop): a measurement as a flat tuple of plain values whose first item is
  its type's name, e.g. `("Imu", t_s, gx, gy, gz, ax, ay, az)`; cheap to build and to pickle;
- `inputs_format.format_inputs(t_s, entries)` (the writer process): the tick's entries as JSON text,
  formatted by hand;
- `decode(obj)` (a reader): one parsed JSON input back as its measurement.

Floats are written as their `repr`, which JSON reads back to the same double, bit for bit; NaN and
the infinities, which JSON cannot carry as numbers, are the strings "nan", "inf" and "-inf". Enums
are written by name (a fix mode by its label), optional values as null when absent.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from forestnav.core.types import (
    CameraFrame,
    Engage,
    EStop,
    FixMode,
    GnssFix,
    GnssHeading,
    Imu,
    LinkHealth,
    MagField,
    Measurement,
    MissionUpdate,
    ObstacleBox,
    ObstacleBoxes,
    PersonDetection,
    PersonDetections,
    PointCloud,
)

Entry = tuple[Any, ...]
UNSUPPORTED = "?"  # first item of the entry of a measurement type this module does not know (and inputs_format)


def _f(v: Any) -> float:
    """A recorded float back (numbers, or the strings of the non-finite values)."""
    if isinstance(v, bool) or not isinstance(v, int | float | str):
        raise ValueError(f"expected a number, got {v!r}")
    return float(v)


def _fo(v: Any) -> float | None:
    return None if v is None else _f(v)


def _bool(v: Any) -> bool:
    if not isinstance(v, bool):
        raise ValueError(f"expected true or false, got {v!r}")
    return v


def _vec3(v: Any) -> tuple[float, float, float]:
    if not isinstance(v, list) or len(v) != 3:
        raise ValueError(f"expected three numbers, got {v!r}")
    return (_f(v[0]), _f(v[1]), _f(v[2]))


# ---------------------------------------------------------------------------- the loop's side


def _fix(m: GnssFix) -> Entry:
    # the same layout as the writer's GNSS row, so the writer derives /gnss/fix from it
    return ("GnssFix", m.t_s, m.lat_deg, m.lon_deg, m.alt_m, m.mode.label, m.h_sigma_m, m.speed_mps, m.course_rad)


def _boxes(m: ObstacleBoxes) -> Entry:
    return ("ObstacleBoxes", m.t_s, tuple((b.x_m, b.y_m, b.length_m, b.width_m, b.yaw_rad) for b in m.boxes))


def _people(m: PersonDetections) -> Entry:
    return ("PersonDetections", m.t_s, tuple((p.x_m, p.y_m) for p in m.people))


ENCODERS: dict[type, Callable[[Any], Entry]] = {
    Imu: lambda m: ("Imu", m.t_s, *m.gyro_radps, *m.accel_mps2),  # flat: a third cheaper to pickle than nested
    MagField: lambda m: ("MagField", m.t_s, *m.field_ut),
    GnssFix: _fix,
    GnssHeading: lambda m: ("GnssHeading", m.t_s, m.yaw_rad, m.sigma_rad),
    ObstacleBoxes: _boxes,
    PersonDetections: _people,
    EStop: lambda m: ("EStop", m.t_s, m.pressed, m.reset),
    LinkHealth: lambda m: ("LinkHealth", m.t_s, m.ok, m.reason),
    Engage: lambda m: ("Engage", m.t_s, m.engaged),
    MissionUpdate: lambda m: ("MissionUpdate", m.t_s, m.waypoints),
}


# raw sensor data the navigator never reads: the perception stage derives the boxes and people it does read,
# and those are the inputs a replay needs (the recorder keeps a scan a second on /lidar/points for the eye)
RAW_TYPES: frozenset[type] = frozenset({PointCloud, CameraFrame})


def encode(m: Measurement) -> Entry:
    """The measurement as an entry of plain values (an unknown type as a marked entry: the run goes on)."""
    enc = ENCODERS.get(type(m))
    return enc(m) if enc is not None else (UNSUPPORTED, type(m).__name__)


# ---------------------------------------------------------------------------- a reader's side


def _decode_fix(d: Mapping[str, Any]) -> GnssFix:
    mode = d["mode"]
    if mode not in ("none", "single", "dgps", "rtk_float", "rtk_fixed"):
        raise ValueError(f"unknown fix mode {mode!r}")
    return GnssFix(
        _f(d["t_s"]), _f(d["lat_deg"]), _f(d["lon_deg"]), _f(d["alt_m"]), FixMode.from_name(mode),
        _f(d["h_sigma_m"]), _fo(d["speed_mps"]), _fo(d["course_rad"]),
    )  # fmt: skip


def _decode_boxes(d: Mapping[str, Any]) -> ObstacleBoxes:
    boxes = tuple(
        ObstacleBox(_f(b["x_m"]), _f(b["y_m"]), _f(b["length_m"]), _f(b["width_m"]), _f(b["yaw_rad"]))
        for b in d["boxes"]
    )
    return ObstacleBoxes(_f(d["t_s"]), boxes)


def _decode_mission(d: Mapping[str, Any]) -> MissionUpdate:
    return MissionUpdate(_f(d["t_s"]), tuple((_f(x), _f(y)) for x, y in d["waypoints"]))


def _decode_link(d: Mapping[str, Any]) -> LinkHealth:
    reason = d["reason"]
    if not isinstance(reason, str):
        raise ValueError(f"expected a reason text, got {reason!r}")
    return LinkHealth(_f(d["t_s"]), _bool(d["ok"]), reason)


_DECODERS: dict[str, Callable[[Mapping[str, Any]], Measurement]] = {
    "Imu": lambda d: Imu(_f(d["t_s"]), _vec3(d["gyro_radps"]), _vec3(d["accel_mps2"])),
    "MagField": lambda d: MagField(_f(d["t_s"]), _vec3(d["field_ut"])),
    "GnssFix": _decode_fix,
    "GnssHeading": lambda d: GnssHeading(_f(d["t_s"]), _f(d["yaw_rad"]), _f(d["sigma_rad"])),
    "ObstacleBoxes": _decode_boxes,
    "PersonDetections": lambda d: PersonDetections(
        _f(d["t_s"]), tuple(PersonDetection(_f(p["x_m"]), _f(p["y_m"])) for p in d["people"])
    ),
    "EStop": lambda d: EStop(_f(d["t_s"]), _bool(d["pressed"]), _bool(d["reset"])),
    "LinkHealth": _decode_link,
    "Engage": lambda d: Engage(_f(d["t_s"]), _bool(d["engaged"])),
    "MissionUpdate": _decode_mission,
}


def decode(obj: Any) -> Measurement:
    """One recorded input back as its measurement; ValueError names what is wrong with it."""
    if not isinstance(obj, Mapping):
        raise ValueError(f"an input must be a JSON object, got {type(obj).__name__}")
    kind = obj.get("type")
    dec = _DECODERS.get(kind) if isinstance(kind, str) else None
    if dec is None:
        raise ValueError(f"input of type {kind!r}, which this forestnav cannot rebuild")
    try:
        return dec(obj)
    except KeyError as err:
        raise ValueError(f"{kind} input without {err.args[0]!r}") from None
    except (TypeError, IndexError) as err:
        raise ValueError(f"malformed {kind} input ({err})") from None
