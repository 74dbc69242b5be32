"""The /navigator/inputs channel: every Measurement type through the recorder and back, bit for bit."""

from __future__ import annotations

import dataclasses
import json
import math
import struct
import typing
from pathlib import Path
from typing import Any

import pytest

from forestnav.core.types import (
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
)
from forestnav.record import sink as S
from forestnav.record.inputs import ENCODERS, RAW_TYPES, decode
from forestnav.record.reader import open_record, read_record
from forestnav.record.writer import RunRecorder

# floats a text format gets wrong: a tenth, a third, signed zero, subnormals, extremes, NaN and infinities
AWKWARD = (0.1, 1.0 / 3.0, -0.0, 5e-324, 2.2250738585072014e-308, 1.7976931348623157e308, -1e-17, 123456789.12345679)

EVERY_TYPE: list[Measurement] = [
    GnssFix(0.1, 40.20330904676221, -8.41029807927025, 50.000000000000014, FixMode.RTK_FIXED, 0.015, None, None),
    GnssFix(0.2, 1.0 / 3.0, -0.0, 5e-324, FixMode.RTK_FLOAT, math.inf, 0.7999999999999999, -3.141592653589793),
    GnssFix(0.3, 0.1, 0.2, 0.30000000000000004, FixMode.NONE, math.nan, math.nan, -math.inf),
    GnssHeading(0.15, 1.5707963267948966, math.nan),
    GnssHeading(0.25, -0.0, 0.004363323129985824),
    Imu(0.01, AWKWARD[:3], AWKWARD[3:6]),
    Imu(0.02, (math.nan, math.inf, -math.inf), (AWKWARD[6], AWKWARD[7], 9.80665)),
    MagField(0.05, (-7.285080167492301, 8.588019519937593, -31.267694459412493)),
    ObstacleBoxes(0.1, (ObstacleBox(9.382959611743939, 0.26363971894379595, 1.96, 1.90, 0.7853981633974483),
                        ObstacleBox(-0.0, 1e-300, 2.0, 2.0))),
    ObstacleBoxes(0.2, ()),
    PersonDetections(0.1, (PersonDetection(11.999999999999998, -0.1),)),
    PersonDetections(0.2, ()),
    EStop(0.05, True, False),
    EStop(0.10, False, True),
    LinkHealth(0.05, False, 'no ack for 3 frames: "levels" \\ lost'),
    LinkHealth(0.10, True),
    Engage(0.05, True),
    Engage(0.10, False),
    MissionUpdate(0.05, ((8.0, 0.0), (8.000000000000002, 1.0 / 3.0))),
    MissionUpdate(0.10, ()),
]  # fmt: skip


def bits(value: Any) -> Any:
    """The value with every float replaced by its 8 bytes, so that == compares bit patterns (NaN included)."""
    if isinstance(value, float):
        return struct.pack("<d", value)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return (type(value).__name__, *(bits(getattr(value, f.name)) for f in dataclasses.fields(value)))
    if isinstance(value, tuple | list):
        return tuple(bits(v) for v in value)
    return value


def recorded_inputs(path: Path) -> list[tuple[float, list[Any]]]:
    with open_record(path) as (reader, _):
        return [
            (m["t_s"], m["inputs"])
            for m in (json.loads(msg.data) for _, _, msg in reader.iter_messages(topics=[S.T_INPUTS]))
        ]


def test_every_measurement_type_has_an_encoder() -> None:
    assert set(typing.get_args(Measurement)) - RAW_TYPES == set(ENCODERS)
    assert not RAW_TYPES & set(ENCODERS)  # clouds and depth frames are not inputs: their boxes and people are
    assert {type(m) for m in EVERY_TYPE} == set(ENCODERS)


@pytest.mark.parametrize("background", [False, True], ids=["inline", "writer_process"])
def test_every_measurement_type_reads_back_bit_identical(tmp_path: Path, background: bool) -> None:
    path = tmp_path / "inputs.mcap"
    with RunRecorder(path, background=background) as rec:
        rec.measurements(0.05, EVERY_TYPE[:10])
        rec.measurements(0.1, EVERY_TYPE[10:])
        rec.measurements(0.15, [])
    ticks = recorded_inputs(path)
    assert [t for t, _ in ticks] == [0.05, 0.1, 0.15]
    back = [decode(obj) for _, inputs in ticks for obj in inputs]
    assert len(back) == len(EVERY_TYPE) == 20
    assert [type(m) for m in back] == [type(m) for m in EVERY_TYPE]  # in the order they were handed over
    assert bits(back) == bits(EVERY_TYPE)
    assert math.copysign(1.0, back[8].boxes[1].x_m) == -1.0  # -0.0 stays negative
    assert back[5].accel_mps2[0] == 5e-324 and back[0].speed_mps is None  # a subnormal; an absent speed


