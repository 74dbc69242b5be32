"""Entries of the `/navigator/inputs` channel (record/inputs.py makes them) as JSON text, by hand.

This half runs in the writer process, which imports nothing of forestnav's core: its start-up
delays the first write. One tick's message is `{"t_s": T, "inputs": [INPUT, ...]}`, each input a
JSON object with its type's name under "type" and the measurement's fields under their names.
Floats are their repr (read back to the same double); NaN and the infinities, which JSON numbers
cannot be, are the strings "nan", "inf" and "-inf".
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from typing import Any

Entry = tuple[Any, ...]
UNSUPPORTED = "?"  # as record/inputs.py marks a measurement type it does not know

_isfinite = math.isfinite


def _x(v: float) -> str:
    """A float as JSON text that reads back bit-identical (non-finite values as strings)."""
    v = float(v)
    if _isfinite(v):
        return repr(v)
    return '"nan"' if v != v else ('"inf"' if v > 0.0 else '"-inf"')


def _xo(v: float | None) -> str:
    return "null" if v is None else _x(v)


def _b(v: bool) -> str:
    return "true" if v else "false"


# Templates take %r for floats: repr is the shortest text that reads back to the same double. The fast path
# formats a whole entry at once when its floats sum to a finite Python float (so none is NaN, infinite or a
# numpy scalar, whose repr is not JSON); otherwise each value goes through _x.
_IMU = '{"type":"Imu","t_s":%r,"gyro_radps":[%r,%r,%r],"accel_mps2":[%r,%r,%r]}'
_IMU_X = _IMU.replace("%r", "%s")
_MAG = '{"type":"MagField","t_s":%r,"field_ut":[%r,%r,%r]}'
_MAG_X = _MAG.replace("%r", "%s")
_FIX = (
    '{"type":"GnssFix","t_s":%s,"lat_deg":%s,"lon_deg":%s,"alt_m":%s,"mode":%s,"h_sigma_m":%s,'
    '"speed_mps":%s,"course_rad":%s}'
)
_HEADING = '{"type":"GnssHeading","t_s":%s,"yaw_rad":%s,"sigma_rad":%s}'
_BOX = '{"x_m":%r,"y_m":%r,"length_m":%r,"width_m":%r,"yaw_rad":%r}'
_BOX_X = _BOX.replace("%r", "%s")
_PERSON = '{"x_m":%r,"y_m":%r}'
_PERSON_X = _PERSON.replace("%r", "%s")
_ESTOP = '{"type":"EStop","t_s":%s,"pressed":%s,"reset":%s}'
_LINK = '{"type":"LinkHealth","t_s":%s,"ok":%s,"reason":%s}'
_ENGAGE = '{"type":"Engage","t_s":%s,"engaged":%s}'
_BOXES = '{"type":"ObstacleBoxes","t_s":%s,"boxes":[%s]}'
_PEOPLE = '{"type":"PersonDetections","t_s":%s,"people":[%s]}'
_MISSION = '{"type":"MissionUpdate","t_s":%s,"waypoints":[%s]}'
_UNSUPPORTED = '{"type":%s,"unsupported":true}'
_TICK = '{"t_s":%s,"inputs":[%s]}'


def _plain_finite(total: Any) -> bool:
    return type(total) is float and _isfinite(total)


def _format_imu(e: Entry) -> str:
    _, t, g0, g1, g2, a0, a1, a2 = e
    if _plain_finite(t + g0 + g1 + g2 + a0 + a1 + a2):
        return _IMU % (t, g0, g1, g2, a0, a1, a2)
    return _IMU_X % (_x(t), _x(g0), _x(g1), _x(g2), _x(a0), _x(a1), _x(a2))


def _format_mag(e: Entry) -> str:
    _, t, f0, f1, f2 = e
    if _plain_finite(t + f0 + f1 + f2):
        return _MAG % (t, f0, f1, f2)
    return _MAG_X % (_x(t), _x(f0), _x(f1), _x(f2))


def _format_fix(e: Entry) -> str:
    _, t, lat, lon, alt, mode, sigma, speed, course = e
    return _FIX % (_x(t), _x(lat), _x(lon), _x(alt), json.dumps(mode), _x(sigma), _xo(speed), _xo(course))


def _box(b: tuple[float, float, float, float, float]) -> str:
    if _plain_finite(b[0] + b[1] + b[2] + b[3] + b[4]):
        return _BOX % b
    return _BOX_X % tuple(_x(v) for v in b)


def _person(p: tuple[float, float]) -> str:
    return _PERSON % p if _plain_finite(p[0] + p[1]) else _PERSON_X % (_x(p[0]), _x(p[1]))


def _format_boxes(e: Entry) -> str:
    return _BOXES % (_x(e[1]), ",".join([_box(b) for b in e[2]]))


def _format_people(e: Entry) -> str:
    return _PEOPLE % (_x(e[1]), ",".join([_person(p) for p in e[2]]))


def _format_mission(e: Entry) -> str:
    points = ",".join(f"[{_x(x)},{_x(y)}]" for x, y in e[2])
    return _MISSION % (_x(e[1]), points)


_FORMATTERS: dict[str, Callable[[Entry], str]] = {
    "Imu": _format_imu,
    "MagField": _format_mag,
    "GnssFix": _format_fix,
    "GnssHeading": lambda e: _HEADING % (_x(e[1]), _x(e[2]), _x(e[3])),
    "ObstacleBoxes": _format_boxes,
    "PersonDetections": _format_people,
    "EStop": lambda e: _ESTOP % (_x(e[1]), _b(e[2]), _b(e[3])),
    "LinkHealth": lambda e: _LINK % (_x(e[1]), _b(e[2]), json.dumps(e[3])),
    "Engage": lambda e: _ENGAGE % (_x(e[1]), _b(e[2])),
    "MissionUpdate": _format_mission,
    UNSUPPORTED: lambda e: _UNSUPPORTED % json.dumps(e[1]),
}


def format_entry(e: Entry) -> str:
    return _FORMATTERS[e[0]](e)


def format_inputs(t_s: float, entries: Sequence[Entry]) -> str:
    """One tick's message: its time and its inputs in the order the navigator received them."""
    formatters = _FORMATTERS
    return _TICK % (_x(t_s), ",".join([formatters[e[0]](e) for e in entries]))
