"""The machine profile document: every section, the round trip, the key-path errors and the files it refers to."""

from __future__ import annotations

import dataclasses
import math
import re
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml

from forestnav.cli import main
from forestnav.config.profile import (
    CONTROL_RATE_RANGE_HZ,
    PROFILE_KEYS,
    MachineProfile,
    load_profile,
    parse_profile,
    profile_from_mapping,
    profile_to_dict,
)
from forestnav.core.errors import ScenarioError
from forestnav.sensing.calibration import MagCalibration, calibrate, load_mag_calibration
from forestnav.sim.magcal import calibration_samples, write_samples_csv
from forestnav.sim.sensors import MagConfig

ROOT = Path(__file__).resolve().parents[2]

FULL = """
name: lv600_box2
description: the second sensor box, on the LV 600 Pro
geometry: {length_m: 2.2, width_m: 1.5, tool_width_m: 1.3, track_gauge_m: 1.2}
mounts:
  antenna_fwd_m: -0.5
  antenna_left_m: 0.7
  gnss_heading_offset_deg: 90
  lidar: {fwd_m: 1.0, up_m: 1.2}
  camera: {fwd_m: 0.8, yaw_deg: 5}
  imu_axes: frd
drive: {linear_min_level: 66, linear_max_level: 100, angular_min_level: 82, angular_max_level: 100, mapping: v2}
magnetometer:
  hard_iron: [11.8, -7.0, 14.0]
  soft_iron: [[0.83, -0.02, 0.01], [-0.02, 0.93, -0.01], [0.01, -0.01, 0.83]]
  field_norm_ut: 44.0
motion: {cruise_speed_mps: 0.7, align_tolerance_deg: 3}
mission: {goal_tolerance_m: 0.1}
safety: {person_stop_radius_m: 6.0, float_stop_after_s: 10}
control_rate_hz: 10
controller: stanley
planner: astar
estimator: gnss_compass
controllers: {stanley: {gain_k_per_s: 4.0}}
planners: {astar: {weights: [1, 0, 0]}, bug: {safe_distance_m: 1.2}}
estimators: {ekf: {sigma_mag_yaw_deg: 10}, gnss_compass: {heading_gain_per_s: 0.3}}
grid: {resolution_m: 0.2, safety_margin_m: 0.6}
devices: {gnss: "tcp://10.0.0.2:55555", gnss_format: nmea, imu: "tcp://10.0.0.2:55556", port: /dev/ttyACM0}
link: {link_timeout_s: 0.4}
startup: {wait_timeout_s: 30, required_fix: rtk_float}
perception:
  lidar: {max_range_m: 25, tracking: {confirm_hits: 3, confirm_window: 4}}
  camera: {width_px: 640, height_px: 480, fx_px: 380.5}
  people: {detector: hog, max_range_m: 8}
"""


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(text))
    return path


def fitted_calibration(seed: int) -> MagCalibration:
    """What calibrate-mag fits from the simulated box's dance: with its quality figures and extras."""
    m, a = calibration_samples(MagConfig(), 0.0, np.random.default_rng(seed))
    return calibrate(m, field_norm_ut=44.0, accel=a, source="test")


def test_the_full_profile_names_every_section() -> None:
    assert set(yaml.safe_load(FULL)) == set(PROFILE_KEYS)


