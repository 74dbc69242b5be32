"""The reference of every key of the machine profile, the mission and the scenario (`docs/keys.md`).

Generated from the config types so that it cannot drift from the loader: the dataclass sections
(everything `forestnav.core.config.from_mapping` reads) are walked field by field, with the type,
the default of a default instance, the unit from the name's suffix and the field's trailing
comment; the keys the parsers read by hand (`profile_from_mapping`, `mission_from_mapping`,
`forestnav.sim.scenario._world` and its helpers) are listed here explicitly, their defaults taken
from the dataclasses or constants the parsers use wherever one exists. `scripts/gen_keys.py`
writes the file; `tests/test_docs_keys.py` regenerates it and checks it against the loader.
"""

from __future__ import annotations

import ast
import dataclasses
import enum
import inspect
import io
import math
import textwrap
import tokenize
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

NO_DEFAULT = "required"

# Name suffix -> unit, longest first (the first match wins). `_rad` keys may be written as `_deg`.
UNIT_SUFFIXES: tuple[tuple[str, str], ...] = (
    ("_radps_per_sqrt_s", "rad/s/√s"),
    ("_rad_per_sqrt_s", "rad/√s"),
    ("_m_per_sqrt_s", "m/√s"),
    ("_per_sqrt_s", "1/√s"),
    ("_radps_per_m_s", "rad/s per m·s"),
    ("_radps_per_m", "rad/s per m"),
    ("_rad_per_m_s", "rad per m·s"),
    ("_rad_s_per_m", "rad·s/m"),
    ("_rad_per_m", "rad/m"),
    ("_rad_per_step", "rad per step"),
    ("_per_m2_s", "1/(m²·s)"),
    ("_per_m", "1/m"),
    ("_per_s2", "1/s²"),
    ("_per_s", "1/s"),
    ("_radps2", "rad/s²"),
    ("_radps", "rad/s"),
    ("_mps2", "m/s²"),
    ("_mps", "m/s"),
    ("_rad", "rad"),
    ("_deg", "deg"),
    ("_hz", "Hz"),
    ("_ut", "µT"),
    ("_cells", "cells"),
    ("_level", "level 0..255"),
    ("_m", "m"),
    ("_s", "s"),
)


def unit_of(name: str) -> str:
    """The unit a key's name says (`cruise_speed_mps` -> m/s), or '' when its name carries none."""
    for suffix, unit in UNIT_SUFFIXES:
        if name.endswith(suffix):
            return unit
    return ""


@dataclass(frozen=True)
class KeyDoc:
    """One key as written in a file: dotted path, `[]` for a list's items."""

    key: str
    kind: str  # number, integer, true/false, string, [3 numbers], ...
    unit: str
    default: str  # rendered; NO_DEFAULT when the key must be given
    doc: str = ""
    alt: str = ""  # the other accepted spelling (`x_rad` for `x_deg`)
    attr: str | None = None  # where the default lands on a loaded Scenario (tests), e.g. "profile.motion.x_rad"
    value: Any = None  # the default as the loader holds it (radians for an angle)


@dataclass(frozen=True)
class Section:
    """A table of keys: a dataclass section or a group the parsers read by hand."""

    title: str
    intro: str
    keys: tuple[KeyDoc, ...]
    example: str = ""  # YAML using every key of a hand-parsed section (the test loads it)
    hand: bool = False  # read by hand in a parser, not by from_mapping


@dataclass(frozen=True)
class Document:
    title: str
    intro: str
    sections: tuple[Section, ...] = field(default_factory=tuple)


# ---------------------------------------------------------------------------- rendering values


def fmt_value(value: Any) -> str:
    """A default as YAML would write it: numbers without float noise, lists in flow style."""
    if value is None:
        return "null"
    if isinstance(value, enum.Enum):  # its file spelling (FixMode.RTK_FIXED -> rtk_fixed)
        return str(getattr(value, "label", value.name.lower()))
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            return str(value)
        text = repr(round(value, 9))
        return text[:-2] if text.endswith(".0") else text
    if isinstance(value, str):
        return value if value else '""'
    if isinstance(value, tuple | list):
        return "[" + ", ".join(fmt_value(v) for v in value) + "]"
    return str(value)


def _kind(hint: Any) -> str:
    origin = typing.get_origin(hint)
    if hint is float:
        return "number"
    if hint is int:
        return "integer"
    if hint is bool:
        return "true/false"
    if hint is str:
        return "string"
    if origin in (types.UnionType, typing.Union):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        return f"{_kind(args[0])} or null"
    if origin is tuple:
        targs = typing.get_args(hint)
        if len(targs) == 2 and targs[1] is Ellipsis:
            return f"list of {_kind(targs[0])}"
        if len(set(targs)) == 1:
            return f"[{len(targs)} {_kind(targs[0])}s]".replace("numbers]s", "numbers]")
        return "[" + ", ".join(_kind(a) for a in targs) + "]"
    if origin is dict or hint is dict:
        return "mapping"
    return getattr(hint, "__name__", str(hint))


