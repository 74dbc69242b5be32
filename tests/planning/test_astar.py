"""A*: exact optimal cost with weights (1, 0, 0) and with the line cost, the thesis heuristic, weight sets, bad input,
the metre-level planner."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from planning_oracle import random_grid

from forestnav.config.profile import parse_profile
from forestnav.core.errors import ForestnavError, GoalInObstacleError, NoPathError, ScenarioError
from forestnav.core.types import ObstacleBox, Pose2D, Segment
from forestnav.mapping.grid import OccupancyGrid
from forestnav.planning.astar import (
    DEFAULT_WEIGHT_SET,
    EXACT_WEIGHTS,
    LINE_WEIGHTS,
    THESIS_WEIGHTS,
    WEIGHT_SETS,
    AStarPlanner,
    HeuristicWeights,
    InvalidCellError,
    astar,
    is_valid_path,
    line_step_cost,
    path_cost,
    path_line_cost,
    weight_set,
)
from forestnav.planning.base import ASTAR_WEIGHT_SETS, PLANNERS


@pytest.mark.parametrize("seed", range(4))
def test_exact_weights_give_the_dijkstra_cost_on_random_grids(seed: int, oracle) -> None:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(seed)
    checked = found = 0
    for _ in range(60):
        rows, cols = (int(v) for v in rng.integers(2, 40, 2))
        blocked, start, goal = random_grid(rng, rows, cols, float(rng.uniform(0.0, 0.4)))
        ref = oracle(blocked, start)[goal]
        res = astar(blocked, start, goal, EXACT_WEIGHTS)
        checked += 1
        if math.isinf(ref):
            assert not res.found
            continue
        found += 1
        assert res.found
        assert res.cost == pytest.approx(ref, abs=1e-9)
        assert path_cost(res.cells) == pytest.approx(ref, abs=1e-9)
        assert is_valid_path(blocked, res.cells)
        assert tuple(res.cells[0]) == start and tuple(res.cells[-1]) == goal
    assert checked == 60 and found > 20


def test_exact_cost_on_a_400_by_400_grid_with_25_percent_obstacles(oracle) -> None:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(11)
    blocked = rng.random((400, 400)) < 0.25
    dist = None
    for _ in range(5):
        start = (int(rng.integers(400)), int(rng.integers(400)))
        goal = (int(rng.integers(400)), int(rng.integers(400)))
        blocked[start] = blocked[goal] = False
        dist = oracle(blocked, start)
        res = astar(blocked, start, goal, EXACT_WEIGHTS)
        assert res.found == bool(np.isfinite(dist[goal]))
        if res.found:
            assert res.cost == pytest.approx(dist[goal], abs=1e-9)
            assert is_valid_path(blocked, res.cells)
    assert dist is not None


def test_no_corner_cutting_between_two_diagonal_obstacles() -> None:
    blocked = np.zeros((2, 2), dtype=bool)
    blocked[0, 1] = blocked[1, 0] = True
    assert not astar(blocked, (0, 0), (1, 1), EXACT_WEIGHTS).found
    blocked[1, 0] = False  # one side open: the diagonal is still refused, the detour costs 2
    res = astar(blocked, (0, 0), (1, 1), EXACT_WEIGHTS)
    assert res.cost == pytest.approx(2.0)
    assert res.cells.tolist() == [[0, 0], [1, 0], [1, 1]]


def test_free_grid_cost_is_the_octile_distance() -> None:
    res = astar(np.zeros((30, 50), dtype=bool), (2, 3), (20, 45), EXACT_WEIGHTS)
    assert res.cost == pytest.approx(24 + 18 * math.sqrt(2))  # 18 diagonal + 24 side steps
    assert res.expansions <= 3 * len(res.cells)  # an exact heuristic only expands ties along the way


def test_thesis_heuristic_path_is_valid_and_stays_near_the_line() -> None:
    blocked = np.zeros((60, 80), dtype=bool)
    blocked[20:40, 38:42] = True  # a wall across the straight line
    res = astar(blocked, (30, 5), (30, 75), THESIS_WEIGHTS)
    assert res.found and is_valid_path(blocked, res.cells)
    exact = astar(blocked, (30, 5), (30, 75), EXACT_WEIGHTS)
    assert exact.cost <= res.cost <= 1.3 * exact.cost
    far_from_line = np.abs(res.cells[:, 0] - 30).max()
    assert far_from_line <= 12  # goes round the wall end (10 cells off the line) and no farther than needed


@pytest.mark.parametrize(
    ("start", "goal", "error"),
    [((-1, 0), (3, 3), InvalidCellError), ((0, 0), (3, 9), InvalidCellError),
     ((1, 1), (3, 3), InvalidCellError), ((0, 0), (2, 2), GoalInObstacleError)],
)  # fmt: skip
def test_bad_start_or_goal_is_refused(start: tuple[int, int], goal: tuple[int, int], error: type) -> None:
    blocked = np.zeros((5, 5), dtype=bool)
    blocked[1, 1] = blocked[2, 2] = True
    with pytest.raises(error):
        astar(blocked, start, goal)


def _grid_with_box(x_m: float, y_m: float, length_m: float = 1.0, width_m: float = 1.0) -> OccupancyGrid:
    grid = OccupancyGrid()
    pose = Pose2D(0.0, 0.0, 0.0)
    for _ in range(4):
        grid.add_boxes(pose, [ObstacleBox(x_m, y_m, length_m, width_m)])
    return grid


def test_planner_goes_round_an_obstacle_with_clearance_and_rejoins_the_line() -> None:
    grid = _grid_with_box(10.0, 0.0)
    planner = PLANNERS.create("astar")
    path = planner.plan((0.0, 0.0), Segment(0.0, 0.0, 20.0, 0.0), grid)
    assert path[0] == (0.0, 0.0) and path[-1] == pytest.approx((20.0, 0.0))
    # the box's half side is 0.5 m; the inflation radius 1.5 m keeps the centre 1.5 m from its cells
    assert grid.path_clearance_m(path) >= grid.config.inflation_radius_m - grid.resolution_m
    assert max(abs(y) for _, y in path) < 3.0  # a detour, not a wander
    assert len(path) <= 8  # round_edges removed the staircase
    assert planner.last_note == ""


def test_planner_moves_a_goal_inside_an_obstacle_back_along_the_line() -> None:
    grid = _grid_with_box(10.0, 0.0, 2.0, 2.0)
    planner = AStarPlanner()
    path = planner.plan((0.0, 0.0), Segment(0.0, 0.0, 10.0, 0.0), grid)
    end_x, end_y = path[-1]
    assert end_y == pytest.approx(0.0)
    assert 7.0 <= end_x <= 7.6  # box edge at 9.0 m, minus the 1.5 m inflation, within a cell
    assert "moved" in planner.last_note and "inside an obstacle" in planner.last_note


def test_planner_reports_no_path_when_the_segment_is_walled_off() -> None:
    grid = OccupancyGrid()
    pose = Pose2D(0.0, 0.0, 0.0)
    for _ in range(2):
        grid.add_boxes(pose, [ObstacleBox(8.0, 0.0, 1.0, 100.0)])  # a wall across the whole window
    with pytest.raises(NoPathError, match="no path"):
        AStarPlanner().plan((0.0, 0.0), Segment(0.0, 0.0, 20.0, 0.0), grid)


def test_goal_beyond_the_window_is_reached_through_the_window_edge() -> None:
    grid = _grid_with_box(10.0, 0.0)
    path = AStarPlanner().plan((0.0, 0.0), Segment(0.0, 0.0, 150.0, 0.0), grid)
    assert path[-1] == (150.0, 0.0)
    assert grid.contains(*path[-2]) and path[-2][0] > 45.0


# --------------------------------------------------------------------------- the line cost (weight set "line")
def _leaves_and_rejoins_m(path: list[tuple[float, float]], y_line: float, tol_m: float) -> tuple[float, float]:
    """x where a polyline first gets farther than tol_m from the line y = y_line, and where it is back within it
    for good (exact, by interpolation along its chords)."""
    leave = rejoin = math.nan
    for (x0, y0), (x1, y1) in itertools.pairwise(path):
        d0, d1 = abs(y0 - y_line), abs(y1 - y_line)
        if math.isnan(leave) and d0 <= tol_m < d1:
            leave = x0 + (x1 - x0) * (tol_m - d0) / (d1 - d0)
        if d0 > tol_m >= d1:
            rejoin = x0 + (x1 - x0) * (d0 - tol_m) / (d0 - d1)
    return leave, rejoin


def test_line_cost_hugs_the_inflated_obstacle_and_is_back_on_the_line_1_4_m_after_its_safety_zone() -> None:
    y_line = 0.125  # a row of cell centres, so "on the line" is exact
    grid = _grid_with_box(10.0, y_line)  # occupied x 9.625..10.375, y -0.375..0.625
    blocked = grid.blocked_mask()
    xy = grid.cells_to_world(np.argwhere(blocked))
    on_line = xy[np.abs(xy[:, 1] - y_line) < 1e-9, 0]
    assert (on_line.min(), on_line.max(), xy[:, 1].max()) == (8.125, 11.875, 2.125)  # the 1.5 m safety zone
    planner = AStarPlanner(LINE_WEIGHTS)
    path = planner.plan((0.0, y_line), Segment(0.0, y_line, 20.0, y_line), grid)
    # the first free row past the zone (2.125 m) is 2.375 m: 2.25 m off the line, no farther
    assert max(abs(y - y_line) for _, y in path) == pytest.approx(2.25, abs=1e-9)
    assert grid.path_clearance_m(path) >= grid.config.inflation_radius_m
    leave, rejoin = _leaves_and_rejoins_m(path, y_line, 0.1)
    # 45-degree chords from (6.625, 0.125) up and from (11.375, 2.125) down to (13.375, 0.125): within 0.1 m of
    # the line again at x = 13.275, 1.4 m past the zone's end on the line (11.875) and 2.9 m past the box's
    assert leave == pytest.approx(6.725, abs=1e-9) and rejoin == pytest.approx(13.275, abs=1e-9)
    thesis = AStarPlanner(THESIS_WEIGHTS).plan((0.0, y_line), Segment(0.0, y_line, 20.0, y_line), grid)
    t_leave, t_rejoin = _leaves_and_rejoins_m(thesis, y_line, 0.1)
    assert t_leave < 1.0 and t_rejoin >= rejoin  # the thesis's drifts off from the start: 12.3 m off, not 6.55 m


def test_line_cost_path_on_a_disc_leaves_and_rejoins_at_45_degrees_one_cell_round_the_disc() -> None:
    blocked = np.zeros((40, 120), dtype=bool)
    rr, cc = np.mgrid[0:40, 0:120]
    blocked[(rr - 20) ** 2 + (cc - 50) ** 2 <= 64] = True  # a safety zone of radius 8 cells on the line (row 20)
    line = ((20.0, 5.0), (20.0, 115.0))
    res = astar(blocked, (20, 5), (20, 115), LINE_WEIGHTS, line=line)
    assert res.found and is_valid_path(blocked, res.cells)
    dev = np.abs(res.cells[:, 0] - 20)
    off = res.cells[dev > 0, 1]
    # off the line from column 38 to 62: the 45-degree tangents of the disc meet the line 8 * sqrt(2) = 11.3
    # columns either side of its centre (50); 9 rows off at most, the first free row over the disc
    assert (int(off.min()), int(off.max()), int(dev.max())) == (38, 62, 9)
    steps = np.abs(np.diff(res.cells, axis=0))
    assert not np.any((steps[:, 0] == 1) & (steps[:, 1] == 0))  # no sideways step: 45 degrees is the steepest
    assert res.cost == pytest.approx(path_line_cost(res.cells, line, LINE_WEIGHTS), abs=1e-9)


@pytest.mark.parametrize("seed", range(3))
def test_line_cost_astar_equals_dijkstra_with_the_same_step_cost(seed: int, oracle) -> None:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(100 + seed)
    found = 0
    for k in range(40):
        rows, cols = (int(v) for v in rng.integers(2, 30, 2))
        blocked, start, goal = random_grid(rng, rows, cols, float(rng.uniform(0.0, 0.35)))
        wc = float(rng.choice([0.1, 1.0, 5.0]))
        band = float(rng.choice([0.0, 0.5, 2.0]))
        w = HeuristicWeights(1.0, 0.0, 0.0, line_cost=wc, line_band_cells=band)
        if k % 2:  # a line through neither start nor goal
            a, b = rng.uniform(0, rows, 2), rng.uniform(0, cols, 2)
            line = ((float(a[0]), float(b[0])), (float(a[1]), float(b[1])))
        else:
            line = ((float(start[0]), float(start[1])), (float(goal[0]), float(goal[1])))
        if line[0] == line[1]:
            continue
        ref = oracle(blocked, start, line, wc, band)[goal]
        res = astar(blocked, start, goal, w, line=line)
        if math.isinf(ref):
            assert not res.found
            continue
        found += 1
        assert res.found and is_valid_path(blocked, res.cells)
        assert res.cost == pytest.approx(ref, rel=1e-9, abs=1e-9)
        assert path_line_cost(res.cells, line, w) == pytest.approx(ref, rel=1e-9, abs=1e-9)
    assert found >= 15


def test_line_step_cost_charges_the_midpoint_distance_past_the_band() -> None:
    w = HeuristicWeights(1.0, 0.0, 0.0, line_cost=0.5, line_band_cells=0.5)
    line = ((0.0, 0.0), (0.0, 10.0))  # the row-0 line
    assert line_step_cost(0, 0, 0, 1, line, w) == 1.0  # on it
    assert line_step_cost(2, 0, 2, 1, line, w) == pytest.approx(1.0 + 0.5 * 1.5)
    assert line_step_cost(2, 0, 3, 1, line, w) == pytest.approx(math.sqrt(2) * (1.0 + 0.5 * 2.0))  # midpoint 2.5
    assert line_step_cost(2, 0, 3, 1, ((0.0, 0.0), (0.0, 0.0)), w) == pytest.approx(math.sqrt(2))  # no line


def test_weight_sets_by_name_and_the_profile_keys_that_select_them() -> None:
    assert weight_set("thesis") == THESIS_WEIGHTS == HeuristicWeights(0.5, 8.0, 0.5)
    assert weight_set("line") == LINE_WEIGHTS and DEFAULT_WEIGHT_SET == "line"
    assert LINE_WEIGHTS.optimal and not THESIS_WEIGHTS.optimal
    assert set(WEIGHT_SETS) == set(ASTAR_WEIGHT_SETS)
    with pytest.raises(ForestnavError, match="unknown weight set 'fast'; known: thesis, line, exact"):
        weight_set("fast")

    def selected(section: str) -> HeuristicWeights:
        profile = parse_profile(f"name: m\nplanner: astar\nplanners: {{astar: {section}}}\n")
        planner = PLANNERS.create("astar", profile.planners.get("astar"))
        assert isinstance(planner, AStarPlanner)
        return planner.weights

    assert selected("{}") == LINE_WEIGHTS
    assert selected("{weight_set: thesis}") == THESIS_WEIGHTS
    assert selected("{weights: [0.5, 8, 0.5]}") == THESIS_WEIGHTS  # a profile from before the sets keeps its meaning
    assert selected("{weights: [1, 2, 0]}") == HeuristicWeights(1.0, 2.0, 0.0)
    assert selected("{weight_set: line, line_cost: 0.3}") == HeuristicWeights(1.0, 0.0, 0.0, 0.3, 0.5)
    with pytest.raises(ScenarioError, match=r"planners\.astar: weight_set must be one of line, thesis, exact"):
        parse_profile("name: m\nplanners: {astar: {weight_set: fast}}\n")