def test_a_profile_file_with_every_section_loads_each_one(tmp_path: Path) -> None:
    p = load_profile(write(tmp_path / "machine.yaml", FULL))
    assert (p.name, p.source) == ("lv600_box2", str(tmp_path / "machine.yaml"))
    assert p.description == "the second sensor box, on the LV 600 Pro"
    assert (p.geometry.length_m, p.geometry.width_m, p.geometry.tool_width_m, p.geometry.track_gauge_m) == (
        2.2, 1.5, 1.3, 1.2,
    )  # fmt: skip
    assert (p.mounts.antenna_fwd_m, p.mounts.antenna_left_m, p.mounts.imu_axes) == (-0.5, 0.7, "frd")
    assert p.mounts.gnss_heading_offset_rad == pytest.approx(math.pi / 2)
    assert (p.mounts.lidar.fwd_m, p.mounts.lidar.up_m) == (1.0, 1.2)
    assert p.mounts.camera.fwd_m == 0.8 and p.mounts.camera.yaw_rad == pytest.approx(math.radians(5))
    assert (p.drive.linear_min_level, p.drive.angular_min_level, p.drive.mapping) == (66, 82, "v2")
    assert p.drive.track_gauge_m == 1.2  # the levels alone keep the geometry's gauge
    assert p.magnetometer is not None
    assert p.magnetometer.hard_iron_ut == (11.8, -7.0, 14.0)
    assert p.magnetometer.soft_iron[1] == (-0.02, 0.93, -0.01)
    assert p.magnetometer.field_norm_ut == 44.0
    assert p.motion.cruise_speed_mps == 0.7
    assert p.motion.align_tolerance_rad == pytest.approx(math.radians(3))
    assert p.mission.goal_tolerance_m == 0.1
    assert (p.safety.person_stop_radius_m, p.safety.float_stop_after_s) == (6.0, 10.0)
    assert p.control_rate_hz == 10.0
    assert p.perception.lidar.max_range_m == 25 and p.perception.lidar.tracking.confirm_hits == 3
    assert (p.perception.camera.width_px, p.perception.camera.f_u_px) == (640, 380.5)
    assert (p.perception.people.detector, p.perception.people.max_range_m) == ("hog", 8)
    assert (p.controller, p.planner, p.estimator) == ("stanley", "astar", "gnss_compass")
    assert p.controllers["stanley"].gain_k_per_s == 4.0
    assert p.planners["astar"].weights == (1.0, 0.0, 0.0)
    assert p.planners["bug"].safe_distance_m == 1.2
    assert p.estimators["ekf"].sigma_mag_yaw_rad == pytest.approx(math.radians(10))
    assert p.estimators["gnss_compass"].heading_gain_per_s == 0.3
    assert p.grid is not None and (p.grid.resolution_m, p.grid.safety_margin_m) == (0.2, 0.6)
    assert (p.devices.gnss, p.devices.gnss_format, p.devices.imu, p.devices.port) == (
        "tcp://10.0.0.2:55555", "nmea", "tcp://10.0.0.2:55556", "/dev/ttyACM0",
    )  # fmt: skip
    assert p.link.link_timeout_s == 0.4
    assert (p.startup.wait_timeout_s, p.startup.required_fix) == (30.0, "rtk_float")


def test_parse_profile_reads_the_text_as_load_profile_reads_the_file(tmp_path: Path) -> None:
    from_file = load_profile(write(tmp_path / "machine.yaml", FULL))
    assert parse_profile(FULL, "box.yaml") == dataclasses.replace(from_file, source="box.yaml")


def test_a_profile_with_only_a_name_has_the_documented_defaults() -> None:
    p = parse_profile("name: bare\n")
    assert p == MachineProfile(name="bare", source="<machine>")
    assert (p.control_rate_hz, p.controller, p.planner, p.estimator) == (20.0, "nonlinear", "straight", "ekf")
    assert p.magnetometer is None and p.grid is None
    assert p.grid_config().half_width_m == 0.7  # half the 1.4 m default width


def round_trip(p: MachineProfile) -> MachineProfile:
    text = yaml.safe_dump(profile_to_dict(p), sort_keys=False)  # what a file written from it holds
    return profile_from_mapping(yaml.safe_load(text), p.source)


def test_a_full_profile_with_a_fitted_calibration_survives_the_round_trip() -> None:
    cal = fitted_calibration(3)
    assert set(cal.extras) == {"condition_number", "hard_iron_sigma_ut", "dip_deg"}
    p = dataclasses.replace(parse_profile(FULL), magnetometer=cal)
    back = round_trip(p)
    assert back == p
    assert back.magnetometer == cal  # quality figures and extras included
    assert back.planners["astar"].weights == (1.0, 0.0, 0.0)
    assert back.estimators["ekf"].sigma_mag_yaw_rad == pytest.approx(math.radians(10))


def test_the_default_profile_survives_the_round_trip() -> None:
    p = MachineProfile(source="<rt>")
    assert round_trip(p) == p


def test_a_written_profile_holds_no_estimator_key_the_assembly_sets() -> None:
    """declination and the dual-antenna mounting come from the mission and the mounts: writing them would
    make a file its own loader refuses."""
    d = profile_to_dict(parse_profile(FULL))
    for section in d["estimators"].values():
        assert not {"declination_deg", "gnss_heading_offset_rad"} & set(section)