def _field_comments(cls: type) -> dict[str, str]:
    """Each field's trailing `# comment` in the class source (dataclass fields keep no docstrings)."""
    try:
        source = textwrap.dedent(inspect.getsource(cls))
    except (OSError, TypeError):
        return {}
    lines: dict[int, str] = {}
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.COMMENT:
            lines[tok.start[0]] = tok.string.lstrip("#").strip()
    out: dict[str, str] = {}
    tree = ast.parse(source)
    body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
    for node in body:
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            end = node.end_lineno or node.lineno
            comment = lines.get(end) or lines.get(node.lineno)
            if comment and not comment.startswith(("type:", "noqa", "fmt:")):
                out[node.target.id] = comment
    return out


def _docline(cls: type) -> str:
    doc = inspect.getdoc(cls) or ""
    if doc.startswith(cls.__name__ + "("):  # dataclass's generated signature: no docstring
        return ""
    return doc.split("\n\n", 1)[0].replace("\n", " ")


def _unwrap_dataclass(hint: Any) -> type | None:
    if dataclasses.is_dataclass(hint) and isinstance(hint, type):
        return hint
    if typing.get_origin(hint) in (types.UnionType, typing.Union):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(args) == 1 and dataclasses.is_dataclass(args[0]) and isinstance(args[0], type):
            return args[0]
    return None


# ---------------------------------------------------------------------------- walking the dataclasses


@dataclass(frozen=True)
class _Walk:
    """What to say beyond the dataclass itself: choices for string keys, derived defaults, left-out keys."""

    choices: Mapping[str, tuple[str, ...]] = field(default_factory=dict)  # dotted key (as _rad) -> choices
    derived: Mapping[str, str] = field(default_factory=dict)  # dotted key (as _rad) -> where the default comes from
    skip: frozenset[str] = frozenset()  # field names left out (refused or internal)
    notes: Mapping[str, str] = field(default_factory=dict)  # dotted key -> extra text


def walk(cls: type, prefix: str, attr: str | None, ctx: _Walk, base: Any = None) -> list[Section]:
    """Sections for dataclass `cls` at `prefix` (its nested dataclasses get sections of their own)."""
    hints = typing.get_type_hints(cls)
    comments = _field_comments(cls)
    inst = base if base is not None else cls()
    keys: list[KeyDoc] = []
    nested: list[Section] = []
    for f in dataclasses.fields(cls):
        if f.name in ctx.skip:
            continue
        hint = hints[f.name]
        value = getattr(inst, f.name)
        path = f"{prefix}.{f.name}"
        sub_attr = f"{attr}.{f.name}" if attr is not None else None
        sub = _unwrap_dataclass(hint)
        if sub is not None:
            nested.extend(walk(sub, path, sub_attr, ctx, value if isinstance(value, sub) else None))
            continue
        doc = comments.get(f.name, "")
        if path in ctx.notes:
            doc = f"{doc}; {ctx.notes[path]}" if doc else ctx.notes[path]
        kind = _kind(hint)
        if path in ctx.choices:
            kind = "one of " + ", ".join(ctx.choices[path])
        default = fmt_value(value)
        unit, key, alt = unit_of(f.name), path, ""
        if f.name.endswith("_rad"):  # from_mapping reads `x_deg` in degrees for a field `x_rad`
            key, alt, unit = path[: -len("_rad")] + "_deg", path, "deg"
            default = fmt_value(math.degrees(value)) if isinstance(value, float) else default
        elif unit.startswith("rad") and isinstance(value, float) and value != 0.0:  # no `_deg` spelling: say it
            deg = math.degrees(value)
            if round(deg, 6) == round(deg):
                default = f"{fmt_value(round(value, 6))} (= {fmt_value(deg)} deg)"
        if path in ctx.derived:
            default = f"{default} ({ctx.derived[path]})"
        keys.append(KeyDoc(key, kind, unit, default, doc, alt, sub_attr, value))
    intro = _docline(cls)
    return [Section(f"`{prefix}`", intro, tuple(keys)), *nested] if keys else nested


# ---------------------------------------------------------------------------- the documents


def _k(
    key: str, kind: str, unit: str, default: str, doc: str, alt: str = "", attr: str | None = None, value: Any = None
) -> KeyDoc:
    return KeyDoc(key, kind, unit, default, doc, alt, attr, value)


