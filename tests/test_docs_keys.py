"""docs/keys.md: generated from the config types, every accepted key in it, its defaults the loader's."""

from __future__ import annotations

import math
import re
import textwrap
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest
import yaml

from forestnav.config.mission import MISSION_KEYS, parse_mission
from forestnav.config.profile import MAG_EXTRAS, MAG_KEYS, PROFILE_KEYS, parse_profile
from forestnav.config.reference import KeyDoc, Section, all_keys, documents, render, unit_of
from forestnav.sim import scenario as S
from forestnav.sim.scenario import load_scenario, parse_scenario

ROOT = Path(__file__).resolve().parents[1]
KEYS_MD = ROOT / "docs" / "keys.md"


@pytest.fixture(scope="module")
def docs() -> tuple[Any, ...]:
    return documents()


@pytest.fixture(scope="module")
def keys(docs: tuple[Any, ...]) -> list[KeyDoc]:
    return all_keys(docs)


def _row(text: str, key: str) -> list[str]:
    """The cells of the table row whose key cell starts with `key`."""
    for line in text.splitlines():
        if line.startswith(f"| `{key}`"):
            return [c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]]
    raise AssertionError(f"no row for {key} in docs/keys.md")


def test_keys_md_is_what_the_generator_writes_from_the_code(docs: tuple[Any, ...]) -> None:
    assert KEYS_MD.read_text(encoding="utf-8") == render(docs), "docs/keys.md is stale: run scripts/gen_keys.py"


def test_known_keys_appear_with_their_unit_and_default() -> None:
    text = KEYS_MD.read_text(encoding="utf-8")
    assert _row(text, "motion.cruise_speed_mps") == [
        "`motion.cruise_speed_mps`", "number", "m/s", "`0.8`", "working speed along a line"
    ]  # fmt: skip
    assert _row(text, "motion.align_tolerance_deg")[:4] == [
        "`motion.align_tolerance_deg` or `motion.align_tolerance_rad`", "number", "deg", "`4`"
    ]  # fmt: skip
    assert _row(text, "control_rate_hz")[1:4] == ["number", "Hz", "`20`"]
    assert _row(text, "safety.person_stop_radius_m")[1:4] == ["number", "m", "`5`"]
    assert _row(text, "sensors.mag.field_ut")[1:4] == ["number", "µT", "`44`"]
    assert _row(text, "sensors.mag.declination_deg")[3] == "`-1.5` (the mission's `declination_deg` when given)"
    assert _row(text, "grid.half_width_m")[3] == "`0.7` (half of `geometry.width_m`)"
    assert _row(text, "tractor.lag_s")[1:4] == ["number", "s", "`0.25`"]
    assert _row(text, "people[].speed_mps")[1:4] == ["number", "m/s", "`1`"]
    assert _row(text, "start.x")[1:4] == ["number", "m", "required"]
    assert _row(text, "magnetometer.hard_iron")[1:4] == ["[3 numbers]", "µT", "required"]
    assert _row(text, "planners.astar.weights")[1:4] == ["[3 numbers] or null", "", "`null`"]  # null: the set's
    assert _row(text, "planners.astar.weight_set")[1:4] == ["string or null", "", "`null`"]  # null: line
    assert _row(text, "devices.gnss_format")[1:4] == ["one of sbp, nmea", "", "`sbp`"]


@pytest.mark.parametrize(
    ("name", "unit"),
    [("cruise_speed_mps", "m/s"), ("max_accel_mps2", "m/s²"), ("lag_s", "s"), ("rate_hz", "Hz"),
     ("field_ut", "µT"), ("align_tolerance_rad", "rad"), ("max_yaw_rate_radps", "rad/s"), ("ramp_up_m", "m"),
     ("kp_radps_per_m", "rad/s per m"), ("heading_ki_per_s2", "1/s²"), ("align_gain", ""), ("rows", "")],
)  # fmt: skip
def test_the_unit_comes_from_the_name_suffix(name: str, unit: str) -> None:
    assert unit_of(name) == unit


def _top_names(section: Section) -> set[str]:
    return {name for k in section.keys for name in k.key.split(", ") if "." not in name and "[" not in name}