@pytest.mark.parametrize(
    ("text", "path", "suggestion"),
    [
        ("geometry: {track_gague_m: 1.3}", "geometry.track_gague_m", "track_gauge_m"),
        ("mounts: {antena_fwd_m: -0.6}", "mounts.antena_fwd_m", "antenna_fwd_m"),
        ("mounts: {lidar: {fwd: 0.9}}", "mounts.lidar.fwd", "fwd_m"),
        ("drive: {linear_min_levle: 66}", "drive.linear_min_levle", "linear_min_level"),
        (
            "magnetometer: {hard_iron: [0, 0, 0], soft_iron: [[1, 0, 0], [0, 1, 0], [0, 0, 1]], field_norm: 44}",
            "magnetometer.field_norm",
            "field_norm_ut",
        ),
        ("motion: {cruise_speed: 0.8}", "motion.cruise_speed", "cruise_speed_mps"),
        ("mission: {goal_tolerance: 0.1}", "mission.goal_tolerance", "goal_tolerance_m"),
        ("safety: {person_stop_radius: 6}", "safety.person_stop_radius", "person_stop_radius_m"),
        ("controllers: {stanly: {}}", "controllers.stanly", "stanley"),
        ("controllers: {stanley: {gain_k: 4}}", "controllers.stanley.gain_k", "gain_k_per_s"),
        ("planners: {astr: {}}", "planners.astr", "astar"),
        ("planners: {astar: {weight: [1, 0, 0]}}", "planners.astar.weight", "weights"),
        ("planners: {dstar_lite: {smoothing_tolerance: 1}}", "planners.dstar_lite.smoothing_tolerance",
         "smoothing_tolerance_cells"),
        ("planners: {bug: {contour_offset: 0.7}}", "planners.bug.contour_offset", "contour_offset_m"),
        ("planners: {vector_field: {k_per: 0.6}}", "planners.vector_field.k_per", "k_per_m"),
        ("estimators: {ekf: {sigma_mag_yaw: 10}}", "estimators.ekf.sigma_mag_yaw", "sigma_mag_yaw_rad"),
        ("estimators: {gnss_compas: {}}", "estimators.gnss_compas", "gnss_compass"),
        ("grid: {resolutoin_m: 0.2}", "grid.resolutoin_m", "resolution_m"),
        ("devices: {gnns: tcp://h:1}", "devices.gnns", "gnss"),
        ("link: {link_timeout: 0.3}", "link.link_timeout", "link_timeout_s"),
        ("startup: {required_fx: single}", "startup.required_fx", "required_fix"),
        ("controlrate_hz: 20", "controlrate_hz", "control_rate_hz"),
    ],
)
def test_a_misspelt_key_in_a_section_names_its_path_and_the_closest_key(text: str, path: str, suggestion: str) -> None:
    with pytest.raises(ScenarioError) as exc:
        parse_profile(f"name: m\n{text}\n", "box.yaml")
    assert (exc.value.source, exc.value.key_path) == ("box.yaml", path)
    assert f"did you mean {suggestion!r}" in exc.value.problem


def test_a_misspelt_plugin_name_lists_the_known_ones_and_suggests_one() -> None:
    with pytest.raises(ScenarioError) as exc:
        parse_profile("name: m\ncontroller: stanly\n", "box.yaml")
    assert exc.value.key_path == "controller"
    assert "known: bang_bang, cte_pid" in exc.value.problem and "did you mean 'stanley'" in exc.value.problem


def test_a_plugin_without_parameters_refuses_some() -> None:
    with pytest.raises(ScenarioError) as exc:
        parse_profile("name: m\nplanners: {straight: {lookahead_m: 2}}\n")
    assert (exc.value.key_path, exc.value.problem) == ("planners.straight", "straight takes no parameters")


def test_the_documented_control_rate_range_is_1_to_200_hz() -> None:
    assert CONTROL_RATE_RANGE_HZ == (1.0, 200.0)
    assert parse_profile("name: m\ncontrol_rate_hz: 1\n").control_rate_hz == 1.0
    assert parse_profile("name: m\ncontrol_rate_hz: 200\n").control_rate_hz == 200.0
    assert parse_profile("name: m\ncontrol_rate_hz: 30\n").control_rate_hz == 30.0  # the machine needs no divisor


@pytest.mark.parametrize("rate", ["0.5", "0", "-20", "200.5", "1000"])
def test_a_control_rate_outside_the_range_is_refused_naming_it(rate: str) -> None:
    with pytest.raises(ScenarioError) as exc:
        parse_profile(f"name: m\ncontrol_rate_hz: {rate}\n")
    assert exc.value.key_path == "control_rate_hz"
    assert "within [1, 200] Hz" in exc.value.problem