def _dc_default(cls: type, name: str) -> Any:
    f = {f.name: f for f in dataclasses.fields(cls)}[name]
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    raise KeyError(f"{cls.__name__}.{name} has no default")


def profile_document() -> Document:
    """The machine profile (`machine.yaml`), every key; a scenario may hold the same keys inline."""
    from forestnav.actuation.levels import MAPPINGS
    from forestnav.config import profile as P
    from forestnav.control.base import CONTROLLERS
    from forestnav.core.types import FIX_MODE_NAMES
    from forestnav.estimation.base import ESTIMATORS
    from forestnav.planning.base import PLANNERS
    from forestnav.plugins import load_plugins

    load_plugins()
    mp = P.MachineProfile
    lo, hi = P.CONTROL_RATE_RANGE_HZ
    registries: dict[str, Any] = {"controller": CONTROLLERS, "planner": PLANNERS, "estimator": ESTIMATORS}
    top = [
        _k(
            "name",
            "string",
            "",
            fmt_value(_dc_default(mp, "name")),
            "the machine's name (in a scenario: the scenario's name; a `machine:` file keeps its own)",
        ),
        _k("description", "string", "", '""', "free text"),
        _k(
            "control_rate_hz",
            "number",
            "Hz",
            fmt_value(_dc_default(mp, "control_rate_hz")),
            f"the control tick, within [{lo:g}, {hi:g}] Hz; the simulator also needs a divisor of its "
            "100 Hz physics step",
            attr="profile.control_rate_hz",
            value=_dc_default(mp, "control_rate_hz"),
        ),
    ]
    hints = typing.get_type_hints(mp)
    by_hand = ("drive", "magnetometer")  # a mapping or a path: rows of their own
    sectioned = [k for k in P.PROFILE_KEYS if _unwrap_dataclass(hints[k]) is not None and k not in by_hand]
    for key, reg in registries.items():
        default = _dc_default(mp, key)
        top.append(
            _k(
                key,
                "one of " + ", ".join(reg.names()),
                "",
                default,
                f"the {key} plugin",
                attr=f"profile.{key}",
                value=default,
            )
        )
    top += [
        _k(
            ", ".join(sectioned),
            "mapping",
            "",
            "defaults",
            "the sections below; a section gives only the keys it changes, the rest keep their defaults",
        ),
        _k(
            "drive",
            "mapping or path",
            "",
            "defaults",
            "the level table (`drive.*` below) inline, or the path (relative to the file naming it) of the YAML "
            "`forestnav calibrate-drive --out` writes: `{drive: {...}}`",
        ),
        _k(
            "magnetometer",
            "mapping or path",
            "",
            "null",
            "the compass calibration (`magnetometer.*` below) inline, or the path of the YAML `forestnav "
            "calibrate-mag --out` writes: `{magnetometer: {...}}`; null: none installed (the simulator then "
            "installs the one calibrate-mag fits from the simulated box's calibration dance)",
        ),
        _k(
            "controllers, planners, estimators",
            "mapping",
            "",
            "{}",
            "`{NAME: {...}}`: each plugin's parameters (sections below); a plugin without parameters takes `{}`",
        ),
    ]
    sections = [Section("Top level", "Read by hand in `profile_from_mapping` (`PROFILE_KEYS`).", tuple(top), hand=True)]

    ctx = _Walk(
        choices={
            "mounts.imu_axes": P.IMU_AXES,
            "devices.gnss_format": P.GNSS_FORMATS,
            "startup.required_fix": tuple(m for m in FIX_MODE_NAMES if m != "none"),
            "drive.mapping": tuple(MAPPINGS),
        },
        derived={
            "drive.track_gauge_m": "`geometry.track_gauge_m`",
            "grid.half_width_m": "half of `geometry.width_m`",
        },
    )
    for key in P.PROFILE_KEYS:
        cls = _unwrap_dataclass(hints[key])
        if cls is None or key == "magnetometer":
            continue
        attr = "profile.grid_config()" if key == "grid" else f"profile.{key}"
        sections.extend(walk(cls, key, attr, ctx))

    mag_units = {
        "hard_iron": ("[3 numbers]", "µT"),
        "soft_iron": ("3 rows of [3 numbers]", ""),
        "method": ("string", ""),
        "n_points": ("integer", ""),
        "mirrored": ("true/false", ""),
        "residual_rms": ("number", "µT"),
        "residual_rms_rel": ("number", "fraction"),
        "coverage": ("number", "fraction 0..1"),
        "condition_number": ("number", ""),
    }
    mag_docs = {
        "method": "the fit that made it: lsq, ellipsoid (informative)",
        "hard_iron": "offset subtracted from the raw field: calibrated = soft_iron · (raw − hard_iron)",
        "soft_iron": "3×3 matrix applied after the offset (must not be singular)",
        "field_norm_ut": "|calibrated| the fit aimed at (the site's field)",
        "residual_rms": "RMS of |calibrated| − field norm over the samples (fit quality)",
        "residual_rms_rel": "the same, divided by the field norm",
        "coverage": "fraction of the sphere the samples covered",
        "n_points": "samples fitted",
        "mirrored": "the samples were reflected through the first centre estimate",
        "condition_number": "conditioning of the fit",
        "hard_iron_sigma_ut": "1-sigma of the hard-iron estimate",
        "dip_deg": "magnetic dip the accelerometer saw",
    }
    mag_keys = []
    for name in (*P.MAG_KEYS, *P.MAG_EXTRAS):
        kind, unit = mag_units.get(name, ("number", unit_of(name)))
        default = NO_DEFAULT if name in ("hard_iron", "soft_iron") else ("lsq" if name == "method" else "not given")
        mag_keys.append(_k(f"magnetometer.{name}", kind, unit, default, mag_docs.get(name, "")))
    sections.append(
        Section(
            "`magnetometer`",
            "Read by hand (`MAG_KEYS`, `MAG_EXTRAS`): what `calibrate-mag --out` writes; only "
            "`hard_iron` and `soft_iron` act, the rest record the fit's quality.",
            tuple(mag_keys),
            example=textwrap.dedent("""\
            magnetometer:
              method: lsq
              hard_iron: [12.0, -7.0, 4.0]
              soft_iron: [[0.95, -0.03, 0.02], [-0.03, 1.05, -0.02], [0.02, -0.02, 0.99]]
              field_norm_ut: 44.0
              residual_rms: 0.3
              residual_rms_rel: 0.007
              coverage: 0.8
              n_points: 600
              mirrored: false
              condition_number: 3.1
              hard_iron_sigma_ut: 0.05
              dip_deg: 53.0
            """),
            hand=True,
        )
    )

    plugin_kinds: tuple[tuple[str, Any], ...] = (
        ("controllers", CONTROLLERS),
        ("planners", PLANNERS),
        ("estimators", ESTIMATORS),
    )
    for key, reg in plugin_kinds:
        plain = []
        for name in reg.names():
            cls = getattr(reg.factory(name), "config_type", None)
            if cls is None:
                plain.append(name)
                continue
            skip = frozenset(k for k in P.SETUP_KEYS if key == "estimators")
            secs = walk(cls, f"{key}.{name}", f"profile.{key}[{name}]", _Walk(skip=skip))
            if skip:
                refused = ", ".join(f"`{k}`" for k in sorted(P.SETUP_KEYS))
                secs[0] = dataclasses.replace(
                    secs[0],
                    intro=f"{secs[0].intro} Refused here, set elsewhere for every "
                    f"estimator: {refused} (the mission's `declination_deg`, "
                    "`mounts.gnss_heading_offset_deg`).".strip(),
                )
            sections.extend(secs)
        if plain:
            names = ", ".join(f"`{n}`" for n in plain)
            sections.append(Section(f"`{key}`: {names}", "No parameters (`{}` or nothing).", ()))
    intro = (
        "What the machine is, once per sensor box (`forestnav.config.profile`); `forestnav drive --machine` "
        "reads it, and a scenario holds the same keys inline or names the file with `machine:`."
    )
    return Document("The machine profile (`machine.yaml`)", intro, tuple(sections))


