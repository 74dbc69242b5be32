"""Scenario files (YAML): the contract of DESIGN.md, validated on load.

Required: `name`, `start`, `waypoints`. Everything else is optional with documented
defaults. Every problem raises `ScenarioError` naming the file, the key path and the
expected form.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from forestnav.actuation.levels import DriveCalibration
from forestnav.control.base import CONTROLLERS
from forestnav.control.common import MotionConfig
from forestnav.core.config import (
    check_keys,
    expect_list,
    expect_mapping,
    from_mapping,
    join,
    suggest,
    to_bool,
    to_float,
    to_int,
    to_point,
    to_str,
)
from forestnav.core.errors import ScenarioError
from forestnav.core.types import FIX_MODE_NAMES, FixMode, Pose2D
from forestnav.estimation.base import ESTIMATORS
from forestnav.geo.frames import LocalFrame
from forestnav.planning.base import PLANNERS
from forestnav.planning.mission import MissionConfig
from forestnav.plugins import load_plugins
from forestnav.safety.supervisor import SafetyConfig
from forestnav.sim import world as W
from forestnav.sim.sensors import SensorsConfig
from forestnav.sim.tractor import TractorConfig

_YamlLoader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
DEFAULT_DATUM = (40.2033, -8.4103)  # Coimbra, where the thesis's field tests ran
DEFAULT_CONTROLLER = "nonlinear"
DEFAULT_PLANNER = "straight"
DEFAULT_ESTIMATOR = "ekf"


@dataclass(frozen=True)
class GnssEvent:
    """From t_s on, the GNSS fix is of this mode."""

    t_s: float
    mode: FixMode


@dataclass(frozen=True)
class EStopEvent:
    """An e-stop press, its release and the operator's reset."""

    t_s: float  # pressed
    duration_s: float  # released this long after
    reset_delay_s: float = 0.0  # the operator presses reset this long after the release


ESTOP_RESET_HOLD_S = 0.5  # how long the simulated operator holds the reset button


@dataclass(frozen=True)
class TimedFault:
    """A fault active on [t_s, t_s + duration_s)."""

    t_s: float
    duration_s: float
    field_ut: tuple[float, float, float] = (0.0, 0.0, 0.0)  # magnetometer disturbance (body frame)

    def active(self, t_s: float) -> bool:
        return self.t_s <= t_s < self.t_s + self.duration_s


@dataclass(frozen=True)
class Faults:
    """Injected faults: magnetic disturbances and serial-link losses."""

    mag_disturbance: tuple[TimedFault, ...] = ()
    link_loss: tuple[TimedFault, ...] = ()