# ---------------------------------------------------------------------------- the magnetometer file


def write_calibration(tmp_path: Path, out: Path, seed: int = 0) -> Path:
    """The samples of the simulated box, then `forestnav calibrate-mag --out`: the file a profile names."""
    m, a = calibration_samples(MagConfig(), 0.0, np.random.default_rng(seed))
    csv = tmp_path / f"samples{seed}.csv"
    write_samples_csv(csv, m, a, 20.0)
    out.parent.mkdir(parents=True, exist_ok=True)
    assert main(["calibrate-mag", str(csv), "--field-ut", "44", "--out", str(out)]) == 0
    return out


def test_magnetometer_path_is_relative_to_the_profiles_folder_and_reads_what_calibrate_mag_writes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    written = write_calibration(tmp_path, tmp_path / "box" / "cal" / "mag.yaml")
    capsys.readouterr()
    profile = write(tmp_path / "box" / "machine.yaml", "name: m\nmagnetometer: cal/mag.yaml\n")
    monkeypatch.chdir(tmp_path)  # not the profile's folder: the path must not depend on the working directory
    p = load_profile("box/machine.yaml")
    assert p.magnetometer == load_mag_calibration(written)
    doc = yaml.safe_load(written.read_text())["magnetometer"]
    assert p.magnetometer.hard_iron_ut == tuple(doc["hard_iron"])
    assert p.magnetometer.soft_iron == tuple(tuple(r) for r in doc["soft_iron"])
    assert p.magnetometer.field_norm_ut == 44.0 and p.magnetometer.n_points == 800
    assert profile.exists()


def test_a_missing_magnetometer_file_is_named_with_the_key(tmp_path: Path) -> None:
    profile = write(tmp_path / "machine.yaml", "name: m\nmagnetometer: cal/nope.yaml\n")
    with pytest.raises(ScenarioError) as exc:
        load_profile(profile)
    assert (exc.value.source, exc.value.key_path) == (str(profile), "magnetometer")
    assert str(tmp_path / "cal" / "nope.yaml") in exc.value.problem and "not found" in exc.value.problem


@pytest.mark.parametrize(
    ("content", "problem"),
    [
        ("magnetometer: {hard_iron: [1, 2, 3]}\n", "soft_iron"),
        ("magnetometer: [unclosed\n", "not YAML"),
        ("drive: {linear_min_level: 66}\n", "expected a 'magnetometer' mapping"),
        ("magnetometer: {hard_iron: [1, 2], soft_iron: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}\n", "3 values"),
    ],
)
def test_a_broken_magnetometer_file_is_named(tmp_path: Path, content: str, problem: str) -> None:
    write(tmp_path / "mag.yaml", content)
    profile = write(tmp_path / "machine.yaml", "name: m\nmagnetometer: mag.yaml\n")
    with pytest.raises(ScenarioError) as exc:
        load_profile(profile)
    assert exc.value.key_path == "magnetometer"
    assert str(tmp_path / "mag.yaml") in exc.value.problem and problem in exc.value.problem


def test_an_inline_magnetometer_needs_both_matrices() -> None:
    with pytest.raises(ScenarioError) as exc:
        parse_profile("name: m\nmagnetometer: {hard_iron: [1, 2, 3]}\n")
    assert exc.value.key_path == "magnetometer.soft_iron"


# ---------------------------------------------------------------------------- the drive section


LEVELS = "drive: {linear_min_level: 66, linear_max_level: 100, angular_min_level: 83, angular_max_level: 100}\n"


def test_a_drive_section_with_only_levels_keeps_the_machines_track_gauge() -> None:
    p = parse_profile("name: m\ngeometry: {track_gauge_m: 1.3}\n" + LEVELS)
    assert (p.drive.linear_min_level, p.drive.angular_min_level) == (66, 83)
    assert p.drive.track_gauge_m == 1.3


def test_an_explicit_drive_track_gauge_wins_over_the_geometry() -> None:
    p = parse_profile("name: m\ngeometry: {track_gauge_m: 1.3}\ndrive: {linear_min_level: 66, track_gauge_m: 1.25}\n")
    assert p.drive.track_gauge_m == 1.25
    assert p.geometry.track_gauge_m == 1.3


def test_without_a_drive_section_the_inverse_kinematics_use_the_geometrys_gauge() -> None:
    assert parse_profile("name: m\ngeometry: {track_gauge_m: 1.3}\n").drive.track_gauge_m == 1.3