def test_every_key_the_parsers_accept_is_documented(docs: tuple[Any, ...], keys: list[KeyDoc]) -> None:
    profile, mission, scenario = docs
    assert _top_names(profile.sections[0]) == set(PROFILE_KEYS)
    assert _top_names(mission.sections[0]) | {"declination_rad"} == set(MISSION_KEYS)
    assert _top_names(scenario.sections[0]) | _top_names(scenario.sections[1]) | {"gnss"} >= set(S.TOP_KEYS)
    assert _top_names(scenario.sections[1]) | {"terrain", "tractor", "sensors"} == set(S.WORLD_KEYS)
    documented = {k.key for k in keys}
    assert {f"magnetometer.{k}" for k in (*MAG_KEYS, *MAG_EXTRAS)} <= documented
    shapes = {k for names in S._SHAPE_KEYS.values() for k in names if k != "yaw_rad"}
    assert {f"obstacles[].{k}" for k in shapes} <= documented
    # the estimators' setup keys are refused in estimators.NAME, so they are not listed there
    assert not any(k.key.startswith("estimators.") and "declination" in k.key for k in keys)


def _flat(data: Any, prefix: str = "") -> set[str]:
    """Every key path in a YAML value, `[]` for a list's mapping items."""
    out: set[str] = set()
    if isinstance(data, dict):
        for k, v in data.items():
            path = f"{prefix}.{k}" if prefix else str(k)
            out |= {path} | _flat(v, path)
    elif isinstance(data, list):
        for item in data:
            if isinstance(item, dict):
                out |= _flat(item, f"{prefix}[]")
    return out


def test_each_hand_parsed_section_example_uses_its_every_key_and_loads(docs: tuple[Any, ...]) -> None:
    sections = [s for d in docs for s in d.sections if s.example]
    assert len(sections) == 4  # magnetometer, mission, world, faults
    known = {n for k in all_keys(docs) for n in (k.key, k.alt) if n}
    merged: dict[str, Any] = {}
    shown: set[str] = set()
    for s in sections:
        data = yaml.safe_load(s.example)
        flat = _flat(data)
        unknown = {p for p in flat if p not in known and not any(n.startswith((p + ".", p + "[]")) for n in known)}
        assert unknown == set(), s.title  # the example uses only documented keys
        shown |= flat
        merged.update(data)
    for k in (k for s in sections for k in s.keys if ", " not in k.key):  # a row naming several keys is a pointer
        assert k.key in shown or k.alt in shown, f"{k.key} is documented but no example gives it"
    merged["name"] = "all_hand_keys"
    sc = parse_scenario(yaml.safe_dump(merged), "<examples>")
    assert [o.kind for o in sc.world.obstacles] == ["circle", "box", "polygon"]
    assert math.degrees(sc.world.obstacles[1].yaw_rad) == pytest.approx(10.0)
    assert sc.world.people[0].speed_mps == 1.2 and sc.world.people[0].loop is True
    assert [(f.sensor, f.t_s) for f in sc.world.faults.garbage] == [("obstacles", 50.0)]
    assert sc.world.faults.mag_disturbance[0].field_ut == (20.0, 0.0, 0.0)
    assert sc.profile.magnetometer is not None and sc.profile.magnetometer.hard_iron_ut == (12.0, -7.0, 4.0)
    assert sc.mission.declination_rad == pytest.approx(math.radians(-0.9))
    assert sc.mission.waypoints[1][1] == pytest.approx(30.0, abs=0.1)  # 0.00027 deg of latitude north


def _resolve(root: Any, attr: str) -> Any:
    obj = root
    for part in re.findall(r"[A-Za-z_]\w*(?:\(\))?|\[[^\]]+\]", attr):
        if part.startswith("["):
            index = part[1:-1]
            obj = obj[int(index)] if index.isdigit() else obj[index]
        elif part.endswith("()"):
            obj = getattr(obj, part[:-2])()
        else:
            obj = getattr(obj, part)
    return obj


