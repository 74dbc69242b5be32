"""Occupancy grid: hit increment, periodic decay, rasterisation through the pose, inflation, rolling window."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from forestnav.core.errors import ConfigError
from forestnav.core.types import ObstacleBox, Pose2D
from forestnav.mapping.grid import GridConfig, OccupancyGrid, box_corners_world, clipped_distance_cells

ORIGIN = Pose2D(0.0, 0.0, 0.0)
BOX = ObstacleBox(5.0, 0.0, 1.0, 1.0)


def test_each_detection_adds_the_hit_increment_and_saturates_at_100() -> None:
    grid = OccupancyGrid()
    seen = []
    for _ in range(5):
        grid.add_boxes(ORIGIN, [BOX])
        seen.append(grid.value_at(5.0, 0.0))
    assert seen == [25, 50, 75, 100, 100]
    assert grid.values.dtype == np.uint8
    # a 1 m box at 0.25 m cells covers 4 x 4 cell centres
    assert int((grid.values > 0).sum()) == 16


def test_two_hits_make_a_cell_occupied_one_does_not() -> None:
    grid = OccupancyGrid()
    grid.add_boxes(ORIGIN, [BOX])
    assert not grid.occupied_mask().any()
    grid.add_boxes(ORIGIN, [BOX])
    assert int(grid.occupied_mask().sum()) == 16


def test_decay_removes_the_step_per_elapsed_period() -> None:
    grid = OccupancyGrid()
    for _ in range(4):
        grid.add_boxes(ORIGIN, [BOX])
    assert grid.decay(0.0) == 0  # the first call only starts the clock
    assert grid.decay(0.99) == 0
    assert grid.value_at(5.0, 0.0) == 100
    assert grid.decay(1.0) == 1
    assert grid.value_at(5.0, 0.0) == 95
    assert grid.decay(3.5) == 2  # periods at 2.0 and 3.0
    assert grid.value_at(5.0, 0.0) == 85
    assert grid.decay(20.0) == 17  # floors at zero, never wraps round the uint8
    assert grid.value_at(5.0, 0.0) == 0


def test_saturated_obstacle_stays_occupied_for_ten_seconds_unseen() -> None:
    grid = OccupancyGrid()
    grid.update(0.0, ORIGIN, [BOX] * 4)
    grid.update(10.0, ORIGIN, [])
    assert grid.value_at(5.0, 0.0) == 50 and grid.occupied_mask().any()
    grid.update(11.0, ORIGIN, [])
    assert not grid.occupied_mask().any()


def test_box_is_rasterised_through_the_sensor_pose() -> None:
    # sensor at (10, 20) facing north: a box 4 m ahead and 1 m to the left is at (9, 24)
    pose = Pose2D(10.0, 20.0, math.pi / 2)
    corners = box_corners_world(pose, ObstacleBox(4.0, 1.0, 2.0, 1.0))
    assert corners.mean(axis=0) == pytest.approx([9.0, 24.0])
    # the box's length (sensor x) now runs north: 1 m wide in x, 2 m long in y
    assert np.ptp(corners[:, 0]) == pytest.approx(1.0) and np.ptp(corners[:, 1]) == pytest.approx(2.0)
    grid = OccupancyGrid(center_xy_m=(10.0, 20.0))
    grid.add_boxes(pose, [ObstacleBox(4.0, 1.0, 2.0, 1.0)])
    occupied = np.argwhere(grid.values > 0)
    xy = grid.cells_to_world(occupied)
    assert xy[:, 0].min() == pytest.approx(8.625) and xy[:, 0].max() == pytest.approx(9.375)
    assert xy[:, 1].min() == pytest.approx(23.125) and xy[:, 1].max() == pytest.approx(24.875)
    assert len(occupied) == 4 * 8


def test_a_box_thinner_than_a_cell_still_marks_its_centre_cell() -> None:
    grid = OccupancyGrid()
    grid.add_boxes(ORIGIN, [ObstacleBox(3.1, 0.1, 0.05, 0.05)])
    assert int((grid.values > 0).sum()) == 1 and grid.value_at(3.1, 0.1) == 25


def test_world_cell_conversion_round_trips_and_rows_run_north() -> None:
    grid = OccupancyGrid(center_xy_m=(0.0, 0.0))
    assert grid.origin_x_m == pytest.approx(-50.0) and grid.origin_y_m == pytest.approx(-50.0)
    assert grid.world_to_cell(0.1, 0.1) == (200, 200)
    assert grid.world_to_cell(0.1, 1.1) == (204, 200)  # one metre north is four rows up
    assert grid.cell_to_world(204, 200) == pytest.approx((0.125, 1.125))
    assert not grid.contains(50.0, 0.0) and grid.contains(49.9, 0.0)


def test_inflation_blocks_cells_within_half_width_plus_margin() -> None:
    grid = OccupancyGrid()
    for _ in range(2):
        grid.add_boxes(ORIGIN, [ObstacleBox(5.125, 0.125, 0.1, 0.1)])  # one cell, centre (5.125, 0.125)
    blocked = grid.blocked_mask()
    assert grid.config.inflation_radius_m == pytest.approx(1.5)
    assert grid.is_blocked_xy(5.125 + 1.5, 0.125)
    assert not grid.is_blocked_xy(5.125 + 1.75, 0.125)
    # a disc of radius 6 cells: 113 cell centres within 6 cells of the occupied one
    assert int(blocked.sum()) == 113
    assert grid.obstacle_distance_m()[grid.world_to_cell(5.125 + 1.0, 0.125)] == pytest.approx(1.0)
    assert grid.obstacle_distance_m().max() == pytest.approx(3.0)  # clipped at the range


def test_rolling_window_follows_the_tractor_and_keeps_what_is_still_in_view() -> None:
    grid = OccupancyGrid()
    for _ in range(2):
        grid.add_boxes(ORIGIN, [BOX])
    assert not grid.follow(20.0, 0.0)  # within the 25 m margin
    assert grid.follow(30.0, 0.0)
    assert grid.center_xy_m == pytest.approx((30.0, 0.0))
    assert grid.value_at(5.0, 0.0) == 50  # same world place, new cell index
    for x in (60.0, 90.0, 120.0, 150.0, 180.0, 200.0):
        grid.follow(x, 190.0)
    assert grid.value_at(5.0, 0.0) == 0 and not grid.values.any()  # fell off the far edge
    assert grid.contains(200.0, 190.0)


def test_clipped_distance_is_exact_within_range() -> None:
    occ = np.zeros((30, 30), dtype=bool)
    occ[10, 10] = True
    d = clipped_distance_cells(occ, 5.0)
    assert d[10, 13] == pytest.approx(3.0) and d[13, 14] == pytest.approx(5.0)
    assert d[0, 0] == pytest.approx(5.0) and d[29, 29] == pytest.approx(5.0)
    assert clipped_distance_cells(np.zeros((4, 4), dtype=bool), 2.0).min() == pytest.approx(2.0)


def test_bad_config_is_refused_with_the_field_named() -> None:
    with pytest.raises(ConfigError, match="hit_increment"):
        GridConfig(hit_increment=0)
    with pytest.raises(ConfigError, match="obstacle_range_m"):
        GridConfig(obstacle_range_m=1.0)


def _cells_by_meshgrid(grid: OccupancyGrid, corners: np.ndarray) -> set[tuple[int, int]]:
    """The cells the first implementation (numpy, one box at a time) marked for a box's corners: the oracle."""
    c = grid.config
    res = c.resolution_m
    cmin = np.floor((corners.min(axis=0) - (grid.origin_x_m, grid.origin_y_m)) / res).astype(int)
    cmax = np.floor((corners.max(axis=0) - (grid.origin_x_m, grid.origin_y_m)) / res).astype(int)
    c0, r0 = max(int(cmin[0]), 0), max(int(cmin[1]), 0)
    c1, r1 = min(int(cmax[0]), c.cols - 1), min(int(cmax[1]), c.rows - 1)
    if c0 > c1 or r0 > r1:
        return set()
    xs = grid.origin_x_m + (np.arange(c0, c1 + 1) + 0.5) * res
    ys = grid.origin_y_m + (np.arange(r0, r1 + 1) + 0.5) * res
    px, py = np.meshgrid(xs, ys)
    inside = np.ones(px.shape, dtype=bool)
    for i in range(4):
        ax, ay = corners[i]
        bx, by = corners[(i + 1) % 4]
        inside &= (bx - ax) * (py - ay) - (by - ay) * (px - ax) >= -1e-9
    if not inside.any():
        mx, my = corners.mean(axis=0)
        row, col = grid.world_to_cell(float(mx), float(my))
        return {(row, col)} if grid.in_bounds(row, col) else set()
    rr, cc = np.nonzero(inside)
    return {(int(r) + r0, int(q) + c0) for r, q in zip(rr, cc, strict=True)}


