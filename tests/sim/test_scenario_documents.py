"""A scenario as three documents: `machine: FILE` + `mission: FILE` + the world drive the same run as one file."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest
import yaml

from forestnav.config.mission import mission_to_dict
from forestnav.config.profile import profile_to_dict
from forestnav.core.errors import ScenarioError
from forestnav.sim.runner import simulate
from forestnav.sim.scenario import WORLD_KEYS, load_scenario, parse_scenario

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(text))
    return path


def split(name: str, tmp_path: Path) -> Path:
    """The scenario written as a profile file, a mission file and a scenario holding only the world."""
    src = SCENARIOS / f"{name}.yaml"
    sc = load_scenario(src)
    write(tmp_path / "machines" / "box.yaml", yaml.safe_dump(profile_to_dict(sc.profile), sort_keys=False))
    write(tmp_path / "missions" / "job.yaml", yaml.safe_dump(mission_to_dict(sc.mission), sort_keys=False))
    raw = yaml.safe_load(src.read_text())
    world = {k: v for k, v in raw.items() if k in WORLD_KEYS}
    doc = {"name": sc.name, "machine": "machines/box.yaml", "mission": "missions/job.yaml", **world}
    return write(tmp_path / f"{name}_split.yaml", yaml.safe_dump(doc, sort_keys=False))


@pytest.mark.parametrize("name", ["square", "complex"])
def test_a_scenario_split_into_machine_mission_and_world_drives_the_same_run(name: str, tmp_path: Path) -> None:
    one_file = load_scenario(SCENARIOS / f"{name}.yaml")
    three = load_scenario(split(name, tmp_path))
    assert three.profile.source == str(tmp_path / f"{name}_split.yaml")
    a = simulate(one_file, seed=2).summary
    b = simulate(three, seed=2).summary
    a.pop("wall_time_s")
    b.pop("wall_time_s")
    assert b == a
    assert a["completed"] is True and a["goals_reached"] == len(one_file.waypoints)


def test_the_split_documents_hold_the_same_machine_mission_and_world(tmp_path: Path) -> None:
    one_file = load_scenario(SCENARIOS / "complex.yaml")
    three = load_scenario(split("complex", tmp_path))
    assert three.world == one_file.world
    assert three.mission.waypoints == one_file.mission.waypoints
    assert three.mission.declination_rad == one_file.mission.declination_rad
    assert three.profile.planner == "astar" and three.profile.drive == one_file.profile.drive


MACHINE = """
name: box
controller: stanley
safety: {person_stop_radius_m: 6.0, person_slow_radius_m: 12.0}
geometry: {track_gauge_m: 1.3}
drive: {linear_min_level: 66, angular_min_level: 83}
"""
MISSION = """
name: job
datum: {lat: 40.2033, lon: -8.4103}
waypoints: [[8, 0], [8, 8]]
"""
WORLD = "name: s\nstart: {x: 0, y: 0, yaw_deg: 0}\n"


def test_inline_profile_keys_override_the_machine_files_sections_key_by_key(tmp_path: Path) -> None:
    write(tmp_path / "box.yaml", MACHINE)
    sc = load_scenario(write(tmp_path / "s.yaml", WORLD + textwrap.dedent("""
        machine: box.yaml
        waypoints: [[8, 0]]
        controller: pure_pursuit
        safety: {person_stop_radius_m: 7.0}
        drive: {angular_min_level: 90}
    """)))
    p = sc.profile
    assert p.name == "box"
    assert p.controller == "pure_pursuit"
    assert (p.safety.person_stop_radius_m, p.safety.person_slow_radius_m) == (7.0, 12.0)  # 12 from the file
    assert (p.drive.linear_min_level, p.drive.angular_min_level, p.drive.track_gauge_m) == (66, 90, 1.3)
    assert sc.world.tractor.track_gauge_m == 1.3  # the simulated machine is the one the profile describes


def test_inline_drive_keys_override_a_drive_file_the_machine_file_names(tmp_path: Path) -> None:
    write(tmp_path / "cal" / "drive.yaml", "drive: {linear_min_level: 60, angular_min_level: 80}\n")
    write(tmp_path / "machines" / "box.yaml", "name: box\ndrive: ../cal/drive.yaml\n")
    sc = load_scenario(write(tmp_path / "s.yaml", WORLD + textwrap.dedent("""
        machine: machines/box.yaml
        waypoints: [[8, 0]]
        drive: {angular_min_level: 90}
    """)))
    assert (sc.profile.drive.linear_min_level, sc.profile.drive.angular_min_level) == (60, 90)


def test_a_machine_files_drive_path_is_relative_to_the_machine_file(tmp_path: Path) -> None:
    write(tmp_path / "machines" / "cal" / "drive.yaml", "drive: {linear_min_level: 61}\n")
    write(tmp_path / "machines" / "box.yaml", "name: box\ndrive: cal/drive.yaml\n")
    sc = load_scenario(write(tmp_path / "s.yaml", WORLD + "machine: machines/box.yaml\nwaypoints: [[8, 0]]\n"))
    assert sc.profile.drive.linear_min_level == 61


def test_the_mission_file_gives_the_waypoints_and_the_frame(tmp_path: Path) -> None:
    write(tmp_path / "job.yaml", MISSION)
    sc = load_scenario(write(tmp_path / "s.yaml", WORLD + "mission: job.yaml\n"))
    assert (sc.mission.name, sc.waypoints, sc.mission.datum) == ("job", ((8.0, 0.0), (8.0, 8.0)), (40.2033, -8.4103))
    assert sc.name == "s"


INLINE_MISSION_KEYS = ["waypoints: [[1, 0]]", "datum: {lat: 40, lon: -8}", "geofence: [[0, 0], [1, 0], [1, 1]]",
                       "declination_deg: 2"]


@pytest.mark.parametrize("key", INLINE_MISSION_KEYS)
def test_mission_keys_inline_together_with_a_mission_file_are_refused(tmp_path: Path, key: str) -> None:
    write(tmp_path / "job.yaml", MISSION)
    path = write(tmp_path / "s.yaml", WORLD + f"mission: job.yaml\n{key}\n")
    with pytest.raises(ScenarioError) as exc:
        load_scenario(path)
    assert (exc.value.source, exc.value.key_path) == (str(path), key.split(":")[0])
    assert "the mission is in the file named by 'mission'" in exc.value.problem


def test_an_inline_mission_mapping_is_the_profiles_goal_tolerance_not_a_file() -> None:
    sc = parse_scenario(WORLD + "waypoints: [[8, 0]]\nmission: {goal_tolerance_m: 0.2}\n")
    assert sc.profile.mission.goal_tolerance_m == 0.2


def test_an_error_inside_the_machine_file_is_reported_against_the_machine_file(tmp_path: Path) -> None:
    box = write(tmp_path / "machines" / "box.yaml", "name: box\nsafety: {person_stop_radius: 6.0}\n")
    with pytest.raises(ScenarioError) as exc:
        load_scenario(write(tmp_path / "s.yaml", WORLD + "machine: machines/box.yaml\nwaypoints: [[8, 0]]\n"))
    assert (exc.value.source, exc.value.key_path) == (str(box), "safety.person_stop_radius")
    assert "did you mean 'person_stop_radius_m'" in exc.value.problem


def test_an_error_inside_the_mission_file_is_reported_against_the_mission_file(tmp_path: Path) -> None:
    job = write(tmp_path / "job.yaml", "waypoints: [[50, 0]]\ngeofence: [[-5, -5], [40, -5], [40, 40]]\n")
    with pytest.raises(ScenarioError) as exc:
        load_scenario(write(tmp_path / "s.yaml", WORLD + "mission: job.yaml\n"))
    assert (exc.value.source, exc.value.key_path) == (str(job), "waypoints[0]")


@pytest.mark.parametrize("key", ["machine", "mission"])
def test_a_missing_machine_or_mission_file_is_named_with_the_scenarios_key(tmp_path: Path, key: str) -> None:
    rest = "waypoints: [[8, 0]]\n" if key == "machine" else ""
    path = write(tmp_path / "s.yaml", WORLD + f"{key}: nope.yaml\n" + rest)
    with pytest.raises(ScenarioError) as exc:
        load_scenario(path)
    assert (exc.value.source, exc.value.key_path) == (str(path), key)
    assert str(tmp_path / "nope.yaml") in exc.value.problem and "not found" in exc.value.problem


def test_an_inline_typo_next_to_a_machine_file_is_reported_against_the_scenario(tmp_path: Path) -> None:
    write(tmp_path / "box.yaml", MACHINE)
    text = WORLD + "machine: box.yaml\nwaypoints: [[8, 0]]\nsafety: {person_stop_radus_m: 7}\n"
    path = write(tmp_path / "s.yaml", text)
    with pytest.raises(ScenarioError) as exc:
        load_scenario(path)
    assert (exc.value.source, exc.value.key_path) == (str(path), "safety.person_stop_radus_m")


# ---------------------------------------------------------------------------- the control rate in the simulator


@pytest.mark.parametrize("rate", [30, 200, 150])
def test_the_simulator_refuses_a_rate_the_profile_accepts_that_does_not_divide_its_physics_step(rate: int) -> None:
    with pytest.raises(ScenarioError) as exc:
        parse_scenario(WORLD + f"waypoints: [[8, 0]]\ncontrol_rate_hz: {rate}\n")
    assert exc.value.key_path == "control_rate_hz"
    assert "must divide it (1, 2, 4, 5, 10, 20, 25, 50 or 100 Hz)" in exc.value.problem


@pytest.mark.parametrize("rate", [1, 25, 100])
def test_a_divisor_of_100_hz_is_a_simulated_control_rate(rate: int) -> None:
    assert parse_scenario(WORLD + f"waypoints: [[8, 0]]\ncontrol_rate_hz: {rate}\n").profile.control_rate_hz == rate


def test_a_rate_outside_the_profiles_range_is_refused_with_the_range_first() -> None:
    with pytest.raises(ScenarioError) as exc:
        parse_scenario(WORLD + "waypoints: [[8, 0]]\ncontrol_rate_hz: 400\n")
    assert "within [1, 200] Hz" in exc.value.problem


# ---------------------------------------------------------------------------- the scenarios of the repository


ALL = sorted(SCENARIOS.rglob("*.yaml"))


def test_the_repository_has_its_scenarios() -> None:
    assert len(ALL) >= 25


@pytest.mark.parametrize("path", ALL, ids=[str(p.relative_to(SCENARIOS)) for p in ALL])
def test_every_scenario_of_the_repository_still_loads(path: Path) -> None:
    sc = load_scenario(path)
    assert sc.waypoints and sc.name
