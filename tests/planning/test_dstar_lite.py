"""D* Lite agrees with A* (and the Dijkstra oracle) on the optimal cost after cell changes and start moves."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from planning_oracle import random_grid

from forestnav.core.types import ObstacleBox, Pose2D, Segment
from forestnav.mapping.grid import OccupancyGrid
from forestnav.planning import dstar_lite as dsl
from forestnav.planning.astar import EXACT_WEIGHTS, astar, is_valid_path, pad_grid, path_cost
from forestnav.planning.dstar_lite import DStarLite, DStarLitePlanner


@pytest.mark.parametrize("seed", range(3))
def test_dstar_lite_equals_astar_after_random_updates_and_moves(seed: int, oracle) -> None:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(100 + seed)
    compared = 0
    for _ in range(25):
        rows, cols = (int(v) for v in rng.integers(4, 30, 2))
        blocked, start, goal = random_grid(rng, rows, cols, float(rng.uniform(0.05, 0.35)))
        ds = DStarLite(blocked, start, goal)
        res = ds.plan()
        for _step in range(6):
            ref = oracle(blocked, ds.start)[goal]
            a = astar(blocked, ds.start, goal, EXACT_WEIGHTS)
            assert res.found == a.found == bool(np.isfinite(ref))
            if res.found:
                assert res.cost == pytest.approx(a.cost, abs=1e-9)
                assert res.cost == pytest.approx(ref, abs=1e-9)
                assert is_valid_path(blocked, res.cells)
                compared += 1
                if len(res.cells) > 2:
                    ds.move_start(tuple(res.cells[2]))
            cells = rng.integers(0, [rows, cols], size=(4, 2))
            for r, c in cells:
                if (r, c) not in (ds.start, goal):
                    blocked[r, c] = not blocked[r, c]
            ds.set_blocked(blocked)
            res = ds.plan()
    assert compared > 60


def test_blocking_a_cell_on_the_path_reroutes_at_the_optimal_cost() -> None:
    blocked = np.zeros((20, 20), dtype=bool)
    ds = DStarLite(blocked, (10, 0), (10, 19))
    first = ds.plan()
    assert first.cost == pytest.approx(19.0)
    blocked[8:13, 10] = True
    assert ds.update_cells(np.argwhere(blocked), True) == 5
    second = ds.plan()
    assert second.cost == pytest.approx(astar(blocked, (10, 0), (10, 19), EXACT_WEIGHTS).cost)
    assert second.cost == pytest.approx(13 + 6 * math.sqrt(2))  # no diagonal past the wall ends
    assert 0 < second.expansions < 200  # repaired locally, not searched again
    blocked[:] = False
    ds.set_blocked(blocked)
    assert ds.plan().cost == pytest.approx(19.0)  # clearing cells restores the straight path


def test_walled_off_goal_reports_no_path_then_recovers() -> None:
    blocked = np.zeros((10, 10), dtype=bool)
    ds = DStarLite(blocked, (0, 0), (9, 9))
    assert ds.plan().found
    blocked[5, :] = True
    ds.set_blocked(blocked)
    assert not ds.plan().found
    blocked[5, 0] = False
    ds.set_blocked(blocked)
    res = ds.plan()
    assert res.found and res.cost == pytest.approx(astar(blocked, (0, 0), (9, 9), EXACT_WEIGHTS).cost)


def test_planner_repairs_its_search_as_the_map_grows() -> None:
    grid = OccupancyGrid()
    planner = DStarLitePlanner()
    seg = Segment(0.0, 0.0, 30.0, 0.0)
    straight = planner.plan((0.0, 0.0), seg, grid)
    assert straight[0] == (0.0, 0.0) and straight[-1] == pytest.approx((30.0, 0.0))
    assert len(straight) == 2
    for _ in range(2):
        grid.add_boxes(Pose2D(0.0, 0.0, 0.0), [ObstacleBox(15.0, 0.0, 1.0, 1.0)])
    detour = planner.plan((2.0, 0.0), seg, grid)
    assert planner.last_result is not None and planner.last_result.found
    assert grid.path_clearance_m(detour) >= grid.config.inflation_radius_m - grid.resolution_m
    fresh = astar(grid.blocked_mask(), grid.world_to_cell(2.0, 0.0), grid.world_to_cell(30.0, 0.0), EXACT_WEIGHTS)
    assert planner.last_result.cost == pytest.approx(fresh.cost)


def _bench():  # type: ignore[no-untyped-def]
    import importlib.util
    import sys
    from pathlib import Path

    name = "forestnav_planning_benchmark"
    if name not in sys.modules:
        path = Path(__file__).resolve().parents[2] / "benchmarks" / "planning.py"
        spec = importlib.util.spec_from_file_location(name, path)
        assert spec is not None and spec.loader is not None
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        spec.loader.exec_module(mod)
    return sys.modules[name]


@pytest.mark.parametrize("seed", range(3))
def test_update_cells_with_known_changes_equals_the_oracle(seed: int, oracle) -> None:  # type: ignore[no-untyped-def]
    """Cells reported as changed (blocked and freed, one value or one per cell) while the start moves."""
    rng = np.random.default_rng(200 + seed)
    compared = 0
    for _ in range(15):
        rows, cols = (int(v) for v in rng.integers(5, 40, 2))
        blocked, start, goal = random_grid(rng, rows, cols, float(rng.uniform(0.05, 0.35)))
        ds = DStarLite(blocked, start, goal)
        res = ds.plan()
        for step in range(8):
            ref = oracle(blocked, ds.start)[goal]
            assert res.found == bool(np.isfinite(ref))
            if res.found:
                assert res.cost == pytest.approx(ref, abs=1e-9)
                assert res.cost == path_cost(res.cells)  # the same float sum as astar's
                assert is_valid_path(blocked, res.cells)
                assert tuple(res.cells[0]) == ds.start and tuple(res.cells[-1]) == goal
                compared += 1
                if len(res.cells) > 3:
                    ds.move_start(tuple(res.cells[3]))
            cells = rng.integers(0, [rows, cols], size=(int(rng.integers(1, 10)), 2))
            cells = np.array([c for c in cells.tolist() if tuple(c) not in (ds.start, goal)], dtype=np.int64)
            if len(cells) == 0:
                continue
            cells = np.unique(cells, axis=0)
            if step % 2:  # one value for all
                value = bool(rng.random() < 0.6)
                expected = int(np.sum(blocked[cells[:, 0], cells[:, 1]] != value))
                blocked[cells[:, 0], cells[:, 1]] = value
                assert ds.update_cells(cells, value) == expected
            else:  # one value per cell
                values = rng.random(len(cells)) < 0.5
                expected = int(np.sum(blocked[cells[:, 0], cells[:, 1]] != values))
                blocked[cells[:, 0], cells[:, 1]] = values
                assert ds.update_cells(cells.tolist(), values) == expected
            assert np.array_equal(ds.blocked_mask(), blocked)
            res = ds.plan()
    assert compared > 60


def test_a_3x3_obstacle_ahead_on_a_benchmark_grid_matches_astar(oracle) -> None:  # type: ignore[no-untyped-def]
    bench = _bench()
    m = bench.random_grids(np.random.default_rng(11), 1, size=120)[0]
    goal = (119, 119)
    planned = DStarLite(m, (0, 0), goal)
    base = planned.plan()
    for where in (10, 20, 40, 60, 0.5, 0.9):
        moved, m2, cells, ahead = bench.obstacle_on_path(m, base.cells, where)
        assert moved == tuple(base.cells[bench.MOVED_CELLS]) and len(cells) <= 9 and m2[cells[:, 0], cells[:, 1]].all()
        if isinstance(where, int):
            assert ahead == where
        ds = copy.deepcopy(planned)
        ds.move_start(moved)
        assert ds.update_cells(cells, True) == len(cells)
        res = ds.plan()
        a = astar(m2, moved, goal, EXACT_WEIGHTS)
        assert res.found == a.found == bool(np.isfinite(oracle(m2, moved)[goal]))
        if res.found:
            assert res.cost == pytest.approx(a.cost, abs=1e-9) and is_valid_path(m2, res.cells)


def _old_diff(state: np.ndarray, new: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The reference diff: row-major cells where the masks differ, and their new values."""
    rc = np.argwhere(state != new)
    return rc, new[rc[:, 0], rc[:, 1]].astype(np.uint8)