def test_rasterised_cells_match_the_numpy_oracle_on_random_boxes() -> None:
    rng = np.random.default_rng(5)
    grid = OccupancyGrid(GridConfig(rows=80, cols=80), center_xy_m=(3.0, -2.0))  # 20 m: some boxes cross the edge
    boxes_seen = cells_seen = 0
    for _ in range(300):
        pose = Pose2D(float(rng.uniform(-5, 10)), float(rng.uniform(-8, 4)), float(rng.uniform(-math.pi, math.pi)))
        box = ObstacleBox(float(rng.uniform(-12, 12)), float(rng.uniform(-12, 12)), float(rng.uniform(0.02, 4.0)),
                          float(rng.uniform(0.02, 2.0)), float(rng.uniform(-math.pi, math.pi)))
        expected = _cells_by_meshgrid(grid, box_corners_world(pose, box))
        grid.clear()
        hits = grid.add_boxes(pose, [box])
        got = {(int(r), int(q)) for r, q in np.argwhere(grid.values > 0)}
        assert got == expected and hits == len(expected), (pose, box)
        boxes_seen += bool(expected)
        cells_seen += len(expected)
    assert boxes_seen > 150 and cells_seen > 5000  # most boxes land in the window, with tens of cells each


def test_overlapping_boxes_in_one_message_add_up_and_count_one_occupancy_change_each() -> None:
    grid = OccupancyGrid()
    v0 = grid.occupancy_version
    grid.add_boxes(ORIGIN, [BOX, BOX, BOX])  # 25, 50 (crosses the threshold), 75
    assert grid.value_at(5.0, 0.0) == 75 and grid.occupancy_version == v0 + 1
    assert grid.add_boxes(ORIGIN, []) == 0


