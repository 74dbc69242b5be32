"""Coverage passes: swath counts and lengths by hand, turns inside the boundary, angle search, cells, orders."""

from __future__ import annotations

import itertools
import math

import pytest
from shapely import affinity
from shapely.geometry import LineString, Point, Polygon, box

from forestnav.config.mission import mission_from_mapping, mission_to_dict
from forestnav.config.profile import MachineProfile
from forestnav.coverage.plan import (
    CoverageConfig,
    CoveragePlan,
    PlanError,
    _edges,
    config_for,
    plan_coverage,
    swath_cost,
    to_mission,
)

DEFAULT = config_for(MachineProfile())  # 1.2 m tool 1.3 m ahead of a 2.0 x 1.4 m body


def length(points: tuple[tuple[float, float], ...]) -> float:
    return sum(math.dist(a, b) for a, b in itertools.pairwise(points))


def legs(plan: CoveragePlan, kind: str) -> list[float]:
    return [length(lg.points) for lg in plan.legs if lg.kind == kind]


def pivot_points(plan: CoveragePlan, tol_rad: float = math.radians(4.0)) -> list[tuple[float, float]]:
    """The waypoints where the navigator turns in place (the heading changes by more than its tolerance)."""
    pts = plan.waypoints
    out = []
    for a, b, c in zip(pts, pts[1:], pts[2:], strict=False):
        h0, h1 = math.atan2(b[1] - a[1], b[0] - a[0]), math.atan2(c[1] - b[1], c[0] - b[0])
        if abs(math.remainder(h1 - h0, 2 * math.pi)) > tol_rad:
            out.append(b)
    return out


def assert_inside(plan: CoveragePlan, area: Polygon, cfg: CoverageConfig) -> None:
    """Every stretch of the reference point's path inside the area (its holes excluded), every pivot's swept
    disc inside the geofence."""
    region = area.buffer(1e-6)
    for lg in plan.legs:
        assert region.covers(LineString(lg.points)), (lg.kind, lg.points)
    fence = Polygon(plan.geofence).buffer(1e-6)
    for p in pivot_points(plan):
        assert fence.contains(Point(p).buffer(cfg.pivot_radius_m)), p


def test_rectangle_swaths_and_lengths_are_the_hand_computed_ones() -> None:
    # 20 x 12 m, 1.2 m tool on the reference point, 0.1 m overlap: passes 1.1 m apart. One ring 0.6 m in
    # (the headland 1.15 m); the inner 17.7 x 9.7 m takes ceil(9.7 / 1.1) = 9 swaths, 1.075 m apart.
    cfg = CoverageConfig(tool_width_m=1.2, tool_offset_m=0.0)
    plan = plan_coverage(box(0, 0, 20, 12), cfg)
    s = plan.summary
    assert (s["swaths"], s["headland_rings"], s["cells"], s["angle_deg"]) == (9, 1, 1, 0.0)
    assert legs(plan, "swath") == pytest.approx([17.7] * 9)
    assert sorted(legs(plan, "ring")) == pytest.approx([10.8, 10.8, 18.8, 18.8])
    assert sum(legs(plan, "turn")) == pytest.approx(8 * 1.075)  # 8 swath turns; the 3 ring corners are pivots
    assert s["turn_count"] == 11 and s["work_length_m"] == pytest.approx(9 * 17.7 + 59.2)
    assert s["total_length_m"] == pytest.approx(sum(length(lg.points) for lg in plan.legs), abs=0.01)
    # only the ring's four corner squares (0.6 m a side) are out of reach of a tool that never passes the edge
    assert s["predicted_coverage_pct"] == pytest.approx(100.0 * (240 - 4 * 0.36) / 240, abs=0.05)


def test_a_front_mounted_tool_covers_a_rectangle_to_99_percent_with_turns_inside() -> None:
    area = box(0, 0, 24, 15)
    plan = plan_coverage(area, DEFAULT, start_xy=(2.0, 2.0))
    s = plan.summary
    assert s["predicted_coverage_pct"] >= 99.0
    assert s["headland_rings"] == 2  # the reference point goes 1.3 m past a pass's end to start the next
    assert s["corner_transits"] == 0 and s["swaths"] == 10  # ceil((15 - 2 x 2.25) / 1.1)
    assert_inside(plan, area, DEFAULT)
    assert all(Polygon(plan.geofence).contains(Point(w)) for w in plan.waypoints)


def test_angle_auto_finds_the_long_axis_of_a_thin_rotated_rectangle() -> None:
    thin = affinity.rotate(box(0, 0, 100, 12), 33.7, origin=(0, 0))
    plan = plan_coverage(thin, DEFAULT)
    assert abs(math.remainder(plan.angle_deg - 33.7, 180.0)) < 1.0
    assert plan.summary["swaths"] == 7  # ceil((12 - 2 x 2.25) / 1.1): the fewest


def test_swath_cost_counts_and_measures_exactly() -> None:
    edges = _edges(Polygon([(0, 0), (10, 0), (10, 5), (0, 5)], [[(4, 1), (6, 1), (6, 4), (4, 4)]]))
    n, total, width, cells = swath_cost(edges, 0.0, 1.0)  # lines at y = 0.5 .. 4.5
    assert (n, width, cells) == (1 + 2 * 3 + 1, 5.0, 4)  # below, left, right, above the hole
    assert total == pytest.approx(5 * 10 - 3 * 2)