@pytest.mark.parametrize("shape", [(1, 1), (3, 70), (37, 5), (64, 64), (50, 129)])
def test_the_diff_kernel_finds_exactly_the_changed_cells_in_row_major_order(shape: tuple[int, int]) -> None:
    rng = np.random.default_rng(shape[0] * 1000 + shape[1])
    for density in (0.0, 0.001, 0.05, 0.5, 1.0):
        state = rng.random(shape) < 0.3
        new = state ^ (rng.random(shape) < density)
        pad = pad_grid(state.astype(np.uint8).ravel(), *shape)
        rc, vals = dsl._diff_kernel(pad, new.astype(np.uint8).ravel(), *shape)
        ref_rc, ref_vals = _old_diff(state, new)
        assert rc.shape == ref_rc.shape and np.array_equal(rc, ref_rc)
        assert np.array_equal(vals, ref_vals)


def test_set_blocked_and_update_cells_leave_the_same_search_state() -> None:
    rng = np.random.default_rng(21)
    blocked, start, goal = random_grid(rng, 60, 45, 0.25)
    a = DStarLite(blocked, start, goal)
    a.plan()
    b = copy.deepcopy(a)
    for _ in range(5):
        new = blocked ^ (rng.random(blocked.shape) < 0.02)
        new[start] = new[goal] = False
        changed = np.argwhere(new != blocked)
        assert a.set_blocked(new) == len(changed)
        assert b.update_cells(changed, new[changed[:, 0], changed[:, 1]]) == len(changed)
        ra, rb = a.plan(), b.plan()
        assert ra.found == rb.found and ra.cost == rb.cost and np.array_equal(ra.cells, rb.cells)
        assert ra.expansions == rb.expansions
        assert np.array_equal(a._gr, b._gr) and np.array_equal(a._pad, b._pad)
        blocked = new
    assert a.set_blocked(blocked) == 0  # nothing differs: nothing to do


