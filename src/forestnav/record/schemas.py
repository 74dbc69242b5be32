"""JSON schemas of the recorded channels.

Channels whose content fits one of Foxglove's well-known schemas use that schema's name and
field layout (`foxglove.PoseInFrame`, `foxglove.LocationFix`, `foxglove.SceneUpdate`,
`foxglove.Grid`, `foxglove.Log`), so Foxglove draws them without configuration; the rest are
`forestnav.*` schemas of our own. The schema texts are written here rather than taken from a
package because JSON-encoded channels need only the JSON Schema text, and the layouts are stable.
"""

from __future__ import annotations

import json
from typing import Any

_NUM: dict[str, Any] = {"type": "number"}
_NUM_OR_NULL: dict[str, Any] = {"type": ["number", "null"]}
_INT: dict[str, Any] = {"type": "integer"}
_STR: dict[str, Any] = {"type": "string"}
_BOOL: dict[str, Any] = {"type": "boolean"}


def _obj(**props: Any) -> dict[str, Any]:
    return {"type": "object", "properties": props}


def _arr(items: dict[str, Any]) -> dict[str, Any]:
    return {"type": "array", "items": items}


TIME = _obj(sec={"type": "integer", "minimum": 0}, nsec={"type": "integer", "minimum": 0, "maximum": 999999999})
DURATION = _obj(sec=_INT, nsec={"type": "integer", "minimum": 0, "maximum": 999999999})
VECTOR3 = _obj(x=_NUM, y=_NUM, z=_NUM)
POINT3 = VECTOR3
QUATERNION = _obj(x=_NUM, y=_NUM, z=_NUM, w=_NUM)
POSE = _obj(position=VECTOR3, orientation=QUATERNION)
COLOR = _obj(r=_NUM, g=_NUM, b=_NUM, a=_NUM)
KEY_VALUE = _obj(key=_STR, value=_STR)

POSE_IN_FRAME = _obj(timestamp=TIME, frame_id=_STR, pose=POSE)
LOCATION_FIX = _obj(
    timestamp=TIME,
    frame_id=_STR,
    latitude=_NUM,
    longitude=_NUM,
    altitude=_NUM,
    position_covariance={**_arr(_NUM), "minItems": 9, "maxItems": 9},
    position_covariance_type={"type": "integer", "enum": [0, 1, 2, 3]},  # UNKNOWN, APPROXIMATED, DIAGONAL, KNOWN
)
LINE_PRIMITIVE = _obj(
    type={"type": "integer", "enum": [0, 1, 2]},  # LINE_STRIP, LINE_LOOP, LINE_LIST
    pose=POSE,
    thickness=_NUM,
    scale_invariant=_BOOL,
    points=_arr(POINT3),
    color=COLOR,
    colors=_arr(COLOR),
    indices=_arr(_INT),
)
CUBE_PRIMITIVE = _obj(pose=POSE, size=VECTOR3, color=COLOR)
SPHERE_PRIMITIVE = _obj(pose=POSE, size=VECTOR3, color=COLOR)
SCENE_ENTITY = _obj(
    timestamp=TIME,
    frame_id=_STR,
    id=_STR,
    lifetime=DURATION,
    frame_locked=_BOOL,
    metadata=_arr(KEY_VALUE),
    arrows=_arr({"type": "object"}),
    cubes=_arr(CUBE_PRIMITIVE),
    spheres=_arr(SPHERE_PRIMITIVE),
    cylinders=_arr({"type": "object"}),
    lines=_arr(LINE_PRIMITIVE),
    triangles=_arr({"type": "object"}),
    texts=_arr({"type": "object"}),
    models=_arr({"type": "object"}),
)
SCENE_UPDATE = _obj(
    deletions=_arr(_obj(timestamp=TIME, type={"type": "integer", "enum": [0, 1]}, id=_STR)),
    entities=_arr(SCENE_ENTITY),
)
GRID = _obj(
    timestamp=TIME,
    frame_id=_STR,
    pose=POSE,
    column_count={"type": "integer", "minimum": 0},
    cell_size=_obj(x=_NUM, y=_NUM),
    row_stride={"type": "integer", "minimum": 0},
    cell_stride={"type": "integer", "minimum": 0},
    fields=_arr(_obj(name=_STR, offset={"type": "integer", "minimum": 0}, type=_INT)),
    data={"type": "string", "contentEncoding": "base64"},
)
PACKED_ELEMENT_FIELD = _obj(name=_STR, offset={"type": "integer", "minimum": 0}, type=_INT)
POINT_CLOUD = _obj(
    timestamp=TIME,
    frame_id=_STR,
    pose=POSE,
    point_stride={"type": "integer", "minimum": 0},
    fields=_arr(PACKED_ELEMENT_FIELD),
    data={"type": "string", "contentEncoding": "base64"},
)
LOG = _obj(
    timestamp=TIME,
    level={"type": "integer", "enum": [0, 1, 2, 3, 4, 5]},  # UNKNOWN, DEBUG, INFO, WARNING, ERROR, FATAL
    message=_STR,
    name=_STR,
    file=_STR,
    line={"type": "integer", "minimum": 0},
)