def _clearance_by_numpy(grid: OccupancyGrid, path: np.ndarray, step: float) -> float:
    """The first implementation of `path_clearance_m` (numpy samples per segment): the oracle."""
    samples = [path[:1]]
    for a, b in itertools.pairwise(path):
        n = max(math.ceil(float(np.hypot(*(b - a))) / step), 1)
        samples.append(a + (b - a) * (np.arange(1, n + 1)[:, None] / n))
    allp = np.concatenate(samples)
    rc = np.floor((allp[:, ::-1] - (grid.origin_y_m, grid.origin_x_m)) / grid.resolution_m).astype(int)
    ok = (rc[:, 0] >= 0) & (rc[:, 0] < grid.config.rows) & (rc[:, 1] >= 0) & (rc[:, 1] < grid.config.cols)
    if not ok.any():
        return math.inf
    m = float(grid.obstacle_distance_m()[rc[ok, 0], rc[ok, 1]].min())
    return math.inf if m >= grid.config.obstacle_range_m else m


def test_path_clearance_matches_the_numpy_oracle_on_random_paths() -> None:
    rng = np.random.default_rng(9)
    cfg = GridConfig(rows=120, cols=120)
    grid = OccupancyGrid(cfg)
    for _ in range(2):
        centres = rng.uniform(-10, 10, (60, 2))
        grid.add_boxes(ORIGIN, [ObstacleBox(float(x), float(y), 1.0, 0.6, 0.3) for x, y in centres])
    fresh = OccupancyGrid(cfg)  # the same cells, its distance map never computed: searched about each sample
    fresh.values[:] = grid.values
    finite = 0
    for _ in range(60):
        path = np.cumsum(rng.normal(0.0, 2.0, (int(rng.integers(1, 12)), 2)), axis=0) + rng.uniform(-8, 8, 2)
        step = float(rng.choice([0.125, 0.3]))
        expected = _clearance_by_numpy(grid, path, step)  # (computes grid's distance map)
        assert grid.path_clearance_m(path, step) == expected
        assert fresh.path_clearance_m(path, step) == expected
        finite += math.isfinite(expected)
    assert finite > 20 and fresh._dist_m is None
    assert grid.path_clearance_m(np.zeros((0, 2))) == math.inf
    assert grid.path_clearance_m([[500.0, 500.0], [600.0, 500.0]]) == math.inf  # out of the window
    assert fresh.path_clearance_m([[500.0, 500.0], [600.0, 500.0]]) == math.inf
