"""The machine profile (`machine.yaml`): what the machine is, described once per sensor box.

Sections (all optional; every default is documented on its dataclass with its unit):

- `geometry`: footprint, tool width, track gauge (`MachineGeometry`);
- `mounts`: antenna lever arm, dual-antenna baseline, LiDAR and camera poses, IMU axes (`Mounts`);
- `drive`: the level calibration, as `forestnav calibrate-drive --out` writes it (or a path to that file);
- `magnetometer`: the compass calibration, as `forestnav calibrate-mag --out` writes it (or a path);
- `motion`, `mission` (goal tolerances), `safety`;
- `control_rate_hz`: the control tick (20 Hz), within [1, 200] Hz (`CONTROL_RATE_RANGE_HZ`); the
  simulator further needs a divisor of its 100 Hz physics step (`forestnav.sim.scenario` checks it);
- `controller`, `planner`, `estimator`: plugin names; `controllers`, `planners`, `estimators`:
  `{NAME: {...}}` parameters of each plugin; `grid`: the occupancy grid;
- `devices`: where the GNSS receiver, the IMU, the microcontroller and the detection sources are;
- `link` (serial link timing) and `startup` (what `drive` waits for before it may start).

A scenario may carry these keys inline (as every scenario did before profiles) or name a file
with `machine: FILE`; the same validation applies either way.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from forestnav.actuation.levels import DriveCalibration
from forestnav.actuation.link_config import LinkConfig
from forestnav.config.documents import load_mapping, parse_mapping, resolve
from forestnav.config.mounts import CAMERA_UP_M, IMU_AXES, LIDAR_UP_M, Mounts, SensorMount  # noqa: F401 (re-exported)
from forestnav.control.base import CONTROLLERS
from forestnav.control.common import MotionConfig
from forestnav.core.config import check_keys, expect_mapping, from_mapping, join, to_float, to_str
from forestnav.core.errors import CalibrationError, ScenarioError
from forestnav.core.types import FIX_MODE_NAMES
from forestnav.estimation.base import ESTIMATORS
from forestnav.mapping.config import GridConfig
from forestnav.perception.camera import CameraIntrinsics
from forestnav.perception.config import CloudConfig
from forestnav.perception.people import PeopleConfig
from forestnav.planning.base import PLANNERS
from forestnav.planning.mission import MissionConfig
from forestnav.plugins import load_plugins
from forestnav.safety.supervisor import SafetyConfig
from forestnav.sensing.calibration import MagCalibration, load_mag_calibration, mag_calibration_from_dict

DEFAULT_CONTROLLER = "nonlinear"
DEFAULT_PLANNER = "straight"
DEFAULT_ESTIMATOR = "ekf"
CONTROL_RATE_RANGE_HZ = (1.0, 200.0)  # below: a tick is longer than the drive train's lag; above: no gain, and
# the serial link (115200 baud, ~20-byte frames with acks) saturates


MAX_TOOL_OFFSET_M = 5.0  # a tool mounted farther from the reference point than this is a typo, not a hitch


@dataclass(frozen=True)
class MachineGeometry:
    """The machine's shape (LV 600 Pro class defaults)."""

    length_m: float = 2.0  # footprint length (x, forward)
    width_m: float = 1.4  # footprint width (y)
    tool_width_m: float = 1.2  # mulcher head width
    track_gauge_m: float = 1.1  # distance between the two tracks' centre lines
    # 1.3 m: a front mulcher of the LV 600 Pro class has its rotor about 0.3 m ahead of the 2 m body's front edge
    tool_offset_m: float = 1.3  # tool's centre line ahead (+) or behind (-) of the reference point (footprint centre)

    def __post_init__(self) -> None:
        for name in ("length_m", "width_m", "tool_width_m", "track_gauge_m"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        if not (math.isfinite(self.tool_offset_m) and abs(self.tool_offset_m) <= MAX_TOOL_OFFSET_M):
            raise ValueError(
                f"tool_offset_m must be within +-{MAX_TOOL_OFFSET_M:g} m of the reference point (+ ahead, - behind),"
                f" got {self.tool_offset_m}"
            )


GNSS_FORMATS = ("sbp", "nmea")


@dataclass(frozen=True)
class Devices:
    """Device URLs: a serial device path, `serial:///dev/X?baud=N`, or `tcp://host:port`."""

    gnss: str | None = None  # the RTK receiver's stream
    gnss_format: str = "sbp"  # sbp (Duro/Piksi, with IMU and magnetometer) or nmea
    imu: str | None = None  # a separate SBP stream with the IMU and magnetometer (an NMEA receiver has none)
    port: str | None = None  # the microcontroller's serial port (or any pyserial URL)
    obstacles: str | None = None  # LiDAR boxes as JSON lines (docs/detections.md)
    people: str | None = None  # person detections as JSON lines (docs/detections.md)
    lidar: str | None = None  # a VLP-16's packets: udp://HOST:PORT (udp://0.0.0.0:2368) or a .pcap file to replay
    camera: str | None = None  # a depth camera: realsense:// (the first), realsense://SERIAL, or a folder of .npz
    baudrate: int = 115200  # for serial devices given as a bare path
    reopen_interval_s: float = 0.5  # a device that went away is reopened this often
    lost_after_s: float = 30.0  # a device away this long is a fault: the run ends

    def __post_init__(self) -> None:
        if self.gnss_format not in GNSS_FORMATS:
            raise ValueError(f"gnss_format must be one of {', '.join(GNSS_FORMATS)}, got {self.gnss_format!r}")
        if self.baudrate <= 0:
            raise ValueError(f"baudrate must be positive, got {self.baudrate}")
        if not (self.reopen_interval_s > 0.0 and self.lost_after_s > self.reopen_interval_s):
            raise ValueError("need 0 < reopen_interval_s < lost_after_s")


@dataclass(frozen=True)
class StartupConfig:
    """What `forestnav drive` waits for before the machine may start."""

    wait_timeout_s: float = 60.0  # every input fresh and the required fix within this, or exit 2 with nothing moved
    required_fix: str = "rtk_fixed"  # the fix the machine may start on

    def __post_init__(self) -> None:
        if not self.wait_timeout_s > 0.0:
            raise ValueError(f"wait_timeout_s must be positive, got {self.wait_timeout_s}")
        if self.required_fix not in FIX_MODE_NAMES or self.required_fix == "none":
            raise ValueError(f"required_fix must be one of rtk_fixed, rtk_float, single, got {self.required_fix!r}")


@dataclass(frozen=True)
class PerceptionConfig:
    """How raw LiDAR clouds and depth-camera frames become the navigator's boxes and people."""

    lidar: CloudConfig = field(default_factory=CloudConfig)  # ground removal, clustering, boxes, tracking
    camera: CameraIntrinsics = field(default_factory=CameraIntrinsics)  # the depth camera's image and optics
    people: PeopleConfig = field(default_factory=PeopleConfig)  # the person detector, depth ranging, tracking


@dataclass(frozen=True)
class MachineProfile:
    """A validated machine profile (module docstring)."""

    name: str = "machine"
    source: str = "<defaults>"
    description: str = ""
    geometry: MachineGeometry = field(default_factory=MachineGeometry)
    mounts: Mounts = field(default_factory=Mounts)
    drive: DriveCalibration = field(default_factory=DriveCalibration)
    magnetometer: MagCalibration | None = None  # None: none installed (the simulator fits one; see sim.magcal)
    motion: MotionConfig = field(default_factory=MotionConfig)
    mission: MissionConfig = field(default_factory=MissionConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    control_rate_hz: float = 20.0  # the control tick, Hz, within CONTROL_RATE_RANGE_HZ (the simulator: divides 100)
    controller: str = DEFAULT_CONTROLLER
    planner: str = DEFAULT_PLANNER
    estimator: str = DEFAULT_ESTIMATOR
    controllers: Mapping[str, Any] = field(default_factory=dict)  # per-plugin config objects by name
    planners: Mapping[str, Any] = field(default_factory=dict)
    estimators: Mapping[str, Any] = field(default_factory=dict)
    grid: GridConfig | None = None  # None: the defaults, with half_width_m from the geometry
    devices: Devices = field(default_factory=Devices)
    link: LinkConfig = field(default_factory=LinkConfig)
    startup: StartupConfig = field(default_factory=StartupConfig)
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)

    def grid_config(self) -> GridConfig:
        return self.grid if self.grid is not None else GridConfig(half_width_m=0.5 * self.geometry.width_m)

    def with_plugins(self, controller: str | None = None, planner: str | None = None) -> MachineProfile:
        changes: dict[str, Any] = {k: v for k, v in (("controller", controller), ("planner", planner)) if v}
        return dataclasses.replace(self, **changes) if changes else self


PROFILE_KEYS = [
    "name", "description", "geometry", "mounts", "drive", "magnetometer", "motion", "mission", "safety",
    "control_rate_hz", "controller", "planner", "estimator", "controllers", "planners", "estimators", "grid",
    "devices", "link", "startup", "perception",
]  # fmt: skip
_SECTIONS: dict[str, type] = {
    "geometry": MachineGeometry, "mounts": Mounts, "motion": MotionConfig, "mission": MissionConfig,
    "safety": SafetyConfig, "grid": GridConfig, "devices": Devices, "link": LinkConfig, "startup": StartupConfig,
    "perception": PerceptionConfig,
}  # fmt: skip


def load_profile(path: str | Path) -> MachineProfile:
    return profile_from_mapping(load_mapping(path, "machine profile", "at least a name"), str(path))


def parse_profile(text: str, source: str = "<machine>") -> MachineProfile:
    return profile_from_mapping(parse_mapping(text, source, "machine profile", "at least a name"), source)


def profile_from_mapping(
    data: Mapping[str, Any],
    src: str,
    *,
    geometry: MachineGeometry | None = None,
    mounts: Mounts | None = None,
) -> MachineProfile:
    """A profile from its keys; `geometry` and `mounts` are the defaults when the keys are absent
    (a scenario derives them from its simulated machine)."""
    load_plugins()
    check_keys(data, PROFILE_KEYS, "", src)
    kw: dict[str, Any] = {"source": src}
    for key in ("name", "description"):
        if key in data:
            kw[key] = to_str(data[key], key, src)
    if "control_rate_hz" in data:
        kw["control_rate_hz"] = control_rate(data["control_rate_hz"], "control_rate_hz", src)
    for key, registry in (("controller", CONTROLLERS), ("planner", PLANNERS), ("estimator", ESTIMATORS)):
        if key in data:
            name = to_str(data[key], key, src)
            if name not in registry:
                close = difflib.get_close_matches(name, registry.names(), n=1, cutoff=0.6)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise ScenarioError(src, key, f"unknown {key} {name!r}; known: {', '.join(registry.names())}{hint}")
            kw[key] = name
    _refuse_perception_setup(data.get("perception"), src)
    for key, cls in _SECTIONS.items():
        if key in data:
            kw[key] = from_mapping(cls, data[key], key, src)
    geo = kw.get("geometry") or geometry or MachineGeometry()
    kw["geometry"] = geo
    if "mounts" not in kw and mounts is not None:
        kw["mounts"] = mounts
    drive = DriveCalibration(track_gauge_m=geo.track_gauge_m)  # the inverse kinematics use the machine's gauge
    kw["drive"] = _drive(data["drive"], src, geo) if "drive" in data else drive
    if "magnetometer" in data:
        kw["magnetometer"] = _magnetometer(data["magnetometer"], src)
    _refuse_setup_keys(data.get("estimators"), src)
    for key, registry_names, cfg_type in (
        ("controllers", CONTROLLERS.names(), _config_type(CONTROLLERS)),
        ("planners", PLANNERS.names(), _config_type(PLANNERS)),
        ("estimators", ESTIMATORS.names(), _config_type(ESTIMATORS)),
    ):
        if key in data:
            kw[key] = plugin_configs(data[key], key, registry_names, cfg_type, src)
    return MachineProfile(**kw)


# Estimator config fields that the assembly sets from the other documents, for every estimator alike:
# a value under `estimators: {NAME: {...}}` would be overwritten, so it is refused and never written.
SETUP_KEYS = {
    "declination_deg": "the mission's declination_deg",
    "declination_rad": "the mission's declination_deg",
    "gnss_heading_offset_rad": "mounts.gnss_heading_offset_deg",
    "gnss_heading_offset_deg": "mounts.gnss_heading_offset_deg",
}


# perception.lidar fields the assembly sets from the profile's other sections: refused, as SETUP_KEYS are
PERCEPTION_SETUP_KEYS = {"mount": "mounts.lidar", "machine_length_m": "geometry.length_m",
                         "machine_width_m": "geometry.width_m"}


def _refuse_perception_setup(section: Any, src: str) -> None:
    lidar = section.get("lidar") if isinstance(section, Mapping) else None
    if not isinstance(lidar, Mapping):
        return  # from_mapping reports a wrong type
    for key in lidar:
        if key in PERCEPTION_SETUP_KEYS:
            raise ScenarioError(src, f"perception.lidar.{key}",
                                f"set it as {PERCEPTION_SETUP_KEYS[key]}; the LiDAR pipeline reads it there")


def _refuse_setup_keys(estimators: Any, src: str) -> None:
    if not isinstance(estimators, Mapping):
        return  # plugin_configs reports the wrong type
    for name, section in estimators.items():
        if not isinstance(section, Mapping):
            continue
        for key in section:
            if key in SETUP_KEYS:
                raise ScenarioError(
                    src, f"estimators.{name}.{key}", f"set it as {SETUP_KEYS[key]}; every estimator reads it there"
                )


def control_rate(value: Any, path: str, src: str) -> float:
    v = to_float(value, path, src)
    lo, hi = CONTROL_RATE_RANGE_HZ
    if not lo <= v <= hi:
        raise ScenarioError(src, path, f"expected a control rate within [{lo:g}, {hi:g}] Hz, got {value}")
    return v


def _drive(value: Any, src: str, geo: MachineGeometry) -> DriveCalibration:
    """The drive section, inline or a file `calibrate-drive --out` wrote ({drive: {...}})."""
    where, section = src, value
    if isinstance(value, str):
        path = resolve(value, src)
        if not path.exists():
            raise ScenarioError(src, "drive", f"drive calibration file {str(path)!r} not found")
        doc = load_mapping(path, "drive calibration", "a drive: mapping (calibrate-drive --out writes one)")
        where = str(path)
        if "drive" not in doc:
            raise ScenarioError(where, "drive", "required key is missing (calibrate-drive --out writes {drive: {...}})")
        check_keys(doc, ["drive"], "", where)
        section = doc["drive"]
    m = expect_mapping(section, "drive", where)
    cal = from_mapping(DriveCalibration, m, "drive", where)
    if "track_gauge_m" not in m:  # a table of levels alone keeps the machine's real gauge
        cal = dataclasses.replace(cal, track_gauge_m=geo.track_gauge_m)
    return cal


MAG_KEYS = ("method", "hard_iron", "soft_iron", "field_norm_ut", "residual_rms", "residual_rms_rel", "coverage",
            "n_points", "mirrored")  # what calibrate-mag --out writes, with the fit's quality figures (MAG_EXTRAS)
MAG_EXTRAS = ("condition_number", "hard_iron_sigma_ut", "dip_deg")


def _magnetometer(value: Any, src: str) -> MagCalibration:
    """The magnetometer section, inline (calibrate-mag's `magnetometer:` mapping) or a path to that file."""
    if isinstance(value, str):
        path = resolve(value, src)
        if not path.is_file():
            raise ScenarioError(src, "magnetometer", f"calibration file {str(path)!r} not found (or not a file)")
        try:
            return load_mag_calibration(path)
        except CalibrationError as err:
            raise ScenarioError(src, "magnetometer", str(err)) from None
    m = expect_mapping(value, "magnetometer", src)
    check_keys(m, [*MAG_KEYS, *MAG_EXTRAS], "magnetometer", src)
    for k in ("hard_iron", "soft_iron"):
        if k not in m:
            raise ScenarioError(src, join("magnetometer", k), "required key is missing (calibrate-mag --out writes it)")
    try:
        cal = mag_calibration_from_dict(m, src)
    except CalibrationError as err:
        raise ScenarioError(src, "magnetometer", str(err)) from None
    extras = {k: to_float(m[k], join("magnetometer", k), src) for k in MAG_EXTRAS if k in m}
    return dataclasses.replace(cal, extras=extras) if extras else cal


def _config_type(registry: Any) -> Callable[[str], type | None]:
    def lookup(name: str) -> type | None:
        return getattr(registry.factory(name), "config_type", None)

    return lookup


def plugin_configs(
    value: Any, path: str, known: list[str], cfg_type: Callable[[str], type | None], src: str
) -> dict[str, Any]:
    m = expect_mapping(value, path, src)
    check_keys(m, known, path, src)
    out: dict[str, Any] = {}
    for name, section in m.items():
        cls = cfg_type(name)
        if cls is None:
            if section:
                raise ScenarioError(src, join(path, name), f"{name} takes no parameters")
            continue
        out[name] = from_mapping(cls, section if section is not None else {}, join(path, name), src)
    return out


# ---------------------------------------------------------------------------- writing a profile back


def _plain(value: Any) -> Any:
    """A config value as YAML-ready plain data (what from_mapping reads back to the same value)."""
    if isinstance(value, MagCalibration):  # NaN quality figures (an installed, not fitted, calibration) are left out
        return {k: v for k, v in value.to_dict().items() if not (isinstance(v, float) and not math.isfinite(v))}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def profile_to_dict(profile: MachineProfile) -> dict[str, Any]:
    """The mapping `profile_from_mapping` reads back as the same profile (round trip, tested)."""
    out: dict[str, Any] = {}
    hints = typing.get_type_hints(MachineProfile)
    for f in dataclasses.fields(MachineProfile):
        if f.name == "source":
            continue
        value = getattr(profile, f.name)
        if value is None or (f.name == "description" and not value):
            continue
        if hints[f.name] is not str and isinstance(value, Mapping) and not value:
            continue
        out[f.name] = _plain(value)
    mag = out.get("magnetometer")
    if isinstance(mag, dict):
        out["magnetometer"] = {k: v for k, v in mag.items() if v is not None}
    if "estimators" in out:  # what the assembly sets from the mission and the mounts is not the estimator's
        out["estimators"] = {
            name: {k: v for k, v in section.items() if k not in SETUP_KEYS}
            for name, section in out["estimators"].items()
        }
    lidar = out.get("perception", {}).get("lidar")
    if isinstance(lidar, dict):  # nor are the LiDAR pipeline's mount and footprint its own (mounts, geometry)
        out["perception"]["lidar"] = {k: v for k, v in lidar.items() if k not in PERCEPTION_SETUP_KEYS}
    return out