def mission_document() -> Document:
    from forestnav.config import mission as M

    keys = (
        _k("name", "string", "", "the file's stem", "the mission's name (in a scenario: the scenario's)"),
        _k("description", "string", "", '""', "free text"),
        _k(
            "datum",
            "{lat, lon}",
            "deg",
            fmt_value(M.DEFAULT_DATUM),
            "origin of the local ENU frame (x east, y north, metres); a `{lat, lon}` waypoint needs it given",
            attr="mission.datum",
            value=M.DEFAULT_DATUM,
        ),
        _k("datum.lat", "number", "deg", NO_DEFAULT, "latitude, within [-90, 90] (WGS84)"),
        _k("datum.lon", "number", "deg", NO_DEFAULT, "longitude, within [-180, 180] (WGS84)"),
        _k(
            "declination_deg",
            "number",
            "deg",
            "null",
            "magnetic declination at the site, east positive, within [-90, 90]; null: the compass uses 0 on the "
            "machine, and a scenario uses `sensors.mag.declination_deg` (the simulated field's)",
            alt="declination_rad",
        ),
        _k(
            "waypoints",
            "list of [x, y] or {lat, lon}",
            "m or deg",
            NO_DEFAULT,
            "the goals in order; the first line starts where the machine is when the mission starts",
        ),
        _k("waypoints[].lat", "number", "deg", NO_DEFAULT, "a waypoint given as {lat, lon} (needs `datum`)"),
        _k("waypoints[].lon", "number", "deg", NO_DEFAULT, "its longitude"),
        _k(
            "geofence",
            "list of [x, y]",
            "m",
            "null",
            "the work area: a polygon of at least 3 points in the local frame; every waypoint must lie inside it; "
            "null: none",
            attr="mission.geofence",
            value=None,
        ),
        _k(
            "area",
            "{boundary, holes}",
            "m",
            "null",
            "the work area (what `plan-area` writes with the passes; coverage is measured against it); null: a "
            "waypoint mission",
            attr="mission.area",
            value=None,
        ),
        _k("area.boundary", "list of [x, y]", "m", NO_DEFAULT, "the outer ring: a simple polygon of 3 points or more"),
        _k("area.holes", "list of lists of [x, y]", "m", "[]",
           "rings not to be worked, each a simple polygon inside the boundary, apart from the others"),
    )
    example = textwrap.dedent("""\
        name: north_stand
        description: first stand
        datum: {lat: 40.2033, lon: -8.4103}
        declination_deg: -0.9
        waypoints:
          - [8, 0]
          - {lat: 40.20357, lon: -8.41030}
        geofence: [[-5, -5], [40, -5], [40, 40], [-5, 40]]
        area:
          boundary: [[-4, -4], [39, -4], [39, 39], [-4, 39]]
          holes: [[[10, 10], [14, 10], [14, 14]]]
        """)
    intro = (
        f"Where the work is (`forestnav.config.mission`, read by hand: `MISSION_KEYS` = "
        f"{', '.join(f'`{k}`' for k in M.MISSION_KEYS)}); `forestnav drive --mission` reads it, and a scenario "
        "holds the same keys inline or names the file with `mission: FILE`. Every local point (the waypoints, "
        f"the geofence, and a scenario's start, obstacles and people) must lie within {M.LOCAL_EXTENT_M / 1000:g} km "
        "of the datum (`LOCAL_EXTENT_M`)."
    )
    section = Section("Keys", "", keys, example=example, hand=True)
    return Document("The mission (`mission.yaml`)", intro, (section,))