def test_a_hole_splits_the_swaths_into_cells_and_no_pass_enters_it() -> None:
    hole = [(8, 5), (12, 5), (12, 9), (8, 9)]
    area = Polygon([(0, 0), (20, 0), (20, 14), (0, 14)], [hole])
    plan = plan_coverage(area, DEFAULT)
    assert plan.summary["cells"] >= 3 and plan.summary["ring_passes"] == 4  # 2 rings round the edge, 2 round it
    assert_inside(plan, area, DEFAULT)
    assert plan.area.holes and plan.summary["predicted_coverage_pct"] >= 98.0


def test_a_keep_out_polygon_is_cut_out_like_a_hole() -> None:
    area = box(0, 0, 20, 14)
    keep = [(14, 4), (17, 4), (17, 8), (14, 8)]
    plan = plan_coverage(area, DEFAULT, keep_out=[keep])
    assert len(plan.area.holes) == 1 and plan.summary["area_m2"] == pytest.approx(280 - 12)
    assert_inside(plan, area.difference(Polygon(keep)), DEFAULT)


def test_a_big_obstacle_is_planned_round_at_the_clearance_and_trees_split_nothing() -> None:
    area = box(0, 0, 24, 16)
    rock = box(10, 6, 13, 9)
    plan = plan_coverage(area, DEFAULT, obstacles=[rock])
    for lg in plan.legs:
        assert LineString(lg.points).distance(rock) >= DEFAULT.obstacle_clearance_m - 0.01  # 32-gon circles
    bare = plan_coverage(area, DEFAULT)
    trees = [(6.0, 5.0, 0.25), (15.0, 11.0, 0.2), (19.0, 4.0, 0.3)]
    wooded = plan_coverage(area, DEFAULT, trees=trees)
    # small obstacles split nothing (they are left to avoidance while driving a pass) ...
    assert (wooded.summary["swaths"], wooded.summary["cells"]) == (bare.summary["swaths"], bare.summary["cells"])
    # ... but no pass ends where a tree leaves the machine no room to turn in place
    for x, y in pivot_points(wooded):
        for tx, ty, r in trees:
            assert math.hypot(x - tx, y - ty) >= DEFAULT.spin_clearance_m + math.sqrt(2) * r - 1e-9
    band = DEFAULT.keep_out_band_m
    lost = sum(math.pi * (r + band) ** 2 for _, _, r in trees)
    assert wooded.summary["coverable_m2"] == pytest.approx(384 - lost, rel=0.01)


def test_snake_order_skips_one_swath_between_passes() -> None:
    cfg = config_for(MachineProfile(), order="snake", angle_deg=0.0)
    plan = plan_coverage(box(0, 0, 20, 14), cfg)
    swaths = [lg.points for lg in plan.legs if lg.kind == "swath"]
    gaps = [abs(b[0][1] - a[0][1]) for a, b in itertools.pairwise(swaths)]
    spacing = min(gaps)
    assert sum(1 for g in gaps if g > 1.5 * spacing) == len(gaps) - 1  # two apart, but once
    assert_inside(plan, box(0, 0, 20, 14), cfg)


def test_loop_turns_for_a_machine_that_should_not_pivot_stay_inside() -> None:
    cfg = config_for(MachineProfile(), turn_radius_m=2.0, angle_deg=0.0)
    area = box(0, 0, 30, 16)
    plan = plan_coverage(area, cfg)
    turns = [lg for lg in plan.legs if lg.kind == "turn" and len(lg.points) > 10]
    assert len(turns) >= plan.summary["swaths"] - 1  # every swath-end turn is an arc of chords
    assert plan.summary["headland_m"] > plan_coverage(area, config_for(MachineProfile())).summary["headland_m"]
    region = area.buffer(1e-6)
    assert all(region.covers(LineString(lg.points)) for lg in plan.legs)


def test_a_tool_wider_than_the_area_and_a_too_narrow_headland_are_refused() -> None:
    with pytest.raises(PlanError, match=r"tool_width_m: 5 m is wider than the area \(the widest circle"):
        plan_coverage(box(0, 0, 30, 4), CoverageConfig(tool_width_m=5.0))
    narrow = config_for(MachineProfile(), headland_m=0.6)
    with pytest.raises(PlanError, match=r"headland_m: 0.6 m leaves no room for \d+ of the machine's turns"):
        plan_coverage(box(0, 0, 20, 12), narrow)


def test_config_for_takes_the_coverage_measure_keep_out_band() -> None:
    from forestnav.coverage.measure import keep_out_band_m

    profile = MachineProfile()
    assert DEFAULT.keep_out_band_m == keep_out_band_m(profile.grid_config().inflation_radius_m, 1.2)
    assert DEFAULT.tool_offset_m == profile.geometry.tool_offset_m
    with pytest.raises(ValueError, match="order must be one of boustrophedon, snake"):
        CoverageConfig(tool_width_m=1.2, order="spiral")


def test_the_plan_as_a_mission_round_trips_through_its_mapping() -> None:
    area = Polygon([(0, 0), (20, 0), (20, 14), (0, 14)], [[(8, 5), (12, 5), (12, 9), (8, 9)]])
    plan = plan_coverage(area, DEFAULT)
    m = to_mission(plan, name="stand", datum=(40.2, -8.4), has_datum=True)
    back = mission_from_mapping(mission_to_dict(m), "<round trip>")
    assert back.waypoints == m.waypoints and back.area == m.area and back.geofence == m.geofence
    assert back.area is not None and back.area.polygon().area == pytest.approx(280 - 16)