def test_drive_path_reads_what_calibrate_drive_out_writes_and_keeps_the_gauge(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "cal" / "drive.yaml"
    out.parent.mkdir()
    assert main(["calibrate-drive", str(ROOT / "scenarios" / "square.yaml"), "--out", str(out)]) == 0
    capsys.readouterr()
    assert set(yaml.safe_load(out.read_text())["drive"]) == {
        "linear_min_level", "linear_max_level", "angular_min_level", "angular_max_level",
    }  # fmt: skip
    text = "name: m\ngeometry: {track_gauge_m: 1.3}\ndrive: cal/drive.yaml\n"
    p = load_profile(write(tmp_path / "machine.yaml", text))
    # the simulated drive train's dead bands are 66 (alike) and 82 (counter-rotating), saturation 100
    assert (p.drive.linear_min_level, p.drive.linear_max_level) == (66, 100)
    assert (p.drive.angular_min_level, p.drive.angular_max_level) == (83, 100)
    assert p.drive.track_gauge_m == 1.3


def test_a_missing_drive_file_is_named_with_the_key(tmp_path: Path) -> None:
    profile = write(tmp_path / "machine.yaml", "name: m\ndrive: drive.yaml\n")
    with pytest.raises(ScenarioError) as exc:
        load_profile(profile)
    assert (exc.value.source, exc.value.key_path) == (str(profile), "drive")
    assert str(tmp_path / "drive.yaml") in exc.value.problem and "not found" in exc.value.problem


def test_a_drive_file_without_its_drive_mapping_is_refused_against_that_file(tmp_path: Path) -> None:
    write(tmp_path / "drive.yaml", "linear_min_level: 66\n")
    with pytest.raises(ScenarioError) as exc:
        load_profile(write(tmp_path / "machine.yaml", "name: m\ndrive: drive.yaml\n"))
    assert (exc.value.source, exc.value.key_path) == (str(tmp_path / "drive.yaml"), "drive")
    assert "calibrate-drive --out writes {drive: {...}}" in exc.value.problem


def test_a_misspelt_key_in_a_drive_file_is_reported_against_that_file(tmp_path: Path) -> None:
    write(tmp_path / "drive.yaml", "drive: {linear_min_levle: 66}\n")
    with pytest.raises(ScenarioError) as exc:
        load_profile(write(tmp_path / "machine.yaml", "name: m\ndrive: drive.yaml\n"))
    assert (exc.value.source, exc.value.key_path) == (str(tmp_path / "drive.yaml"), "drive.linear_min_levle")


# ---------------------------------------------------------------------------- keys the assembly sets


@pytest.mark.parametrize("estimator", ["ekf", "gnss_compass"])
def test_an_estimators_declination_is_refused_pointing_to_the_missions(estimator: str) -> None:
    with pytest.raises(ScenarioError) as exc:
        parse_profile(f"name: m\nestimators: {{{estimator}: {{declination_deg: -1.5}}}}\n", "box.yaml")
    assert exc.value.key_path == f"estimators.{estimator}.declination_deg"
    assert "the mission's declination_deg" in exc.value.problem


def test_an_estimators_antenna_baseline_offset_is_refused_pointing_to_the_mounts() -> None:
    with pytest.raises(ScenarioError) as exc:
        parse_profile("name: m\nestimators: {ekf: {gnss_heading_offset_deg: 90}}\n")
    assert exc.value.key_path == "estimators.ekf.gnss_heading_offset_deg"
    assert "mounts.gnss_heading_offset_deg" in exc.value.problem


@pytest.mark.parametrize(("key", "where"), [("mount", "mounts.lidar"), ("machine_length_m", "geometry.length_m")])
def test_the_lidar_mount_and_footprint_are_refused_in_its_section(tmp_path: Path, key: str, where: str) -> None:
    text = f"name: m\nperception: {{lidar: {{{key}: 1.0}}}}\n"
    with pytest.raises(ScenarioError, match=rf"perception\.lidar\.{key}: set it as {re.escape(where)}"):
        load_profile(write(tmp_path / "machine.yaml", text))


def test_a_profile_with_perception_settings_round_trips() -> None:
    p = profile_from_mapping(yaml.safe_load(FULL), "full.yaml")
    again = profile_from_mapping(profile_to_dict(p), "again.yaml")
    assert again.perception == p.perception