@dataclass(frozen=True)
class Scenario:
    """A validated scenario file (the contract in DESIGN.md)."""

    name: str
    source: str
    start: Pose2D
    waypoints: tuple[tuple[float, float], ...]
    description: str = ""
    seed: int = 1
    duration_limit_s: float = 600.0
    datum: tuple[float, float] = DEFAULT_DATUM
    obstacles: tuple[W.Obstacle, ...] = ()
    people: tuple[W.Person, ...] = ()
    gnss_mode: FixMode = FixMode.RTK_FIXED
    gnss_events: tuple[GnssEvent, ...] = ()
    estop: tuple[EStopEvent, ...] = ()
    geofence: tuple[tuple[float, float], ...] | None = None
    faults: Faults = field(default_factory=Faults)
    serial_link: bool = False  # drive the tracks through the emulated microcontroller and its serial link
    terrain: W.TerrainConfig = field(default_factory=W.TerrainConfig)
    controller: str = DEFAULT_CONTROLLER
    planner: str = DEFAULT_PLANNER
    estimator: str = DEFAULT_ESTIMATOR
    control_rate_hz: float = 20.0
    tractor: TractorConfig = field(default_factory=TractorConfig)
    sensors: SensorsConfig = field(default_factory=SensorsConfig)
    drive: DriveCalibration = field(default_factory=DriveCalibration)
    motion: MotionConfig = field(default_factory=MotionConfig)
    mission: MissionConfig = field(default_factory=MissionConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    controllers: Mapping[str, Any] = field(default_factory=dict)  # per-controller config objects by name
    planners: Mapping[str, Any] = field(default_factory=dict)

    @property
    def frame(self) -> LocalFrame:
        return LocalFrame(*self.datum)

    def gnss_mode_at(self, t_s: float) -> FixMode:
        mode = self.gnss_mode
        for ev in self.gnss_events:
            if ev.t_s <= t_s:
                mode = ev.mode
        return mode

    def estop_pressed_at(self, t_s: float) -> bool:
        return any(ev.t_s <= t_s < ev.t_s + ev.duration_s for ev in self.estop)

    def estop_reset_at(self, t_s: float) -> bool:
        for ev in self.estop:
            t_reset = ev.t_s + ev.duration_s + ev.reset_delay_s
            if t_reset <= t_s < t_reset + ESTOP_RESET_HOLD_S:
                return True
        return False

    def with_overrides(self, **changes: Any) -> Scenario:
        return dataclasses.replace(self, **{k: v for k, v in changes.items() if v is not None})


TOP_KEYS = [
    "name", "description", "seed", "duration_limit_s", "datum", "start", "waypoints", "obstacles", "people",
    "gnss", "estop", "geofence", "faults", "controller", "planner", "estimator", "control_rate_hz", "tractor",
    "sensors", "drive", "motion", "mission", "safety", "controllers", "planners", "serial_link", "terrain",
]  # fmt: skip


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file."""
    source = str(path)
    p = Path(path)
    if not p.exists():
        raise ScenarioError(source, "", "file not found")
    if not p.is_file():
        raise ScenarioError(source, "", "not a file")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise ScenarioError(source, "", f"cannot read the file ({err.__class__.__name__})") from None
    return parse_scenario(text, source)


def parse_scenario(text: str, source: str = "<scenario>") -> Scenario:
    try:
        data = yaml.load(text, Loader=_YamlLoader)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(err, "problem", None) or "syntax error"
        raise ScenarioError(source, "", f"not valid YAML{where}: {problem}") from None
    if data is None:
        raise ScenarioError(source, "", "the file is empty; a scenario needs name, start and waypoints")
    if not isinstance(data, Mapping):
        raise ScenarioError(source, "", f"a scenario must be a YAML mapping of keys, not a {type(data).__name__}")
    return _build(data, source)


def _build(data: Mapping[str, Any], src: str) -> Scenario:
    load_plugins()
    check_keys(data, TOP_KEYS, "", src)
    for key in ("name", "start", "waypoints"):
        if key not in data:
            raise ScenarioError(src, key, "required key is missing")
    kw: dict[str, Any] = {"source": src, "name": to_str(data["name"], "name", src)}
    if "description" in data:
        kw["description"] = to_str(data["description"], "description", src)
    if "seed" in data:
        kw["seed"] = to_int(data["seed"], "seed", src)
    if "duration_limit_s" in data:
        kw["duration_limit_s"] = _positive(data["duration_limit_s"], "duration_limit_s", src)
    if "control_rate_hz" in data:
        kw["control_rate_hz"] = _positive(data["control_rate_hz"], "control_rate_hz", src)
    datum = DEFAULT_DATUM
    if "datum" in data:
        datum = _latlon(data["datum"], "datum", src)
        kw["datum"] = datum
    frame = LocalFrame(*datum)
    kw["start"] = _start(data["start"], src)
    kw["waypoints"] = _waypoints(data["waypoints"], frame, "datum" in data, src)
    kw["obstacles"] = tuple(
        _obstacle(o, join("obstacles", i), src)
        for i, o in enumerate(expect_list(data.get("obstacles", []), "obstacles", src))
    )
    kw["people"] = tuple(
        _person(p, join("people", i), src) for i, p in enumerate(expect_list(data.get("people", []), "people", src))
    )
    if "gnss" in data:
        kw["gnss_mode"], kw["gnss_events"] = _gnss(data["gnss"], src)
    if "geofence" in data:
        kw["geofence"] = _geofence(data["geofence"], src)
    if "faults" in data:
        kw["faults"] = _faults(data["faults"], src)
    if "serial_link" in data:
        kw["serial_link"] = to_bool(data["serial_link"], "serial_link", src)
    if kw.get("faults") is not None and kw["faults"].link_loss:
        kw["serial_link"] = True  # a link fault needs a link
    kw["estop"] = tuple(
        _estop(e, join("estop", i), src) for i, e in enumerate(expect_list(data.get("estop", []), "estop", src))
    )
    for key, registry in (("controller", CONTROLLERS), ("planner", PLANNERS), ("estimator", ESTIMATORS)):
        if key in data:
            name = to_str(data[key], key, src)
            if name not in registry:
                raise ScenarioError(src, key, f"unknown {key} {name!r}; known: {', '.join(registry.names())}")
            kw[key] = name
    sections: dict[str, type] = {
        "tractor": TractorConfig, "sensors": SensorsConfig, "drive": DriveCalibration,
        "motion": MotionConfig, "mission": MissionConfig, "safety": SafetyConfig, "terrain": W.TerrainConfig,
    }  # fmt: skip
    for key, cls in sections.items():
        if key in data:
            kw[key] = from_mapping(cls, data[key], key, src)
    if "controllers" in data:
        kw["controllers"] = _plugin_configs(
            data["controllers"], "controllers", CONTROLLERS.names(), _controller_cfg, src
        )
    if "planners" in data:
        kw["planners"] = _plugin_configs(data["planners"], "planners", PLANNERS.names(), _planner_cfg, src)
    return Scenario(**kw)


def _positive(value: Any, path: str, src: str) -> float:
    v = to_float(value, path, src)
    if v <= 0.0:
        raise ScenarioError(src, path, f"expected a positive number, got {value}")
    return v


def _latlon(value: Any, path: str, src: str) -> tuple[float, float]:
    m = expect_mapping(value, path, src)
    check_keys(m, ["lat", "lon"], path, src)
    for k in ("lat", "lon"):
        if k not in m:
            raise ScenarioError(src, join(path, k), "required key is missing (expected {lat: deg, lon: deg})")
    lat, lon = to_float(m["lat"], join(path, "lat"), src), to_float(m["lon"], join(path, "lon"), src)
    if not -90.0 <= lat <= 90.0:
        raise ScenarioError(src, join(path, "lat"), f"latitude must be within [-90, 90] degrees, got {lat}")
    if not -180.0 <= lon <= 180.0:
        raise ScenarioError(src, join(path, "lon"), f"longitude must be within [-180, 180] degrees, got {lon}")
    return lat, lon


def _start(value: Any, src: str) -> Pose2D:
    m = expect_mapping(value, "start", src)
    check_keys(m, ["x", "y", "yaw_deg", "yaw_rad"], "start", src)
    for k in ("x", "y"):
        if k not in m:
            raise ScenarioError(src, join("start", k), "required key is missing (expected {x: m, y: m, yaw_deg: deg})")
    if "yaw_deg" in m and "yaw_rad" in m:
        raise ScenarioError(src, "start.yaw_deg", "give either 'yaw_deg' or 'yaw_rad', not both")
    yaw = 0.0
    if "yaw_deg" in m:
        yaw = math.radians(to_float(m["yaw_deg"], "start.yaw_deg", src))
    elif "yaw_rad" in m:
        yaw = to_float(m["yaw_rad"], "start.yaw_rad", src)
    return Pose2D(to_float(m["x"], "start.x", src), to_float(m["y"], "start.y", src), math.remainder(yaw, 2 * math.pi))


def _waypoints(value: Any, frame: LocalFrame, has_datum: bool, src: str) -> tuple[tuple[float, float], ...]:
    items = expect_list(value, "waypoints", src)
    if not items:
        raise ScenarioError(src, "waypoints", "needs at least one waypoint")
    out = []
    for i, w in enumerate(items):
        path = join("waypoints", i)
        if isinstance(w, Mapping):
            if not has_datum:
                raise ScenarioError(src, path, "a {lat, lon} waypoint needs a 'datum' for the local frame")
            out.append(frame.to_local(*_latlon(w, path, src)))
        elif isinstance(w, list):
            out.append(to_point(w, path, src))
        else:
            raise ScenarioError(src, path, "expected [x, y] in local metres or {lat: deg, lon: deg}")
    return tuple(out)


_SHAPE_KEYS = {
    "circle": ["shape", "x", "y", "radius"],
    "box": ["shape", "x", "y", "length", "width", "yaw_deg", "yaw_rad"],
    "polygon": ["shape", "points"],
}


def _obstacle(value: Any, path: str, src: str) -> W.Obstacle:
    m = expect_mapping(value, path, src)
    if "shape" not in m:
        raise ScenarioError(src, join(path, "shape"), "required key is missing (circle, box or polygon)")
    shape = to_str(m["shape"], join(path, "shape"), src)
    if shape not in _SHAPE_KEYS:
        raise ScenarioError(
            src,
            join(path, "shape"),
            f"unknown shape {shape!r}; known: circle, box, polygon" + _did_you_mean(shape, list(_SHAPE_KEYS)),
        )
    check_keys(m, _SHAPE_KEYS[shape], path, src)
    req = [k for k in _SHAPE_KEYS[shape] if k not in ("shape", "yaw_deg", "yaw_rad")]
    for k in req:
        if k not in m:
            raise ScenarioError(src, join(path, k), f"required key is missing for a {shape}")
    if shape == "circle":
        r = _positive(m["radius"], join(path, "radius"), src)
        return W.circle(to_float(m["x"], join(path, "x"), src), to_float(m["y"], join(path, "y"), src), r)
    if shape == "box":
        yaw = 0.0
        if "yaw_deg" in m:
            yaw = math.radians(to_float(m["yaw_deg"], join(path, "yaw_deg"), src))
        elif "yaw_rad" in m:
            yaw = to_float(m["yaw_rad"], join(path, "yaw_rad"), src)
        return W.box(
            to_float(m["x"], join(path, "x"), src),
            to_float(m["y"], join(path, "y"), src),
            _positive(m["length"], join(path, "length"), src),
            _positive(m["width"], join(path, "width"), src),
            yaw,
        )
    pts = expect_list(m["points"], join(path, "points"), src)
    if len(pts) < 3:
        raise ScenarioError(src, join(path, "points"), f"a polygon needs at least 3 points, got {len(pts)}")
    points = [to_point(p, join(join(path, "points"), j), src) for j, p in enumerate(pts)]
    try:
        return W.polygon(points)
    except ValueError as err:
        raise ScenarioError(src, join(path, "points"), str(err)) from None


def _did_you_mean(word: str, known: list[str]) -> str:
    hint = suggest(word, known)
    return f" ({hint.split('; ', 1)[1]})" if "did you mean" in hint else ""


def _person(value: Any, path: str, src: str) -> W.Person:
    m = expect_mapping(value, path, src)
    check_keys(m, ["path", "speed_mps", "loop", "start_s"], path, src)
    if "path" not in m:
        raise ScenarioError(src, join(path, "path"), "required key is missing (a list of [x, y] points)")
    pts = expect_list(m["path"], join(path, "path"), src)
    if not pts:
        raise ScenarioError(src, join(path, "path"), "needs at least one point")
    return W.Person(
        path=tuple(to_point(p, join(join(path, "path"), j), src) for j, p in enumerate(pts)),
        speed_mps=to_float(m.get("speed_mps", 1.0), join(path, "speed_mps"), src, minimum=0.0),
        loop=to_bool(m.get("loop", False), join(path, "loop"), src),
        start_s=to_float(m.get("start_s", 0.0), join(path, "start_s"), src, minimum=0.0),
    )


def _mode(value: Any, path: str, src: str) -> FixMode:
    name = to_str(value, path, src)
    if name not in FIX_MODE_NAMES:
        raise ScenarioError(
            src,
            path,
            f"unknown GNSS mode {name!r}; known: {', '.join(FIX_MODE_NAMES)}"
            + _did_you_mean(name, list(FIX_MODE_NAMES)),
        )
    return FixMode.from_name(name)


def _gnss(value: Any, src: str) -> tuple[FixMode, tuple[GnssEvent, ...]]:
    m = expect_mapping(value, "gnss", src)
    check_keys(m, ["mode", "events"], "gnss", src)
    mode = _mode(m["mode"], "gnss.mode", src) if "mode" in m else FixMode.RTK_FIXED
    events = []
    for i, e in enumerate(expect_list(m.get("events", []), "gnss.events", src)):
        path = join("gnss.events", i)
        em = expect_mapping(e, path, src)
        check_keys(em, ["t_s", "mode"], path, src)
        for k in ("t_s", "mode"):
            if k not in em:
                raise ScenarioError(src, join(path, k), "required key is missing (expected {t_s: s, mode: name})")
        events.append(
            GnssEvent(
                to_float(em["t_s"], join(path, "t_s"), src, minimum=0.0), _mode(em["mode"], join(path, "mode"), src)
            )
        )
    events.sort(key=lambda ev: ev.t_s)
    return mode, tuple(events)


def _estop(value: Any, path: str, src: str) -> EStopEvent:
    m = expect_mapping(value, path, src)
    check_keys(m, ["t_s", "duration_s", "reset_delay_s"], path, src)
    for k in ("t_s", "duration_s"):
        if k not in m:
            raise ScenarioError(src, join(path, k), "required key is missing (expected {t_s: s, duration_s: s})")
    return EStopEvent(
        to_float(m["t_s"], join(path, "t_s"), src, minimum=0.0),
        _positive(m["duration_s"], join(path, "duration_s"), src),
        to_float(m.get("reset_delay_s", 0.0), join(path, "reset_delay_s"), src, minimum=0.0),
    )


def _geofence(value: Any, src: str) -> tuple[tuple[float, float], ...]:
    pts = expect_list(value, "geofence", src)
    if len(pts) < 3:
        raise ScenarioError(src, "geofence", f"a work-area polygon needs at least 3 points [x, y], got {len(pts)}")
    poly = tuple(to_point(p, join("geofence", i), src) for i, p in enumerate(pts))
    area2 = sum(x0 * y1 - x1 * y0 for (x0, y0), (x1, y1) in zip(poly, poly[1:] + poly[:1], strict=True))
    if abs(area2) < 1e-9:
        raise ScenarioError(src, "geofence", "the polygon has no area")
    return poly


def _faults(value: Any, src: str) -> Faults:
    m = expect_mapping(value, "faults", src)
    check_keys(m, ["mag_disturbance", "link_loss"], "faults", src)
    out: dict[str, tuple[TimedFault, ...]] = {}
    for key, keys in (("mag_disturbance", ["t_s", "duration_s", "field_ut"]), ("link_loss", ["t_s", "duration_s"])):
        items = []
        for i, item in enumerate(expect_list(m.get(key, []), join("faults", key), src)):
            path = join(join("faults", key), i)
            fm = expect_mapping(item, path, src)
            check_keys(fm, keys, path, src)
            for k in keys:
                if k not in fm:
                    raise ScenarioError(src, join(path, k), "required key is missing")
            fld = (0.0, 0.0, 0.0)
            if "field_ut" in fm:
                vals = expect_list(fm["field_ut"], join(path, "field_ut"), src)
                if len(vals) != 3:
                    raise ScenarioError(src, join(path, "field_ut"), "expected [x, y, z] in microtesla")
                fx, fy, fz = (to_float(v, join(join(path, "field_ut"), j), src) for j, v in enumerate(vals))
                fld = (fx, fy, fz)
            items.append(
                TimedFault(
                    to_float(fm["t_s"], join(path, "t_s"), src, minimum=0.0),
                    _positive(fm["duration_s"], join(path, "duration_s"), src),
                    fld,
                )
            )
        out[key] = tuple(items)
    return Faults(**out)


def _controller_cfg(name: str) -> type | None:
    return getattr(CONTROLLERS.factory(name), "config_type", None)


def _planner_cfg(name: str) -> type | None:
    return getattr(PLANNERS.factory(name), "config_type", None)


def _plugin_configs(value: Any, path: str, known: list[str], cfg_type: Any, src: str) -> dict[str, Any]:
    m = expect_mapping(value, path, src)
    check_keys(m, known, path, src)
    out: dict[str, Any] = {}
    for name, section in m.items():
        cls = cfg_type(name)
        if cls is None:
            if section:
                raise ScenarioError(src, join(path, name), f"{name} takes no parameters")
            continue
        out[name] = from_mapping(cls, section, join(path, name), src)
    return out
