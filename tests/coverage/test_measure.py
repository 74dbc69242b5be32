"""Coverage of a driven path: the tool swept along it, against the target minus the keep-outs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely import unary_union
from shapely.geometry import Point, Polygon

from forestnav.config.mission import WorkArea
from forestnav.config.profile import MachineGeometry, parse_profile
from forestnav.core.errors import ScenarioError
from forestnav.coverage.measure import (
    CELL_M,
    area_rings,
    geometry_rings,
    keep_out_band_m,
    keep_out_rings,
    measure_coverage,
    run_coverage,
    swath_rings,
    swept_region,
    tool_line,
)
from forestnav.mapping.config import GridConfig

TOOL_M = 1.2
LINE = [(0.0, 0.0), (20.0, 0.0)]


def straight(y_m: float = 0.0, step_m: float = 0.05, x0_m: float = 0.0, x1_m: float = 20.0) -> tuple[np.ndarray, ...]:
    x = np.arange(x0_m, x1_m + 1e-9, step_m)
    return x, np.full_like(x, y_m), np.zeros_like(x)


def test_a_straight_20_m_pass_with_a_1_2_m_tool_works_24_m2() -> None:
    cov = measure_coverage(*straight(), swath_rings(LINE, TOOL_M), tool_width_m=TOOL_M)
    # 5 cm cells turned to the golden slope: the boundary's errors cancel, to within 0.05 % (bound: 1 cell per m)
    assert cov.worked_m2 == pytest.approx(24.0, abs=0.01)
    assert cov.target_m2 == pytest.approx(24.0, abs=0.01)
    assert cov.coverage_pct == pytest.approx(100.0)
    assert cov.uncovered_m2 == pytest.approx(0.0, abs=0.01)
    assert cov.overlap_pct == 0.0
    assert cov.tool_travel_m == pytest.approx(20.0)


def test_the_tool_works_at_its_mount_ahead_of_the_reference_point() -> None:
    x, y, yaw = straight()
    cov = measure_coverage(x - 1.3, y, yaw, swath_rings(LINE, TOOL_M), tool_width_m=TOOL_M, tool_offset_m=1.3)
    assert cov.coverage_pct == pytest.approx(100.0)  # the reference point 1.3 m behind: the tool still spans 0..20
    cov = measure_coverage(x, y, yaw, swath_rings(LINE, TOOL_M), tool_width_m=TOOL_M, tool_offset_m=1.3)
    assert cov.uncovered_m2 == pytest.approx(1.3 * TOOL_M, abs=0.01)  # the first 1.3 m of the line is never worked
    ax, ay, bx, by = tool_line([0.0], [0.0], [math.pi / 2], TOOL_M, 1.3)
    assert (ax[0], ay[0], bx[0], by[0]) == pytest.approx((0.6, 1.3, -0.6, 1.3))  # facing north: a right, b left


def test_a_45_deg_swath_is_measured_without_aliasing() -> None:
    line = [(0.0, 0.0), (15.0, -15.0), (15.0, 15.0), (0.0, 0.0)]  # the thesis's triangle (complex.yaml)
    cov = measure_coverage([0.0], [0.0], [0.0], swath_rings(line, TOOL_M), tool_width_m=TOOL_M)
    exact = unary_union([Polygon(r[0]) for r in swath_rings(line, TOOL_M)]).area
    # cell centres on unturned rows would keep one phase along the 45 deg edges: 3 % off; turned, 0.01 %
    assert cov.target_m2 == pytest.approx(exact, rel=1e-3)


def test_an_oblique_pass_off_the_grid_is_within_the_rasterisation_bound() -> None:
    yaw = 0.37
    s = np.arange(0.0, 20.0 + 1e-9, 0.05)
    x, y = 0.013 + s * math.cos(yaw), -0.021 + s * math.sin(yaw)
    cov = measure_coverage(x, y, np.full_like(s, yaw), [], tool_width_m=TOOL_M)
    # only cells the boundary crosses can be wrong: |error| <= perimeter x cell x sqrt(2) (1.5 m2); in fact < 0.1 %
    assert cov.worked_total_m2 == pytest.approx(24.0, rel=1e-3)


def test_a_pass_0_3_m_off_the_line_covers_75_pct() -> None:
    cov = measure_coverage(*straight(y_m=0.3), swath_rings(LINE, TOOL_M), tool_width_m=TOOL_M)
    # the tool spans y -0.3..0.9, the swath -0.6..0.6: 0.9 of its 1.2 m width
    assert cov.coverage_pct == pytest.approx(75.0, abs=0.01)
    assert cov.uncovered_m2 == pytest.approx(0.3 * 20.0, abs=0.01)
    assert cov.worked_m2 == pytest.approx(0.9 * 20.0, abs=0.01)
    assert cov.worked_total_m2 == pytest.approx(24.0, abs=0.01)  # the rest was worked outside the target


def test_two_overlapping_parallel_passes_give_the_overlap_strip() -> None:
    x1, y1, yaw1 = straight()
    x2, y2, _ = straight(y_m=1.0)
    # there at y = 0, back at y = 1: the 1.2 m tool overlaps the first pass on y 0.4..0.6
    x, y = np.r_[x1, x2[::-1]], np.r_[y1, y2]
    yaw = np.r_[yaw1, np.full_like(x2, math.pi)]
    area = WorkArea(((0.0, -0.6), (20.0, -0.6), (20.0, 1.6), (0.0, 1.6)))
    cov = measure_coverage(x, y, yaw, [area_rings(area)], tool_width_m=TOOL_M)
    assert cov.worked_m2 == pytest.approx(44.0, abs=0.01)
    assert cov.overlap_m2 == pytest.approx(0.2 * 20.0, abs=0.02)
    assert cov.overlap_pct == pytest.approx(100 * 4.0 / 44.0, abs=0.05)
    assert cov.coverage_pct == pytest.approx(100.0)
    assert int(cov.map.passes.max()) == 2


def test_the_footprint_moving_forward_with_a_wobble_is_one_pass() -> None:
    rng = np.random.default_rng(7)
    x, y, _ = straight(step_m=0.01)
    yaw = np.radians(0.5) * rng.standard_normal(x.size)  # the heading jitters by 0.5 deg from tick to tick
    cov = measure_coverage(x, y, yaw, swath_rings(LINE, TOOL_M), tool_width_m=TOOL_M)
    assert cov.overlap_m2 == 0.0
    assert cov.coverage_pct is not None and cov.coverage_pct > 99.0


def test_stationary_ticks_add_no_area_and_no_pass() -> None:
    x, y, yaw = straight()
    moving = measure_coverage(x, y, yaw, swath_rings(LINE, TOOL_M), tool_width_m=TOOL_M)
    k = x.size // 2
    stop = 400  # 20 s standing at x = 10 m, with sub-0.1 mm jitter, as a stopped machine's true pose
    rng = np.random.default_rng(3)
    xs = np.r_[x[:k], x[k] + 2e-5 * rng.standard_normal(stop), x[k:]]
    ys = np.r_[y[:k], 2e-5 * rng.standard_normal(stop), y[k:]]
    yaws = np.r_[yaw[:k], np.zeros(stop), yaw[k:]]
    stopped = measure_coverage(xs, ys, yaws, swath_rings(LINE, TOOL_M), tool_width_m=TOOL_M)
    assert stopped.worked_m2 == moving.worked_m2
    assert stopped.overlap_m2 == 0.0
    assert stopped.worked_total_m2 == moving.worked_total_m2 and int(stopped.map.passes.max()) == 1


def test_a_pivot_about_the_tool_centre_works_the_disc_once() -> None:
    yaw = np.radians(np.arange(0.0, 180.0 + 1e-9, 2.0))
    z = np.zeros_like(yaw)
    cov = measure_coverage(z, z, yaw, [], tool_width_m=TOOL_M)  # each step's quad crosses itself: two triangles
    assert cov.worked_total_m2 == pytest.approx(math.pi * 0.6**2, rel=0.01)
    assert cov.overlap_m2 == 0.0


def test_a_keep_out_round_a_circle_obstacle_is_removed_from_the_target() -> None:
    band = keep_out_band_m(GridConfig().inflation_radius_m, TOOL_M)
    assert band == pytest.approx(0.7 + 0.8 - 0.6)  # inflation radius minus half the tool
    tree = Point(10.0, 0.0).buffer(0.5, quad_segs=64)
    keep = keep_out_rings([tree], band)
    cov = measure_coverage(*straight(), swath_rings(LINE, TOOL_M), keep, tool_width_m=TOOL_M)
    r = 0.5 + band
    # disc of radius r (1.4 m) across the 1.2 m swath: 2 * integral over |y| <= 0.6 of the chord 2 sqrt(r^2 - y^2)
    removed = 4 * (0.3 * math.sqrt(r * r - 0.36) + 0.5 * r * r * math.asin(0.6 / r))
    assert cov.coverable_m2 == pytest.approx(24.0 - removed, rel=5e-3)
    assert cov.coverage_pct == pytest.approx(100.0)  # the keep-out is not missed: it is not coverable
    assert cov.worked_m2 == pytest.approx(24.0, abs=0.01)  # but it is worked (a pass straight through the tree)
    glued = run_coverage(*straight(), area=None, line_xy=LINE, obstacles=[tree],
                         geometry=MachineGeometry(tool_offset_m=0.0), grid=GridConfig())  # fmt: skip
    assert glued.keys() == cov.keys()


def test_an_area_target_cuts_its_holes() -> None:
    area = WorkArea(
        ((0.0, -0.6), (20.0, -0.6), (20.0, 0.6), (0.0, 0.6)), (((5.0, -0.2), (6.0, -0.2), (6.0, 0.2), (5.0, 0.2)),)
    )
    cov = measure_coverage(*straight(x1_m=10.0), [area_rings(area)], tool_width_m=TOOL_M)
    assert cov.target_m2 == pytest.approx(24.0 - 0.4, abs=0.01)
    assert cov.worked_m2 == pytest.approx(12.0 - 0.4, abs=0.01)
    assert cov.coverage_pct == pytest.approx(100 * 11.6 / 23.6, abs=0.05)


def random_path(rng: np.random.Generator, n: int = 600) -> tuple[np.ndarray, ...]:
    """A wandering drive: forward and back, turns and pivots, so that it crosses itself."""
    v = rng.choice([0.0, 0.5, 1.0, -0.3], size=n, p=[0.1, 0.4, 0.4, 0.1]) * 0.05
    w = np.repeat(rng.normal(0.0, 0.6, n // 20), 20) * 0.05
    yaw = np.cumsum(w)
    return np.cumsum(v * np.cos(yaw)), np.cumsum(v * np.sin(yaw)), yaw


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_raster_agrees_with_shapelys_union_on_random_paths(seed: int) -> None:
    x, y, yaw = random_path(np.random.default_rng(seed))
    target = Polygon([(-3, -3), (6, -3), (6, 6), (-3, 6)])
    cov = measure_coverage(x, y, yaw, geometry_rings(target), tool_width_m=TOOL_M, tool_offset_m=1.3)
    exact = swept_region(x, y, yaw, tool_width_m=TOOL_M, tool_offset_m=1.3)
    assert exact.area > 10.0  # the test is not vacuous
    assert cov.worked_total_m2 == pytest.approx(exact.area, rel=5e-3)
    assert cov.worked_m2 == pytest.approx(exact.intersection(target).area, rel=5e-3)
    assert cov.map.cell_m == CELL_M


def test_a_large_extent_gets_coarser_cells_within_the_cell_budget() -> None:
    cov = measure_coverage(*straight(x1_m=300.0, step_m=0.5), [], tool_width_m=TOOL_M, max_cells=50_000)
    assert cov.map.passes.size <= 50_000 and cov.map.cell_m > CELL_M
    # a strip along the grid's axis is off by at most one row of cells along its length
    assert cov.worked_total_m2 == pytest.approx(300.0 * TOOL_M, abs=300.0 * cov.map.cell_m)


def test_nothing_to_cover_or_nothing_worked_gives_null_ratios() -> None:
    cov = measure_coverage([0.0], [0.0], [0.0], swath_rings([(0.0, 0.0), (0.0, 0.0)], TOOL_M), tool_width_m=TOOL_M)
    assert (cov.coverage_pct, cov.overlap_pct, cov.worked_m2, cov.uncovered_m2) == (None, None, 0.0, 0.0)
    cov = measure_coverage([0.0], [0.0], [0.0], swath_rings(LINE, TOOL_M), tool_width_m=TOOL_M)
    assert (cov.coverage_pct, cov.overlap_pct, cov.uncovered_m2) == (0.0, None, pytest.approx(24.0))


def test_bad_inputs_are_refused_with_what_is_wrong() -> None:
    with pytest.raises(ValueError, match="one length"):
        measure_coverage([0.0, 1.0], [0.0], [0.0, 0.0], [], tool_width_m=TOOL_M)
    with pytest.raises(ValueError, match="tool_width_m must be a positive number"):
        measure_coverage([0.0], [0.0], [0.0], [], tool_width_m=0.0)
    with pytest.raises(ValueError, match="tool_offset_m must be within"):
        MachineGeometry(tool_offset_m=6.0)
    with pytest.raises(ScenarioError, match=r"m\.yaml: geometry\.tool_offset_m: expected a finite number"):
        parse_profile("name: x\ngeometry: {tool_offset_m: .nan}\n", "m.yaml")
    assert MachineGeometry().tool_offset_m == 1.3 and MachineGeometry(tool_offset_m=-0.8).tool_offset_m == -0.8
