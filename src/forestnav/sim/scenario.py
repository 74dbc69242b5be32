"""Scenario files (YAML): the contract `forestnav run` and the tools around it rely on, validated on load.

A scenario is a machine profile + a mission + a simulated world:

- the machine profile's keys (`forestnav.config.profile`) inline, or `machine: FILE`;
- the mission's keys (`datum`, `waypoints`, `geofence`, `declination_deg`) inline, or `mission: FILE`
  (an inline `mission:` mapping is the profile's goal-tolerance section);
- the world's keys, which only the simulator reads: `start`, `seed`, `duration_limit_s`, `obstacles`,
  `people`, `gnss`, `estop`, `faults`, `terrain`, `serial_link`, `tractor` (the simulated drive train)
  and `sensors` (the simulated sensors' noise and distortions).

Required: `name`, `start`, and `waypoints` (inline or in the mission file). Every problem raises
`ScenarioError` naming the file, the key path and the expected form.

The simulated machine is the one the profile describes: its geometry and sensor mounts are the
defaults of the world's `tractor` and `sensors` sections, which may still override them (to
simulate a profile that is wrong). A one-file scenario without `geometry` or `mounts` describes
the machine through `tractor` and `sensors`, as scenarios always did.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from forestnav.config.documents import load_mapping, parse_mapping, read_text, resolve
from forestnav.config.mission import (
    MISSION_KEYS,
    MissionPlan,
    check_extent,
    load_mission,
    mission_from_mapping,
    to_local_point,
)
from forestnav.config.profile import (
    LIDAR_UP_M,
    PROFILE_KEYS,
    MachineGeometry,
    MachineProfile,
    Mounts,
    SensorMount,
    load_profile,
    profile_from_mapping,
)
from forestnav.core.config import (
    check_keys,
    expect_list,
    expect_mapping,
    from_mapping,
    join,
    seed_ok,
    suggest,
    to_bool,
    to_float,
    to_int,
    to_str,
)
from forestnav.core.errors import ScenarioError
from forestnav.core.types import FIX_MODE_NAMES, FixMode, Pose2D
from forestnav.geo.frames import LocalFrame
from forestnav.sim import world as W
from forestnav.sim.sensors import GnssHeadingConfig, LidarConfig, MagConfig, SensorsConfig
from forestnav.sim.tractor import TractorConfig

PHYSICS_RATE_HZ = 100.0  # the simulator's physics step; the control rate must divide it
MAX_DURATION_S = 86_400.0  # a simulated day: longer is a typo, and its record would fill the disk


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
    sensor: str = ""  # the silenced sensor or stream (silent, stream_loss)

    def active(self, t_s: float) -> bool:
        return self.t_s <= t_s < self.t_s + self.duration_s


SILENT_SENSORS = ("gnss", "imu", "mag", "lidar", "people")
STREAMS = ("receiver", "imu", "obstacles", "people")  # what a simulated machine serves on its own connection


@dataclass(frozen=True)
class Faults:
    """Injected faults.

    - `mag_disturbance`: an extra field at the magnetometer (a steel mass nearby);
    - `link_loss`: the serial cable cut both ways;
    - `silent`: a sensor sends nothing (its connection stays up);
    - `stream_loss`: a device's connection closes and cannot be reopened until the fault ends; in
      process, its measurements are lost. `receiver` is the GNSS stream with what it carries (in
      process, and on sim-machine's SBP stream, the IMU and magnetometer too, as a Duro's); `imu` is
      a separate IMU's stream (sim-machine's second port with NMEA; in process, the IMU and compass);
    - `garbage`: a device sends noise instead of messages (a wrong baud rate, a damaged cable); in
      process, too, its measurements are lost.
    """

    mag_disturbance: tuple[TimedFault, ...] = ()
    link_loss: tuple[TimedFault, ...] = ()
    silent: tuple[TimedFault, ...] = ()
    stream_loss: tuple[TimedFault, ...] = ()
    garbage: tuple[TimedFault, ...] = ()

    def garbled(self, stream: str, t_s: float) -> bool:
        return _on(self.garbage, stream, t_s)

    def silenced(self, sensor: str, t_s: float) -> bool:
        return _on(self.silent, sensor, t_s)

    def stream_lost(self, stream: str, t_s: float) -> bool:
        return _on(self.stream_loss, stream, t_s)


def _on(faults: tuple[TimedFault, ...], name: str, t_s: float) -> bool:
    return any(f.sensor == name and f.active(t_s) for f in faults)


@dataclass(frozen=True)
class WorldConfig:
    """What the simulator pretends: the start, the obstacles and people, events, faults, the machine's physics."""

    start: Pose2D
    seed: int = 1
    duration_limit_s: float = 600.0
    obstacles: tuple[W.Obstacle, ...] = ()
    people: tuple[W.Person, ...] = ()
    gnss_mode: FixMode = FixMode.RTK_FIXED
    gnss_events: tuple[GnssEvent, ...] = ()
    estop: tuple[EStopEvent, ...] = ()
    faults: Faults = field(default_factory=Faults)
    serial_link: bool = False  # drive the tracks through the emulated microcontroller and its serial link
    terrain: W.TerrainConfig = field(default_factory=W.TerrainConfig)
    tractor: TractorConfig = field(default_factory=TractorConfig)
    sensors: SensorsConfig = field(default_factory=SensorsConfig)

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


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: profile + mission + world (every key: docs/keys.md)."""

    name: str
    profile: MachineProfile
    mission: MissionPlan
    world: WorldConfig
    source: str = "<scenario>"
    description: str = ""

    @property
    def frame(self) -> LocalFrame:
        return self.mission.frame

    @property
    def start(self) -> Pose2D:
        return self.world.start

    @property
    def waypoints(self) -> tuple[tuple[float, float], ...]:
        return self.mission.waypoints

    def with_profile(self, **changes: Any) -> Scenario:
        return dataclasses.replace(self, profile=dataclasses.replace(self.profile, **changes))

    def with_world(self, **changes: Any) -> Scenario:
        return dataclasses.replace(self, world=dataclasses.replace(self.world, **changes))


WORLD_KEYS = [
    "start", "seed", "duration_limit_s", "obstacles", "people", "gnss", "estop", "faults", "terrain",
    "serial_link", "tractor", "sensors",
]  # fmt: skip
_MISSION_INLINE = [k for k in MISSION_KEYS if k not in ("name", "description")]
_PROFILE_INLINE = [k for k in PROFILE_KEYS if k not in ("name", "description")]
TOP_KEYS = ["name", "description", "machine", *_PROFILE_INLINE, *_MISSION_INLINE, *WORLD_KEYS, "coverage"]
COVERAGE_KEYS = ["tool_width_m", "headland_m", "angle_deg", "order", "objective", "turn_radius_m", "split_size_m"]
_PATH_KEYS = ("drive", "magnetometer")  # profile keys that may name a file, relative to their document


def with_perception(scenario: Scenario, mode: str) -> Scenario:
    """The scenario with its LiDAR and camera models set by `run --perception`: oracle (boxes and people as
    given), pointcloud (VLP-16 clouds), camera (D435 frames) or sensors (both)."""
    s = scenario.world.sensors
    lidar = "vlp16" if mode in ("pointcloud", "sensors") else "oracle"
    people = "d435" if mode in ("camera", "sensors") else "oracle"
    sensors = dataclasses.replace(s, lidar=dataclasses.replace(s.lidar, model=lidar),
                                  people=dataclasses.replace(s.people, model=people))
    return scenario.with_world(sensors=sensors)


def require_oracles(scenario: Scenario, command: str) -> None:
    """Refuse simulated point clouds and depth frames where only boxes and people are served (sim-machine's
    JSON-line ports, ros-sim's topics): ScenarioError naming the key."""
    s = scenario.world.sensors
    for key, model in (("sensors.lidar.model", s.lidar.model), ("sensors.people.model", s.people.model)):
        if model != "oracle":
            raise ScenarioError(
                scenario.source, key, f"{model} is simulated by `forestnav run`; {command} serves LiDAR boxes and"
                " person detections (docs/detections.md): use model oracle here",
            )


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file."""
    return parse_scenario(read_text(path), str(path))


def parse_scenario(text: str, source: str = "<scenario>") -> Scenario:
    data = parse_mapping(text, source, "scenario", "name, start and waypoints")
    return _build(data, source)


def _build(data: Mapping[str, Any], src: str) -> Scenario:
    check_keys(data, TOP_KEYS, "", src)
    has_mission_file = isinstance(data.get("mission"), str)
    for key in ("name", "start"):
        if key not in data:
            raise ScenarioError(src, key, "required key is missing")
    area_mission = "area" in data and "waypoints" not in data and not has_mission_file
    if "waypoints" not in data and not has_mission_file and not area_mission:
        raise ScenarioError(
            src, "waypoints", "required key is missing (or give the area to work with area:, or name a file with"
            " mission: FILE)"
        )
    if "coverage" in data and not area_mission:
        raise ScenarioError(src, "coverage", "plans the passes of an area mission: give area: instead of waypoints")
    name = to_str(data["name"], "name", src)
    description = to_str(data["description"], "description", src) if "description" in data else ""

    profile = _profile(data, src)
    mission = _mission(data, src, name, area_mission)
    world = _world(data, src, profile, mission)
    if area_mission:
        mission, world = _area_mission(data, src, profile, world, mission)
    if mission.declination_rad is None:  # the operator gave the site's declination right
        mission = dataclasses.replace(mission, declination_rad=world.sensors.mag.declination_rad)
    steps = PHYSICS_RATE_HZ / profile.control_rate_hz
    if not math.isclose(steps, round(steps)):
        raise ScenarioError(
            src, "control_rate_hz", f"the simulator steps its physics at {PHYSICS_RATE_HZ:g} Hz: the control rate must"
            f" divide it (1, 2, 4, 5, 10, 20, 25, 50 or 100 Hz), got {profile.control_rate_hz:g}"
        )
    _check_start(world, mission, src)
    return Scenario(name=name, profile=profile, mission=mission, world=world, source=src, description=description)


def _check_start(world: WorldConfig, mission: MissionPlan, src: str) -> None:
    """Refuse a start that is already unsafe: in contact with an obstacle, or outside the work area."""
    from forestnav.safety.supervisor import footprint_corners, point_in_polygon

    s, t = world.start, world.tractor
    where = f"({s.x_m:.2f}, {s.y_m:.2f}) m"
    for i, ob in enumerate(world.obstacles):
        if W.World([ob], []).clearance(s.x_m, s.y_m, s.yaw_rad, t.length_m, t.width_m, 1.0) <= 0.0:
            raise ScenarioError(
                src, "start", f"the machine's footprint at {where} touches obstacles[{i}]: it would start in a"
                " collision; move the start or the obstacle"
            )
    if mission.geofence is not None:
        corners = footprint_corners(s.x_m, s.y_m, s.yaw_rad, 0.5 * t.length_m, 0.5 * t.width_m)
        if not all(point_in_polygon(x, y, mission.geofence) for x, y in corners):
            raise ScenarioError(
                src, "start", f"the machine's footprint at {where} is not inside the geofence: the safety"
                " supervisor would never let it move; move the start or widen the geofence"
            )


def _profile(data: Mapping[str, Any], src: str) -> MachineProfile:
    """The machine: the `machine:` file if named, with the scenario's inline profile keys over it."""
    inline = {k: v for k, v in data.items() if k in _PROFILE_INLINE and not (k == "mission" and isinstance(v, str))}
    raw: dict[str, Any] = {}
    file_profile: MachineProfile | None = None
    if "machine" in data:
        path = _referred(data, "machine", "machine profile", src)
        file_profile = load_profile(path)  # reports the file's own errors against the file
        doc = load_mapping(path, "machine profile", "at least a name")
        raw = {k: v for k, v in doc.items() if k not in ("name", "description")}
        for key in _PATH_KEYS:  # paths in the machine file are relative to it, not to the scenario
            if isinstance(raw.get(key), str):
                raw[key] = str(resolve(raw[key], str(path)))
        if isinstance(raw.get("drive"), str) and isinstance(inline.get("drive"), Mapping):
            # inline drive keys override the calibration file's key by key (the file was validated above)
            raw["drive"] = dict(load_mapping(raw["drive"], "drive calibration", "a drive: mapping")["drive"])
    merged = _deep_merge(raw, inline)
    geometry = file_profile.geometry if file_profile is not None else _geometry_from_tractor(data, src)
    mounts = file_profile.mounts if file_profile is not None else _mounts_from_sensors(data, src)
    profile = profile_from_mapping(merged, src, geometry=geometry, mounts=mounts)
    if file_profile is not None:
        profile = dataclasses.replace(profile, name=file_profile.name, description=file_profile.description)
    return profile


def _referred(data: Mapping[str, Any], key: str, kind: str, src: str) -> Path:
    """The file a scenario's `machine:` or `mission:` names, relative to the scenario; a missing one names the key."""
    path = resolve(to_str(data[key], key, src), src)
    if not path.exists():
        raise ScenarioError(src, key, f"{kind} file {str(path)!r} not found")
    return path


def _deep_merge(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = _deep_merge(out[k], v)
        else:
            out[k] = v
    return out


def _geometry_from_tractor(data: Mapping[str, Any], src: str) -> MachineGeometry:
    """A one-file scenario's machine geometry: what its simulated machine (`tractor`) has."""
    base = TractorConfig()
    section = data.get("tractor")
    if section is not None:
        base = from_mapping(TractorConfig, section, "tractor", src)
    return MachineGeometry(base.length_m, base.width_m, base.tool_width_m, base.track_gauge_m)


def _mounts_from_sensors(data: Mapping[str, Any], src: str) -> Mounts:
    base = SensorsConfig()
    section = data.get("sensors")
    if section is not None:
        base = from_mapping(SensorsConfig, section, "sensors", src)
    return Mounts(
        antenna_fwd_m=base.antenna_fwd_m, antenna_left_m=base.antenna_left_m,
        lidar=SensorMount(base.lidar.mount_fwd_m, up_m=LIDAR_UP_M),
    )


def _mission(data: Mapping[str, Any], src: str, name: str, area_mission: bool = False) -> MissionPlan:
    inline = {k: v for k, v in data.items() if k in _MISSION_INLINE}
    if isinstance(data.get("mission"), str):
        if inline:
            raise ScenarioError(
                src, sorted(inline)[0], "the mission is in the file named by 'mission'; give it there, not both"
            )
        return load_mission(_referred(data, "mission", "mission", src))
    if area_mission:  # the passes are planned once the machine and the world are known (_area_mission)
        inline.pop("area")
        return mission_from_mapping(inline, src, name=name, waypoints_required=False)
    return mission_from_mapping(inline, src, name=name)


AREA_DURATION_FACTOR = 2.0  # an area mission with no duration_limit_s may run this many times its estimated time


def _area_mission(
    data: Mapping[str, Any], src: str, profile: MachineProfile, world: WorldConfig, mission: MissionPlan
) -> tuple[MissionPlan, WorldConfig]:
    """An area mission: plan the passes (forestnav.coverage.plan) for this machine in this world.

    Obstacles wider than `coverage.split_size_m` across (a bounding circle's diameter; the tool width by
    default, Fields2Cover's definition of a small obstacle) are planned round; smaller ones (trees) are left
    to the planner's avoidance while driving, as are the area's own `trees`."""
    from forestnav.coverage.area import area_from_mapping, load_area
    from forestnav.coverage.plan import PlanError, plan_coverage, to_mission

    m = expect_mapping(data["area"], "area", src)
    if "file" in m:
        check_keys(m, ["file", "part"], "area", src)
        path = resolve(to_str(m["file"], "area.file", src), src)
        if not path.exists():
            raise ScenarioError(src, "area.file", f"area file {str(path)!r} not found")
        part = to_int(m["part"], "area.part", src) if "part" in m else None
        spec = load_area(path, datum=mission.datum if mission.has_datum else None, part=part)
        if spec.datum is not None and mission.has_datum and spec.datum != mission.datum:
            raise ScenarioError(
                src, "area.file", f"{path} gives the datum {spec.datum}, the scenario {mission.datum}: give one"
            )
    else:
        spec = area_from_mapping(m, src, path="area", keys=("boundary", "holes", "trees", "keep_out"))
    cfg, split_m = _coverage_config(data.get("coverage"), src, profile)
    trees = [(t.x_m, t.y_m, t.radius_m) for t in spec.trees]
    big = []
    for ob in world.obstacles:
        if 2.0 * ob.bound_radius_m > split_m:
            big.append(ob.geometry)
        else:
            trees.append((ob.cx_m, ob.cy_m, ob.bound_radius_m))
    start = world.start
    try:
        plan = plan_coverage(spec.area, cfg, keep_out=spec.keep_out, obstacles=big, trees=trees,
                             start_xy=(start.x_m, start.y_m))  # fmt: skip
    except PlanError as err:
        section = data.get("coverage")
        if (isinstance(section, Mapping) and err.key in section) or err.key == "headland_m":
            key = f"coverage.{err.key}"
        else:
            key = "geometry.tool_width_m" if err.key == "tool_width_m" else "area"
        raise ScenarioError(src, key, err.problem) from None
    fence = mission.geofence if mission.geofence is not None else plan.geofence
    if mission.geofence is not None:
        from forestnav.safety.supervisor import point_in_polygon

        for x, y in plan.waypoints:
            if not point_in_polygon(x, y, fence):
                raise ScenarioError(
                    src, "geofence", f"the planned passes reach ({x:.2f}, {y:.2f}) m, outside the geofence: widen it,"
                    " or leave it out (the plan's own is the area grown by the body's overhang)"
                )
    planned = to_mission(plan, name=mission.name, datum=mission.datum, has_datum=mission.has_datum,
                         description=mission.description, source=src)  # fmt: skip
    mission = dataclasses.replace(planned, geofence=fence, declination_rad=mission.declination_rad)
    if "duration_limit_s" not in data:
        wanted_s = AREA_DURATION_FACTOR * plan.summary["estimated_time_s"]
        limit = min(MAX_DURATION_S, max(world.duration_limit_s, wanted_s))
        world = dataclasses.replace(world, duration_limit_s=float(math.ceil(limit)))
    return mission, world


def _coverage_config(value: Any, src: str, profile: MachineProfile) -> tuple[Any, float]:
    """The scenario's `coverage:` section over the machine's defaults: (CoverageConfig, split size m)."""
    from forestnav.coverage.plan import OBJECTIVES, ORDERS, config_for

    m = expect_mapping(value, "coverage", src) if value is not None else {}
    check_keys(m, COVERAGE_KEYS, "coverage", src)
    width = (
        _positive(m["tool_width_m"], "coverage.tool_width_m", src) if "tool_width_m" in m
        else profile.geometry.tool_width_m
    )  # fmt: skip
    kw: dict[str, Any] = {}
    for key in ("headland_m", "angle_deg"):
        if key in m and m[key] != "auto":
            kw[key] = to_float(m[key], f"coverage.{key}", src, minimum=0.0 if key == "headland_m" else None)
    for key, choices in (("order", ORDERS), ("objective", OBJECTIVES)):
        if key in m:
            word = to_str(m[key], f"coverage.{key}", src)
            if word not in choices:
                raise ScenarioError(
                    src, f"coverage.{key}", f"unknown {key} {word!r}; known: {', '.join(choices)}"
                    + _did_you_mean(word, list(choices))
                )
            kw[key] = word
    if "turn_radius_m" in m:
        kw["turn_radius_m"] = to_float(m["turn_radius_m"], "coverage.turn_radius_m", src, minimum=0.0)
    split = _positive(m["split_size_m"], "coverage.split_size_m", src) if "split_size_m" in m else width
    return config_for(profile, width, **kw), split


def _world(data: Mapping[str, Any], src: str, profile: MachineProfile, mission: MissionPlan) -> WorldConfig:
    kw: dict[str, Any] = {}
    if "seed" in data:
        kw["seed"] = _seed(data["seed"], "seed", src)
    if "duration_limit_s" in data:
        kw["duration_limit_s"] = _positive(data["duration_limit_s"], "duration_limit_s", src)
        if kw["duration_limit_s"] > MAX_DURATION_S:
            raise ScenarioError(
                src, "duration_limit_s", f"expected at most {MAX_DURATION_S:g} s (a day of work), got"
                f" {kw['duration_limit_s']:g}; split a longer job into missions"
            )
    kw["start"] = _start(data["start"], src)
    kw["obstacles"] = tuple(
        _obstacle(o, join("obstacles", i), src)
        for i, o in enumerate(expect_list(data.get("obstacles", []), "obstacles", src))
    )
    kw["people"] = tuple(
        _person(p, join("people", i), src) for i, p in enumerate(expect_list(data.get("people", []), "people", src))
    )
    if "gnss" in data:
        kw["gnss_mode"], kw["gnss_events"] = _gnss(data["gnss"], src)
    if "faults" in data:
        kw["faults"] = _faults(data["faults"], src)
    if "serial_link" in data:
        kw["serial_link"] = to_bool(data["serial_link"], "serial_link", src)
    if kw.get("faults") is not None and kw["faults"].link_loss:
        kw["serial_link"] = True  # a link fault needs a link
    kw["estop"] = tuple(
        _estop(e, join("estop", i), src) for i, e in enumerate(expect_list(data.get("estop", []), "estop", src))
    )
    if "terrain" in data:
        kw["terrain"] = from_mapping(W.TerrainConfig, data["terrain"], "terrain", src)
    geo, mounts = profile.geometry, profile.mounts
    tractor = TractorConfig(
        length_m=geo.length_m, width_m=geo.width_m, tool_width_m=geo.tool_width_m, track_gauge_m=geo.track_gauge_m
    )
    if "tractor" in data:
        tractor = from_mapping(TractorConfig, data["tractor"], "tractor", src, base=tractor)
    kw["tractor"] = tractor
    mag = MagConfig()
    if mission.declination_rad is not None:
        mag = dataclasses.replace(mag, declination_rad=mission.declination_rad)
    sensors = SensorsConfig(
        antenna_fwd_m=mounts.antenna_fwd_m,
        antenna_left_m=mounts.antenna_left_m,
        lidar=LidarConfig(mount_fwd_m=mounts.lidar.fwd_m),
        mag=mag,
        gnss_heading=GnssHeadingConfig(offset_rad=mounts.gnss_heading_offset_rad),
    )
    if "sensors" in data:
        sensors = from_mapping(SensorsConfig, data["sensors"], "sensors", src, base=sensors)
    kw["sensors"] = sensors
    return WorldConfig(**kw)


def _seed(value: Any, path: str, src: str) -> int:
    v = to_int(value, path, src)
    if not seed_ok(v):
        raise ScenarioError(src, path, f"expected a seed in [0, 2**63), got {value}")
    return v


def _positive(value: Any, path: str, src: str) -> float:
    v = to_float(value, path, src)
    if v <= 0.0:
        raise ScenarioError(src, path, f"expected a positive number, got {value}")
    return v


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
    x, y = check_extent(to_float(m["x"], "start.x", src), to_float(m["y"], "start.y", src), "start", src)
    return Pose2D(x, y, math.remainder(yaw, 2 * math.pi))


_SHAPE_KEYS = {
    "circle": ["shape", "x", "y", "radius", "height"],
    "box": ["shape", "x", "y", "length", "width", "yaw_deg", "yaw_rad", "height"],
    "polygon": ["shape", "points", "height"],
}
_OPTIONAL_SHAPE_KEYS = ("shape", "yaw_deg", "yaw_rad", "height")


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
    req = [k for k in _SHAPE_KEYS[shape] if k not in _OPTIONAL_SHAPE_KEYS]
    for k in req:
        if k not in m:
            raise ScenarioError(src, join(path, k), f"required key is missing for a {shape}")
    # how tall it stands, for the simulated LiDAR and camera (a circle is a tree trunk, 8 m by default)
    height = _positive(m["height"], join(path, "height"), src) if "height" in m else None
    if shape == "circle":
        r = _positive(m["radius"], join(path, "radius"), src)
        return W.circle(*_centre(m, path, src), r, height or W.TREE_HEIGHT_M)
    if shape == "box":
        yaw = 0.0
        if "yaw_deg" in m:
            yaw = math.radians(to_float(m["yaw_deg"], join(path, "yaw_deg"), src))
        elif "yaw_rad" in m:
            yaw = to_float(m["yaw_rad"], join(path, "yaw_rad"), src)
        return W.box(
            *_centre(m, path, src),
            _positive(m["length"], join(path, "length"), src),
            _positive(m["width"], join(path, "width"), src),
            yaw,
            height or W.PRISM_HEIGHT_M,
        )
    pts = expect_list(m["points"], join(path, "points"), src)
    if len(pts) < 3:
        raise ScenarioError(src, join(path, "points"), f"a polygon needs at least 3 points, got {len(pts)}")
    points = [to_local_point(p, join(join(path, "points"), j), src) for j, p in enumerate(pts)]
    try:
        return W.polygon(points, height or W.PRISM_HEIGHT_M)
    except ValueError as err:
        raise ScenarioError(src, join(path, "points"), str(err)) from None


def _centre(m: Mapping[str, Any], path: str, src: str) -> tuple[float, float]:
    return check_extent(to_float(m["x"], join(path, "x"), src), to_float(m["y"], join(path, "y"), src), path, src)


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
        path=tuple(to_local_point(p, join(join(path, "path"), j), src) for j, p in enumerate(pts)),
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


def _faults(value: Any, src: str) -> Faults:
    m = expect_mapping(value, "faults", src)
    kinds = {
        "mag_disturbance": ["t_s", "duration_s", "field_ut"],
        "link_loss": ["t_s", "duration_s"],
        "silent": ["sensor", "t_s", "duration_s"],
        "stream_loss": ["stream", "t_s", "duration_s"],
        "garbage": ["stream", "t_s", "duration_s"],
    }
    check_keys(m, list(kinds), "faults", src)
    out: dict[str, tuple[TimedFault, ...]] = {}
    for key, keys in kinds.items():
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
            sensor = ""
            for name_key, choices in (("sensor", SILENT_SENSORS), ("stream", STREAMS)):
                if name_key in fm:
                    sensor = to_str(fm[name_key], join(path, name_key), src)
                    if sensor not in choices:
                        raise ScenarioError(
                            src, join(path, name_key), f"unknown {name_key} {sensor!r}; known: {', '.join(choices)}"
                            + _did_you_mean(sensor, list(choices))
                        )
            items.append(
                TimedFault(
                    to_float(fm["t_s"], join(path, "t_s"), src, minimum=0.0),
                    _positive(fm["duration_s"], join(path, "duration_s"), src),
                    fld,
                    sensor,
                )
            )
        out[key] = tuple(items)
    return Faults(**out)