def test_update_cells_rejects_bad_input_without_touching_the_state() -> None:
    blocked = np.zeros((8, 8), dtype=bool)
    ds = DStarLite(blocked, (0, 0), (7, 7))
    first = ds.plan()
    with pytest.raises(ValueError, match="outside"):
        ds.update_cells([[3, 3], [8, 0]], True)
    with pytest.raises(ValueError, match="outside"):
        ds.update_cells([[-1, 2]], True)
    with pytest.raises(ValueError, match="values"):
        ds.update_cells([[1, 1], [2, 2], [3, 3]], [True, False])
    assert not ds.blocked_mask().any()
    assert ds.update_cells(np.empty((0, 2), dtype=np.int64), True) == 0
    assert ds.update_cells([[3, 3], [3, 3]], True) == 1  # a cell listed twice changes once
    assert ds.update_cells([[3, 3]], np.True_) == 0
    assert first.cost == pytest.approx(7 * math.sqrt(2))
    blocked[3, 3] = True
    assert ds.plan().cost == pytest.approx(astar(blocked, (0, 0), (7, 7), EXACT_WEIGHTS).cost)


def test_the_queue_array_grows_when_it_is_too_small(oracle) -> None:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(5)
    blocked, _, _ = random_grid(rng, 70, 70, 0.2)
    blocked[0, 0] = blocked[69, 69] = False
    ds = DStarLite(blocked, (0, 0), (69, 69))
    ds._heap = np.empty(3 * 2, dtype=np.int64)  # room for 2 entries: the search must grow it and resume
    ds._heap[:3] = (0, 0, ds._index((69, 69)))
    res = ds.plan()
    ref = oracle(blocked, (0, 0))[69, 69]
    assert res.found == bool(np.isfinite(ref)) and len(ds._heap) > 6
    if res.found:
        assert res.cost == pytest.approx(ref, abs=1e-9)
    size = int(ds._meta[0])
    ds._heap = ds._heap[: 3 * size].copy()  # full: the repair must grow it before it starts
    cells = np.argwhere(~blocked)[5:60:3]
    cells = cells[(cells != [69, 69]).any(axis=1) & (cells != [0, 0]).any(axis=1)]
    blocked[cells[:, 0], cells[:, 1]] = True
    assert ds.update_cells(cells, True) == len(cells) and len(ds._heap) > 3 * size
    res = ds.plan()
    ref = oracle(blocked, (0, 0))[69, 69]
    assert res.found == bool(np.isfinite(ref))
    if res.found:
        assert res.cost == pytest.approx(ref, abs=1e-9) and is_valid_path(blocked, res.cells)


