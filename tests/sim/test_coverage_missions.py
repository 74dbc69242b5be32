"""Area missions in a scenario: the passes planned at load time, driven to completion, and one-line key errors."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest
from shapely.geometry import Point, Polygon

from forestnav.core.errors import ScenarioError
from forestnav.sim.runner import simulate
from forestnav.sim.scenario import load_scenario, parse_scenario

ROOT = Path(__file__).resolve().parents[2]

SMALL = textwrap.dedent("""\
    name: small_area
    start: {x: 1.0, y: 1.0, yaw_deg: 0.0}
    area:
      boundary: [[0, 0], [11, 0], [11, 7.5], [0, 7.5]]
    controller: nonlinear
    """)


def test_a_small_rectangle_is_mulched_to_completion_without_a_collision_or_a_geofence_stop() -> None:
    sc = parse_scenario(SMALL, "<small>")
    assert sc.mission.area is not None and sc.mission.geofence is not None
    result = simulate(sc)
    s = result.summary
    assert s["completed"] and s["goals_reached"] == s["goals_total"] == len(sc.mission.waypoints)
    assert s["collisions"] == 0 and "geofence" not in s["stops"]
    if "coverage_pct" in s:  # measured against the area when coverage measurement is in the run
        assert s["coverage_pct"] >= 95.0
    assert s["sim_time_s"] < sc.world.duration_limit_s


def test_the_coverage_scenarios_load_with_their_passes_planned() -> None:
    rect = load_scenario(ROOT / "scenarios" / "coverage" / "rectangle.yaml")
    stand = load_scenario(ROOT / "scenarios" / "coverage" / "stand.yaml")
    for sc in (rect, stand):
        area = sc.mission.area
        assert area is not None and len(sc.mission.waypoints) > 20
        fence = Polygon(sc.mission.geofence)
        assert all(fence.contains(Point(w)) for w in sc.mission.waypoints)
    assert stand.mission.area is not None and len(stand.mission.area.holes) == 2
    assert sum(1 for o in stand.world.obstacles if o.kind == "circle") == 30
    holes = [Polygon(h) for h in stand.mission.area.holes]
    assert not any(h.buffer(-1e-3).contains(Point(w)) for h in holes for w in stand.mission.waypoints)
    # an area mission with no duration_limit_s may run twice its estimated time
    assert stand.world.duration_limit_s > 600.0


BASE = "name: t\nstart: {x: 1, y: 1}\n"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("area: {file: nope.geojson}\n", r"<t>: area\.file: area file '.*nope\.geojson' not found"),
        ("area: {boundary: [[0, 0], [10, 10], [10, 0], [0, 10]]}\n",
         r"<t>: area\.boundary: the boundary is not a simple polygon: self-intersection at \(5\.00, 5\.00\) m"),
        ("area: {boundary: [[0, 0], [10, 0], [10, 10]], holes: [[[20, 20], [21, 20], [21, 21]]]}\n",
         r"<t>: area\.holes\[0\]: the hole lies outside the boundary"),
        ("area: {boundary: [[0, 0], [30, 0], [30, 4], [0, 4]]}\ncoverage: {tool_width_m: 5}\n",
         r"<t>: coverage\.tool_width_m: 5 m is wider than the area"),
        ("area: {boundary: [[0, 0], [20, 0], [20, 12], [0, 12]]}\ncoverage: {order: zigzag}\n",
         r"<t>: coverage\.order: unknown order 'zigzag'; known: boustrophedon, snake"),
        ("area: {boundary: [[0, 0], [20, 0], [20, 12], [0, 12]]}\ncoverage: {headland_m: 0.6}\n",
         r"<t>: coverage\.headland_m: 0\.6 m leaves no room"),
        ("area: {boundary: [[0, 0], [20, 0], [20, 12], [0, 12]]}\ncoverage: {angle: 10}\n",
         r"<t>: coverage\.angle: unknown key; did you mean 'angle_deg'"),
        ("waypoints: [[5, 0]]\ncoverage: {order: snake}\n", r"<t>: coverage: plans the passes of an area mission"),
    ],
)  # fmt: skip
def test_each_bad_area_key_is_one_line_naming_it(text: str, message: str) -> None:
    with pytest.raises(ScenarioError, match=message) as err:
        parse_scenario(BASE + text, "<t>")
    assert "\n" not in str(err.value)


def test_an_area_file_is_read_relative_to_the_scenario_with_its_datum(tmp_path: Path) -> None:
    (tmp_path / "stand.geojson").write_text((ROOT / "scenarios" / "coverage" / "stand.geojson").read_text())
    text = BASE + "datum: {lat: 40.2033, lon: -8.4103}\narea: {file: stand.geojson}\n"
    (tmp_path / "s.yaml").write_text(text)
    sc = load_scenario(tmp_path / "s.yaml")
    assert sc.mission.area is not None and sc.mission.area.polygon().area == pytest.approx(1030.21, abs=0.05)
    no_datum = tmp_path / "n.yaml"
    no_datum.write_text(BASE + "area: {file: stand.geojson}\n")
    with pytest.raises(ScenarioError, match=r"stand\.geojson: the coordinates are lat/lon, and no datum"):
        load_scenario(no_datum)