def scenario_document() -> Document:
    from forestnav.core.inputs import SEED_LIMIT
    from forestnav.core.types import FIX_MODE_NAMES
    from forestnav.sim import scenario as S

    wc = S.WorldConfig
    modes = ", ".join(FIX_MODE_NAMES)
    top = (
        _k("name", "string", "", NO_DEFAULT, "the scenario's name"),
        _k("description", "string", "", '""', "free text"),
        _k(
            "machine",
            "path",
            "",
            "none",
            "a machine profile file; the scenario's inline profile keys then override it, key by key",
        ),
        _k(
            "mission",
            "path or mapping",
            "",
            "none",
            "a string names a mission file (then no mission key may be inline); a mapping is the profile's "
            "`mission` section (goal tolerance)",
        ),
        _k(", ".join(S._PROFILE_INLINE), "", "", "", "the machine profile's keys inline, as in `machine.yaml`"),
        _k(
            ", ".join(S._MISSION_INLINE),
            "",
            "",
            "",
            "the mission's keys inline, as in `mission.yaml`; `waypoints` is required unless `mission: FILE` or "
            "`area` (an area mission: the passes are planned at load time, docs/coverage.md)",
        ),
        _k("area.file", "path", "", "none",
           "an area mission's area from a GeoJSON, KML or YAML file (relative to the scenario; lat/lon with `datum`),"
           " in place of `area.boundary`"),
        _k("area.part", "integer", "", "none", "with `area.file`: the polygon to plan when the file holds several"),
        _k("area.trees", "list of [x, y, radius]", "m", "[]",
           "small obstacles of the area, left to avoidance while driving (not simulated: give them as obstacles)"),
        _k("area.keep_out", "list of lists of [x, y]", "m", "[]", "polygons not to be worked, cut out like holes"),
        _k("coverage", "mapping", "", "the defaults below", "how an area mission's passes are planned"),
        _k("coverage.tool_width_m", "number", "m", "`geometry.tool_width_m`", "the tool's working width, > 0"),
        _k("coverage.headland_m", "number or auto", "m", "auto",
           "headland width; auto: as many rings as the machine's turns need"),
        _k("coverage.angle_deg", "number or auto", "deg", "auto",
           "swath direction, CCW from east; auto: the fewest turns (or, with `objective: length`, the shortest path)"),
        _k("coverage.order", "one of boustrophedon, snake", "", "boustrophedon", "the order of the swaths in a cell"),
        _k("coverage.objective", "one of turns, length", "", "turns", "what `angle_deg: auto` minimises"),
        _k("coverage.turn_radius_m", "number", "m", "0", "0: pivot turns; > 0: U or loop turns of this radius"),
        _k("coverage.split_size_m", "number", "m", "`coverage.tool_width_m`",
           "an obstacle wider than this across (its bounding circle) is planned round; a smaller one is left to "
           "avoidance while driving"),
    )
    seed_d, dur_d = _dc_default(wc, "seed"), _dc_default(wc, "duration_limit_s")
    gnss_d = _dc_default(wc, "gnss_mode")
    reset_d = _dc_default(S.EStopEvent, "reset_delay_s")
    world = (
        _k(
            "start",
            "{x, y, yaw_deg}",
            "",
            NO_DEFAULT,
            "the simulated machine's start pose; its footprint must be clear of every obstacle and inside the geofence",
        ),
        _k("start.x", "number", "m", NO_DEFAULT, "east, local frame"),
        _k("start.y", "number", "m", NO_DEFAULT, "north, local frame"),
        _k(
            "start.yaw_deg",
            "number",
            "deg",
            "0",
            "heading, counter-clockwise from east",
            alt="start.yaw_rad",
            attr="world.start.yaw_rad",
            value=0.0,
        ),
        _k(
            "seed",
            "integer",
            "",
            fmt_value(seed_d),
            f"the run's seed when `--seed` is not given, in [0, 2**{int(math.log2(SEED_LIMIT))})",
            attr="world.seed",
            value=seed_d,
        ),
        _k(
            "duration_limit_s",
            "number",
            "s",
            fmt_value(dur_d),
            f"simulated time after which the run ends, > 0 and at most {S.MAX_DURATION_S:g}; an area mission that"
            f" gives none may run {S.AREA_DURATION_FACTOR:g} times its estimated time",
            attr="world.duration_limit_s",
            value=dur_d,
        ),
        _k(
            "obstacles",
            "list",
            "",
            "[]",
            "static obstacles, one of the three shapes below",
            attr="world.obstacles",
            value=(),
        ),
        _k("obstacles[].shape", "one of " + ", ".join(S._SHAPE_KEYS), "", NO_DEFAULT, "the shape's keys follow"),
        _k("obstacles[].x", "number", "m", NO_DEFAULT, "centre, east (circle, box)"),
        _k("obstacles[].y", "number", "m", NO_DEFAULT, "centre, north (circle, box)"),
        _k("obstacles[].radius", "number", "m", NO_DEFAULT, "a circle's radius, > 0"),
        _k("obstacles[].length", "number", "m", NO_DEFAULT, "a box's side along its yaw, > 0"),
        _k("obstacles[].width", "number", "m", NO_DEFAULT, "a box's other side, > 0"),
        _k("obstacles[].yaw_deg", "number", "deg", "0", "a box's orientation", alt="obstacles[].yaw_rad"),
        _k("obstacles[].points", "list of [x, y]", "m", NO_DEFAULT, "a polygon's corners (at least 3, simple)"),
        _k("obstacles[].height", "number", "m", "8 (circle), 1.5 (box, polygon)",
           "how tall it stands, for the simulated LiDAR and camera (a circle is a tree trunk), > 0"),
        _k("people", "list", "", "[]", "people walking a path", attr="world.people", value=()),
        _k("people[].path", "list of [x, y]", "m", NO_DEFAULT, "the polyline walked (one point: standing)"),
        _k(
            "people[].speed_mps",
            "number",
            "m/s",
            "1",
            "walking speed, >= 0",
            attr="world.people[0].speed_mps",
            value=1.0,
        ),
        _k(
            "people[].loop",
            "true/false",
            "",
            "false",
            "walk the path back and forth",
            attr="world.people[0].loop",
            value=False,
        ),
        _k(
            "people[].start_s",
            "number",
            "s",
            "0",
            "when the person starts walking",
            attr="world.people[0].start_s",
            value=0.0,
        ),
        _k("gnss", "{mode, events}", "", "the defaults below", "the simulated fix mode over time"),
        _k(
            "gnss.mode",
            f"one of {modes}",
            "",
            fmt_value(gnss_d),
            "the fix mode from the start",
            attr="world.gnss_mode",
            value=gnss_d,
        ),
        _k("gnss.events[].t_s", "number", "s", NO_DEFAULT, "from this time on ..."),
        _k("gnss.events[].mode", f"one of {modes}", "", NO_DEFAULT, "... the fix is of this mode"),
        _k(
            "estop",
            "list",
            "",
            "[]",
            "e-stop presses; the e-stop latches until the operator's reset",
            attr="world.estop",
            value=(),
        ),
        _k("estop[].t_s", "number", "s", NO_DEFAULT, "the e-stop is pressed (it latches)"),
        _k("estop[].duration_s", "number", "s", NO_DEFAULT, "released this long after, > 0"),
        _k(
            "estop[].reset_delay_s",
            "number",
            "s",
            fmt_value(reset_d),
            "the operator's reset comes this long after the release",
            attr="world.estop[0].reset_delay_s",
            value=reset_d,
        ),
        _k(
            "serial_link",
            "true/false",
            "",
            fmt_value(_dc_default(wc, "serial_link")),
            "drive the tracks through the emulated microcontroller and its serial link (a `link_loss` fault turns "
            "it on)",
            attr="world.serial_link",
            value=_dc_default(wc, "serial_link"),
        ),
        _k("faults", "mapping", "", "none", "injected faults (`faults.*` below)"),
        _k("terrain, tractor, sensors", "mapping", "", "defaults", "the sections below"),
    )
    world_example = textwrap.dedent("""\
        start: {x: 0.0, y: 0.0, yaw_deg: 0.0}
        seed: 1
        duration_limit_s: 300
        obstacles:
          - {shape: circle, x: 8.0, y: 0.6, radius: 1.0}
          - {shape: box, x: 15.0, y: 1.2, length: 1.5, width: 3.0, yaw_deg: 10, height: 0.8}
          - {shape: polygon, points: [[20, -1], [22, -1], [21, 1]]}
        people:
          - {path: [[5, 5], [5, -5]], speed_mps: 1.2, loop: true, start_s: 10}
        gnss:
          mode: rtk_fixed
          events: [{t_s: 20, mode: rtk_float}, {t_s: 40, mode: rtk_fixed}]
        estop: [{t_s: 12, duration_s: 3, reset_delay_s: 2}]
        serial_link: true
        """)
    faults = []
    kinds = {
        "mag_disturbance": "an extra field at the compass (a steel mass nearby)",
        "link_loss": "the serial cable cut both ways (turns `serial_link` on)",
        "silent": "a sensor sends nothing (its connection stays up)",
        "stream_loss": "a device's connection closes and cannot be reopened until the fault ends",
        "garbage": "a device sends noise instead of messages",
    }
    for kind, what in kinds.items():
        faults.append(_k(f"faults.{kind}[].t_s", "number", "s", NO_DEFAULT, f"{what}: from this time ..."))
        faults.append(_k(f"faults.{kind}[].duration_s", "number", "s", NO_DEFAULT, "... for this long, > 0"))
        if kind == "mag_disturbance":
            faults.append(_k(f"faults.{kind}[].field_ut", "[3 numbers]", "µT", NO_DEFAULT, "the field, body frame"))
        if kind == "silent":
            faults.append(
                _k(
                    f"faults.{kind}[].sensor",
                    "one of " + ", ".join(S.SILENT_SENSORS),
                    "",
                    NO_DEFAULT,
                    "the sensor silenced",
                )
            )
        if kind in ("stream_loss", "garbage"):
            faults.append(
                _k(
                    f"faults.{kind}[].stream",
                    "one of " + ", ".join(S.STREAMS),
                    "",
                    NO_DEFAULT,
                    "the device stream (`receiver`: the GNSS stream with what it carries)",
                )
            )
    faults_example = textwrap.dedent("""\
        faults:
          mag_disturbance: [{t_s: 10, duration_s: 5, field_ut: [20, 0, 0]}]
          link_loss: [{t_s: 30, duration_s: 0.5}]
          silent: [{sensor: gnss, t_s: 15, duration_s: 2}]
          stream_loss: [{stream: receiver, t_s: 40, duration_s: 3}]
          garbage: [{stream: obstacles, t_s: 50, duration_s: 2}]
        """)
    ctx = _Walk(
        derived={
            **{f"tractor.{k}": f"`geometry.{k}`" for k in ("length_m", "width_m", "tool_width_m", "track_gauge_m")},
            "sensors.antenna_fwd_m": "`mounts.antenna_fwd_m`",
            "sensors.antenna_left_m": "`mounts.antenna_left_m`",
            "sensors.lidar.mount_fwd_m": "`mounts.lidar.fwd_m`",
            "sensors.mag.declination_rad": "the mission's `declination_deg` when given",
            "sensors.gnss_heading.offset_rad": "`mounts.gnss_heading_offset_deg`",
        },
    )
    from forestnav.sim import world as W
    from forestnav.sim.sensors import SensorsConfig
    from forestnav.sim.tractor import TractorConfig

    sections = [
        Section("Top level", "Read by hand in `forestnav.sim.scenario` (`TOP_KEYS`).", top, hand=True),
        Section(
            "The world",
            "Read by hand in `forestnav.sim.scenario` (`WORLD_KEYS`): what only the simulator reads.",
            world,
            example=world_example,
            hand=True,
        ),
        Section(
            "`faults`",
            "Read by hand (`_faults`): each kind a list of timed faults, every key required; a "
            "fault is active on [t_s, t_s + duration_s).",
            tuple(faults),
            example=faults_example,
            hand=True,
        ),
        *walk(W.TerrainConfig, "terrain", "world.terrain", ctx),
        *walk(TractorConfig, "tractor", "world.tractor", ctx),
        *walk(SensorsConfig, "sensors", "world.sensors", ctx),
    ]
    intro = (
        "A scenario (`forestnav.sim.scenario`) is a machine profile + a mission + the simulated world in one "
        "file (`scenarios/square.yaml` is the smallest). The world's `tractor` and `sensors` sections default "
        "to the profile's `geometry` and `mounts`; a one-file scenario that gives no `geometry` or `mounts` "
        "takes them from `tractor` and `sensors` instead."
    )
    return Document("The scenario (`forestnav run SCENARIO`)", intro, tuple(sections))