def test_start_equal_to_goal_and_a_blocked_goal() -> None:
    blocked = np.zeros((6, 6), dtype=bool)
    ds = DStarLite(blocked, (2, 2), (2, 2))
    same = ds.plan()
    assert same.found and same.cost == 0.0 and same.cells.tolist() == [[2, 2]]
    ds = DStarLite(blocked, (0, 0), (5, 5))
    ds.update_cells([[5, 5]], True)  # the goal itself becomes blocked before the search reaches it
    assert not ds.plan().found
    ds.update_cells([[5, 5]], False)
    res = ds.plan()
    assert res.found and res.cost == pytest.approx(5 * math.sqrt(2))


def test_replanning_benchmark_reports_within_and_beyond_lidar_range() -> None:
    bench = _bench()
    grids = bench.random_grids(np.random.default_rng(2), 2, size=100)
    out = bench.replanning(grids, repeats=1)
    placements = out["placements"]
    assert list(placements) == list(bench.PLACEMENTS)
    for label, where in bench.PLACEMENTS.items():
        r = placements[label]
        assert r["same_cost"] == "2/2" and r["valid_paths"] == "2/2"
        assert r["beyond_lidar_range"] == (not isinstance(where, int) or where > bench.LIDAR_RANGE_CELLS)
        assert r["dstar_lite_update_ms_median"] > 0 and r["astar_expansions_median"] > 0
    within = sum(not r["beyond_lidar_range"] for r in placements.values())
    assert within == 4 and out["within_lidar_range"]["cases"] == 2 * within
    assert out["overall"]["cases"] == 2 * len(placements)


@pytest.mark.parametrize("seed", range(3))
def test_every_finite_rhs_comes_through_its_successor_byte(seed: int) -> None:
    """rhs(s) = c(s, nx(s)) + g(nx(s)) for every vertex with a finite rhs, after any changes and moves.

    The raise step relies on it: it recomputes only the predecessors whose successor byte names the
    raised vertex (a tie through another successor keeps its rhs), so a broken byte would miss a repair.
    """
    rng = np.random.default_rng(300 + seed)
    for _ in range(10):
        rows, cols = (int(v) for v in rng.integers(5, 35, 2))
        blocked, start, goal = random_grid(rng, rows, cols, float(rng.uniform(0.05, 0.35)))
        ds = DStarLite(blocked, start, goal)
        res = ds.plan()
        for _step in range(6):
            rhs, g = ds._gr[1::2], ds._gr[::2]
            u = np.flatnonzero(rhs < dsl._INF)
            u = u[u != ds._index(goal)]
            d = ds._nx[u].astype(np.int64)
            succ = u + dsl._DR[d] * ds._w + dsl._DC[d]
            assert np.array_equal(rhs[u], g[succ] + dsl._CST[d])
            if res.found and len(res.cells) > 2:
                ds.move_start(tuple(res.cells[2]))
            cells = rng.integers(0, [rows, cols], size=(4, 2))
            for r, c in cells:
                if (r, c) not in (ds.start, goal):
                    blocked[r, c] = not blocked[r, c]
            ds.set_blocked(blocked)
            res = ds.plan()
            a = astar(blocked, ds.start, goal, EXACT_WEIGHTS)
            assert res.found == a.found and (not res.found or res.cost == pytest.approx(a.cost, abs=1e-9))