PLUGINS = """\
controllers: {bang_bang: {}, cte_pid: {}, heading_pid: {}, nonlinear: {}, pure_pursuit: {}, stanley: {},
              vector_field: {}}
planners: {astar: {}, bug: {}, dstar_lite: {}, vector_field: {}}
estimators: {ekf: {}, gnss_compass: {}}
"""
MINIMAL = textwrap.dedent("""\
    name: minimal
    start: {x: 0, y: 0}
    waypoints: [[5, 0]]
    people: [{path: [[3, 3]]}]
    estop: [{t_s: 1, duration_s: 1}]
    """) + PLUGINS


def _check_defaults(loaded: Any, text: str, keys: list[KeyDoc], prefix: str = "") -> tuple[int, list[str]]:
    given = _flat(yaml.safe_load(text))
    checked, unresolved = 0, []
    for k in keys:
        if k.attr is None or not k.attr.startswith(prefix) or k.key in given or k.alt in given:
            continue
        try:
            got = _resolve(loaded, k.attr)
        except (IndexError, KeyError):
            unresolved.append(k.attr)
            continue
        assert got == k.value, f"{k.key}: documented default {k.default}, the loader gives {got!r}"
        checked += 1
    return checked, unresolved


def test_every_documented_default_is_what_the_loader_gives_a_minimal_scenario(keys: list[KeyDoc]) -> None:
    checked, unresolved = _check_defaults(parse_scenario(MINIMAL, "<minimal>"), MINIMAL, keys)
    assert unresolved == []
    dataclass_fields = [k for d in documents() for s in d.sections if not s.hand for k in s.keys]
    assert len(dataclass_fields) > 250 and checked > len(dataclass_fields)  # each of them, and hand-parsed ones


def test_the_documented_defaults_hold_for_square_yaml_where_it_gives_no_value(keys: list[KeyDoc]) -> None:
    path = ROOT / "scenarios" / "square.yaml"
    sc = load_scenario(path)
    checked, unresolved = _check_defaults(sc, path.read_text(), keys)
    assert checked > 150 and len(unresolved) > 50
    assert all("[" in a for a in unresolved)  # list items and plugin sections square.yaml does not have
    assert sc.profile.motion.cruise_speed_mps == 0.8
    assert sc.profile.mission.goal_tolerance_m == 0.08
    assert sc.world.duration_limit_s == 300.0  # given in the file, not the documented 600
    assert sc.profile.controller == "nonlinear"


def test_a_machine_profile_alone_has_the_documented_defaults(keys: list[KeyDoc]) -> None:
    text = "name: m\n" + PLUGINS
    checked, unresolved = _check_defaults(SimpleNamespace(profile=parse_profile(text)), text, keys, "profile.")
    assert unresolved == []
    assert checked == sum(1 for k in keys if k.attr and k.attr.startswith("profile.")) > 200


def test_the_derived_defaults_the_reference_names() -> None:
    sc = parse_scenario(MINIMAL, "<minimal>")
    # a scenario that gives no declination takes the simulated field's (sensors.mag.declination_deg -1.5)
    assert sc.mission.declination_rad == pytest.approx(math.radians(-1.5))
    assert parse_mission("waypoints: [[5, 0]]").declination_rad is None  # on the machine: not set, the compass uses 0
    wide = parse_profile("name: w\ngeometry: {width_m: 2.0, track_gauge_m: 1.6}")
    assert wide.grid_config().half_width_m == 1.0  # half of geometry.width_m
    assert wide.drive.track_gauge_m == 1.6  # geometry.track_gauge_m
    sc = parse_scenario(MINIMAL + "geometry: {width_m: 1.8}\nmounts: {antenna_fwd_m: 0.3}\n", "<derived>")
    assert sc.world.tractor.width_m == 1.8 and sc.world.sensors.antenna_fwd_m == 0.3


def test_gen_keys_check_flags_a_stale_file(tmp_path: Path) -> None:
    import importlib.util

    spec = importlib.util.spec_from_file_location("gen_keys", ROOT / "scripts" / "gen_keys.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = tmp_path / "keys.md"
    out.write_text("old\n")
    assert mod.main(["--check", "--out", str(out)]) == 1
    assert mod.main(["--out", str(out)]) == 0
    assert mod.main(["--check", "--out", str(out)]) == 0
    assert out.read_text() == KEYS_MD.read_text()