def documents() -> tuple[Document, ...]:
    return (profile_document(), mission_document(), scenario_document())


# ---------------------------------------------------------------------------- markdown


HEADER = """\
# Every key of the machine profile, the mission and the scenario

Generated by `scripts/gen_keys.py` from the config types (`forestnav.config.reference`); do not edit
it by hand: `tests/test_docs_keys.py` fails when this file and the code disagree.

How the files are read (`forestnav.core.config.from_mapping` and the parsers):

- A key left out keeps the default shown; a section (`motion: {cruise_speed_mps: 0.5}`) gives only
  the keys it changes. A misspelt key is an error that names the file, the key path and the closest
  known key (exit 2).
- Units are in the names. A key ending in `_rad` may be written as `_deg` (degrees, converted on
  load), never both: the tables show the `_deg` spelling with its default in degrees.
- A fixed-size list (`[3 numbers]`) is a YAML list; `null` means "not set" where the type allows it.
- A default "(`other.key`)" is taken from that key when this one is not given.

| suffix | unit |
|---|---|
"""


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _key_cell(k: KeyDoc) -> str:
    text = f"`{k.key}`"
    if k.alt:
        text += f" or `{k.alt}`"
    return text


def _default_cell(k: KeyDoc) -> str:
    if k.default in (NO_DEFAULT, "") or k.default.startswith(("defaults", "not given", "none", "the ")):
        return _cell(k.default)
    head, sep, rest = k.default.partition(" (")
    return _cell(f"`{head}`" + (f" ({rest}" if sep else ""))


