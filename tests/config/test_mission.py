"""The mission document: the datum and its local frame, lat/lon waypoints, the geofence, the declination."""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import pytest
import yaml

from forestnav.config.mission import DEFAULT_DATUM, load_mission, mission_from_mapping, mission_to_dict, parse_mission
from forestnav.core.errors import ScenarioError
from forestnav.geo.frames import LocalFrame

DATUM = (40.2033, -8.4103)
FRAME = LocalFrame(*DATUM)


def test_a_mission_with_a_datum_takes_lat_lon_and_local_waypoints_in_one_frame() -> None:
    lat, lon = FRAME.to_wgs84(30.0, 20.0)
    m = parse_mission(textwrap.dedent(f"""
        name: north_stand
        datum: {{lat: {DATUM[0]}, lon: {DATUM[1]}}}
        waypoints:
          - {{lat: {DATUM[0]}, lon: {DATUM[1]}}}
          - {{lat: {lat!r}, lon: {lon!r}}}
          - [5, -3]
          - {{lat: {DATUM[0] + 0.0009}, lon: {DATUM[1]}}}
    """))
    assert (m.name, m.datum, m.has_datum) == ("north_stand", DATUM, True)
    (x0, y0), (x1, y1), (x2, y2), (x3, y3) = m.waypoints
    assert math.hypot(x0, y0) < 1e-6  # the datum is the origin
    assert (x1, y1) == pytest.approx((30.0, 20.0), abs=1e-3)
    assert (x2, y2) == (5.0, -3.0)
    # 0.0009 deg of latitude is 99.93 m of meridian at 40 deg N; the UTM grid (zone 29, 0.6 deg off its
    # central meridian) shrinks it by 0.99963 to 99.89 m, and grid north is turned by the convergence
    assert math.hypot(x3, y3) == pytest.approx(99.89, abs=0.02)
    assert math.degrees(math.atan2(-x3, y3)) == pytest.approx(math.degrees(FRAME.convergence_rad), abs=0.01)


def test_a_lat_lon_waypoint_without_a_datum_is_refused_naming_it() -> None:
    with pytest.raises(ScenarioError) as exc:
        parse_mission("name: m\nwaypoints: [[1, 2], {lat: 40.2, lon: -8.4}]\n", "job.yaml")
    assert (exc.value.source, exc.value.key_path) == ("job.yaml", "waypoints[1]")
    assert "needs a 'datum'" in exc.value.problem


def test_without_a_datum_the_default_one_is_used_and_marked_as_such() -> None:
    m = parse_mission("name: m\nwaypoints: [[1, 2]]\n")
    assert (m.datum, m.has_datum, m.declination_rad, m.geofence) == (DEFAULT_DATUM, False, None, None)


FENCE = "geofence: [[-5, -5], [40, -5], [40, 40], [-5, 40]]\n"


def test_waypoints_inside_the_geofence_are_accepted() -> None:
    m = parse_mission("name: m\nwaypoints: [[30, 0], [30, 30], [0, 30]]\n" + FENCE)
    assert m.geofence == ((-5.0, -5.0), (40.0, -5.0), (40.0, 40.0), (-5.0, 40.0))


def test_a_waypoint_outside_the_geofence_is_refused_naming_its_index() -> None:
    with pytest.raises(ScenarioError) as exc:
        parse_mission("name: m\nwaypoints: [[30, 0], [30, 30], [41, 30], [0, 30]]\n" + FENCE, "job.yaml")
    assert (exc.value.source, exc.value.key_path) == ("job.yaml", "waypoints[2]")
    assert "(41.00, 30.00) m lies outside the geofence" in exc.value.problem


def test_a_lat_lon_waypoint_outside_the_geofence_is_refused_too() -> None:
    lat, lon = FRAME.to_wgs84(50.0, 0.0)
    text = f"name: m\ndatum: {{lat: {DATUM[0]}, lon: {DATUM[1]}}}\nwaypoints: [[1, 1], {{lat: {lat}, lon: {lon}}}]\n"
    with pytest.raises(ScenarioError) as exc:
        parse_mission(text + FENCE)
    assert exc.value.key_path == "waypoints[1]"


@pytest.mark.parametrize(
    ("fence", "problem"),
    [("[[0, 0], [1, 1]]", "at least 3 points"), ("[[0, 0], [1, 1], [2, 2]]", "no area")],
)
def test_a_geofence_that_is_no_polygon_is_refused(fence: str, problem: str) -> None:
    with pytest.raises(ScenarioError) as exc:
        parse_mission(f"name: m\nwaypoints: [[1, 1]]\ngeofence: {fence}\n")
    assert exc.value.key_path == "geofence" and problem in exc.value.problem


def test_the_declination_is_given_in_degrees_and_kept_in_radians() -> None:
    m = parse_mission("name: m\ndeclination_deg: -0.9\nwaypoints: [[1, 1]]\n")
    assert m.declination_rad == pytest.approx(math.radians(-0.9), rel=1e-15)


W = "waypoints: [[1, 1]]\n"


@pytest.mark.parametrize(
    ("text", "path", "problem"),
    [
        (W + "declination_deg: 95", "declination_deg", "within [-90, 90] degrees"),
        (W + "declination_deg: 1\ndeclination_rad: 0.01", "declination_rad", "not both"),
        (W + "datum: {lat: 91, lon: 0}", "datum.lat", "within [-90, 90]"),
        (W + "datum: {lat: 40}", "datum.lon", "required key is missing"),
        ("waypionts: [[1, 1]]", "waypionts", "did you mean 'waypoints'"),
        ("description: no waypoints", "waypoints", "required key is missing"),
    ],
)
def test_a_bad_mission_key_names_its_path(text: str, path: str, problem: str) -> None:
    with pytest.raises(ScenarioError) as exc:
        parse_mission(f"name: m\n{text}\n")
    assert exc.value.key_path == path and problem in exc.value.problem


def test_an_empty_waypoint_list_is_refused() -> None:
    with pytest.raises(ScenarioError) as exc:
        parse_mission("name: m\nwaypoints: []\n")
    assert (exc.value.key_path, exc.value.problem) == ("waypoints", "needs at least one waypoint")


def test_a_mission_file_is_named_after_itself_when_it_has_no_name(tmp_path: Path) -> None:
    path = tmp_path / "north_stand.yaml"
    path.write_text("waypoints: [[1, 1]]\n")
    m = load_mission(path)
    assert (m.name, m.source, m.waypoints) == ("north_stand", str(path), ((1.0, 1.0),))


def test_a_mission_survives_writing_and_reading_back_exactly() -> None:
    lat, lon = FRAME.to_wgs84(12.3, -4.5)
    m = parse_mission(textwrap.dedent(f"""
        name: job
        description: the north stand
        datum: {{lat: {DATUM[0]}, lon: {DATUM[1]}}}
        declination_deg: -0.9
        waypoints: [[30, 0], {{lat: {lat}, lon: {lon}}}]
        geofence: [[-20, -20], [40, -20], [40, 40], [-20, 40]]
    """))
    back = mission_from_mapping(yaml.safe_load(yaml.safe_dump(mission_to_dict(m))), m.source)
    assert back == m  # bit for bit: declination in radians, waypoints in local metres