_XY = _arr(_NUM)
SEGMENT = _obj(x0_m=_NUM, y0_m=_NUM, x1_m=_NUM, y1_m=_NUM)
STATE = _obj(
    t_s=_NUM,
    v_mps=_NUM,
    w_radps=_NUM,
    cov_xy_m2={**_arr(_NUM), "minItems": 3, "maxItems": 3},
    var_yaw_rad2=_NUM,
    fix_mode=_STR,
    valid=_BOOL,
    phase=_STR,
    goal_index=_INT,
    filtered_yaw_rad=_NUM,  # the estimator's heading
    raw_yaw_rad=_NUM_OR_NULL,  # compass alone, on ticks that received a magnetometer sample
    true_yaw_rad=_NUM_OR_NULL,
    true_v_mps=_NUM_OR_NULL,
    true_w_radps=_NUM_OR_NULL,
    cte_m=_NUM_OR_NULL,
)
COMMAND = _obj(
    t_s=_NUM,
    v_mps=_NUM,
    w_radps=_NUM,
    wanted_v_mps=_NUM,
    wanted_w_radps=_NUM,
    left_level=_INT,
    right_level=_INT,
)
SAFETY = _obj(
    t_s=_NUM,
    action={"type": "string", "enum": ["go", "slow", "stop"]},
    reason={"type": ["string", "null"]},
    estop_pressed=_BOOL,
    nearest_person_m=_NUM_OR_NULL,
    person_in_radius=_BOOL,
)
GNSS_STATUS = _obj(t_s=_NUM, mode=_STR, h_sigma_m=_NUM, speed_mps=_NUM_OR_NULL, course_rad=_NUM_OR_NULL)
REFERENCE = _obj(t_s=_NUM, goal_index=_INT, segment=SEGMENT, path=_arr(_XY), goal_tolerance_m=_NUM)
MISSION = _obj(
    scenario=_STR,
    datum=_obj(lat=_NUM, lon=_NUM),
    start=_obj(x_m=_NUM, y_m=_NUM, yaw_rad=_NUM),
    waypoints=_arr(_XY),
    segments=_arr(SEGMENT),
    obstacles=_arr(_arr(_XY)),
    people_paths=_arr(_arr(_XY)),
    person_stop_radius_m=_NUM,
)
PERSON_DETECTIONS = _obj(t_s=_NUM, people=_arr(_obj(x_m=_NUM, y_m=_NUM)))
OBSTACLE_BOXES = _obj(t_s=_NUM, boxes=_arr(_obj(x_m=_NUM, y_m=_NUM, length_m=_NUM, width_m=_NUM, yaw_rad=_NUM)))
SUMMARY = _obj(summary={"type": "object"}, error={"type": ["string", "null"]}, interrupted=_BOOL)

# the navigator's inputs: floats as numbers, or "nan" / "inf" / "-inf", which JSON numbers cannot be
_FLOAT: dict[str, Any] = {"type": ["number", "string"]}
_FLOAT_OR_NULL: dict[str, Any] = {"type": ["number", "string", "null"]}
_VEC3 = {**_arr(_FLOAT), "minItems": 3, "maxItems": 3}


def _input(name: str, **props: Any) -> dict[str, Any]:
    return {**_obj(type={"const": name}, t_s=_FLOAT, **props), "required": ["type", "t_s", *props]}


INPUT_TYPES = [
    _input("GnssFix", lat_deg=_FLOAT, lon_deg=_FLOAT, alt_m=_FLOAT,
           mode={"type": "string", "enum": ["none", "single", "dgps", "rtk_float", "rtk_fixed"]},
           h_sigma_m=_FLOAT, speed_mps=_FLOAT_OR_NULL, course_rad=_FLOAT_OR_NULL),
    _input("GnssHeading", yaw_rad=_FLOAT, sigma_rad=_FLOAT),
    _input("Imu", gyro_radps=_VEC3, accel_mps2=_VEC3),
    _input("MagField", field_ut=_VEC3),
    _input("ObstacleBoxes", boxes=_arr(_obj(x_m=_FLOAT, y_m=_FLOAT, length_m=_FLOAT, width_m=_FLOAT, yaw_rad=_FLOAT))),
    _input("PersonDetections", people=_arr(_obj(x_m=_FLOAT, y_m=_FLOAT))),
    _input("EStop", pressed=_BOOL, reset=_BOOL),
    _input("LinkHealth", ok=_BOOL, reason=_STR),
    _input("Engage", engaged=_BOOL),
    _input("MissionUpdate", waypoints=_arr({**_arr(_FLOAT), "minItems": 2, "maxItems": 2})),
    _obj(type=_STR, unsupported={"const": True}),  # a measurement type the recorder did not know
]  # fmt: skip
INPUTS = _obj(t_s=_FLOAT, inputs=_arr({"anyOf": INPUT_TYPES}))

SCHEMAS: dict[str, dict[str, Any]] = {
    "foxglove.PoseInFrame": POSE_IN_FRAME,
    "foxglove.LocationFix": LOCATION_FIX,
    "foxglove.SceneUpdate": SCENE_UPDATE,
    "foxglove.Grid": GRID,
    "foxglove.PointCloud": POINT_CLOUD,
    "foxglove.Log": LOG,
    "forestnav.State": STATE,
    "forestnav.Command": COMMAND,
    "forestnav.Safety": SAFETY,
    "forestnav.GnssStatus": GNSS_STATUS,
    "forestnav.Reference": REFERENCE,
    "forestnav.Mission": MISSION,
    "forestnav.PersonDetections": PERSON_DETECTIONS,
    "forestnav.ObstacleBoxes": OBSTACLE_BOXES,
    "forestnav.RunSummary": SUMMARY,
    "forestnav.Inputs": INPUTS,
}


def schema_bytes(name: str) -> bytes:
    return json.dumps({"title": name, **SCHEMAS[name]}, separators=(",", ":")).encode()