def render(docs: tuple[Document, ...] | None = None) -> str:
    """docs/keys.md's text."""
    docs = documents() if docs is None else docs
    out = [HEADER]
    units: dict[str, list[str]] = {}
    for suffix, unit in UNIT_SUFFIXES:
        units.setdefault(unit, []).append(f"`{suffix}`")
    out.extend(f"| {', '.join(s)} | {u} |\n" for u, s in units.items())
    out.append("\nContents: " + ", ".join(f"[{d.title}](#{_anchor(d.title)})" for d in docs) + ".\n")
    for d in docs:
        out.append(f"\n## {d.title}\n\n{d.intro}\n")
        for s in d.sections:
            out.append(f"\n### {s.title}\n\n")
            if s.intro:
                out.append(f"{s.intro}\n\n")
            if s.keys:
                out.append("| key | type | unit | default | meaning |\n|---|---|---|---|---|\n")
                for k in s.keys:
                    out.append(
                        f"| {_key_cell(k)} | {_cell(k.kind)} | {_cell(k.unit)} | {_default_cell(k)} | "
                        f"{_cell(k.doc)} |\n"
                    )
            if s.example:
                out.append(f"\n```yaml\n{s.example}```\n")
    return "".join(out)


def _anchor(title: str) -> str:
    """GitHub's heading anchor: lower case, punctuation dropped, spaces to hyphens."""
    keep = "".join(c for c in title.lower() if c.isalnum() or c in " -_")
    return keep.replace(" ", "-")


def all_keys(docs: tuple[Document, ...] | None = None) -> list[KeyDoc]:
    docs = documents() if docs is None else docs
    return [k for d in docs for s in d.sections for k in s.keys]