def test_non_finite_floats_are_strings_and_the_message_is_strict_json(tmp_path: Path) -> None:
    path = tmp_path / "nonfinite.mcap"
    with RunRecorder(path, background=False) as rec:
        rec.measurements(0.02, [EVERY_TYPE[6], EVERY_TYPE[3]])
    with open_record(path) as (reader, _):
        raw = next(msg.data for _, _, msg in reader.iter_messages(topics=[S.T_INPUTS]))

    def refuse(token: str) -> None:
        raise ValueError(f"non-standard JSON token {token}")

    msg = json.loads(raw, parse_constant=refuse)  # NaN / Infinity tokens would raise here
    imu, heading = msg["inputs"]
    assert imu["gyro_radps"] == ["nan", "inf", "-inf"]
    assert imu["accel_mps2"] == [-1e-17, 123456789.12345679, 9.80665]
    assert heading == {"type": "GnssHeading", "t_s": 0.15, "yaw_rad": 1.5707963267948966, "sigma_rad": "nan"}


def test_the_gnss_lidar_and_people_channels_come_from_the_same_inputs(tmp_path: Path) -> None:
    path = tmp_path / "derived.mcap"
    with RunRecorder(path, background=False) as rec:
        rec.measurements(0.1, EVERY_TYPE)
    back = read_record(path)
    assert back.counts[S.T_INPUTS] == 1
    assert back.counts[S.T_GNSS] == back.counts[S.T_GNSS_STATUS] == 3
    assert back.counts[S.T_BOXES] == 2 and back.counts[S.T_PEOPLE] == 2
    assert list(back.gnss["lat"][:2]) == [40.20330904676221, 1.0 / 3.0]
    assert back.gnss["mode"] == ["rtk_fixed", "rtk_float", "none"]
    assert back.boxes[0][1][0]["x_m"] == 9.382959611743939


@dataclasses.dataclass(frozen=True)
class Wind:
    t_s: float
    speed_mps: float


def test_an_unknown_measurement_type_is_marked_and_does_not_stop_the_run(tmp_path: Path) -> None:
    path = tmp_path / "unknown.mcap"
    with RunRecorder(path, background=False) as rec:
        rec.measurements(0.1, [EStop(0.1, False), Wind(0.1, 3.0)])  # type: ignore[list-item]
    (_, inputs), = recorded_inputs(path)
    assert inputs[1] == {"type": "Wind", "unsupported": True}
    assert decode(inputs[0]) == EStop(0.1, False, False)
    with pytest.raises(ValueError, match="'Wind', which this forestnav cannot rebuild"):
        decode(inputs[1])


@pytest.mark.parametrize(
    ("obj", "problem"),
    [
        ({"type": "Imu", "t_s": 0.1, "gyro_radps": [0.0, 0.0]}, "expected three numbers"),
        ({"type": "EStop", "t_s": 0.1, "pressed": 1, "reset": False}, "expected true or false"),
        ({"type": "GnssFix", "t_s": 0.1, "mode": "rtk_fixed"}, "GnssFix input without 'lat_deg'"),
        ({"type": "GnssFix", "t_s": 0.1, "lat_deg": 1, "lon_deg": 1, "alt_m": 0, "mode": "rtk", "h_sigma_m": 1,
          "speed_mps": None, "course_rad": None}, "unknown fix mode 'rtk'"),
        ({"type": "MagField", "t_s": "soon", "field_ut": [1, 2, 3]}, "could not convert"),
        ([1, 2], "must be a JSON object"),
    ],
)  # fmt: skip
def test_a_malformed_input_is_a_value_error_naming_the_problem(obj: Any, problem: str) -> None:
    with pytest.raises(ValueError, match=problem):
        decode(obj)
