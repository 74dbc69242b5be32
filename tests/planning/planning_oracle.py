"""Independent shortest-path oracle and random grids for the planner tests."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra


def grid_graph_distances(
    blocked: npt.NDArray[np.bool_],
    source: tuple[int, int],
    line: tuple[tuple[float, float], tuple[float, float]] | None = None,
    line_cost: float = 0.0,
    band_cells: float = 0.0,
) -> npt.NDArray[np.float64]:
    """Distances (cells) from `source` on the 8-connected grid, no corner cutting, via scipy's Dijkstra.

    With `line` and `line_cost` Wc, an edge costs length * (1 + Wc * max(0, d - band)), d the distance from
    its midpoint to the infinite line through the two (row, col) points: the line cost, written again here
    from its definition (vectorised) so that it checks the planner's kernel rather than shares its code."""
    rows, cols = blocked.shape
    idx = np.arange(rows * cols).reshape(rows, cols)
    src: list[npt.NDArray[np.int64]] = []
    dst: list[npt.NDArray[np.int64]] = []
    wts: list[npt.NDArray[np.float64]] = []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        # pairs (r, c) -> (r + dr, c + dc) that stay inside the grid
        r0 = np.arange(max(0, -dr), rows - max(0, dr))
        c0 = np.arange(max(0, -dc), cols - max(0, dc))
        rr, cc = np.meshgrid(r0, c0, indexing="ij")
        ok = ~blocked[rr, cc] & ~blocked[rr + dr, cc + dc]
        if dr and dc:
            ok &= ~blocked[rr + dr, cc] & ~blocked[rr, cc + dc]
        src.append(idx[rr, cc][ok])
        dst.append(idx[rr + dr, cc + dc][ok])
        w = np.full(int(ok.sum()), math.sqrt(2.0) if dr and dc else 1.0)
        if line is not None and line_cost > 0.0:
            (a0, b0), (a1, b1) = line
            mr, mc = rr[ok] + 0.5 * dr, cc[ok] + 0.5 * dc
            d = np.abs((mr - a0) * (b1 - b0) - (mc - b0) * (a1 - a0)) / math.hypot(a1 - a0, b1 - b0)
            w = w * (1.0 + line_cost * np.maximum(d - band_cells, 0.0))
        wts.append(w)
    graph = coo_matrix(
        (np.concatenate(wts), (np.concatenate(src), np.concatenate(dst))), shape=(rows * cols, rows * cols)
    ).tocsr()
    d = dijkstra(graph, directed=False, indices=source[0] * cols + source[1])
    return np.asarray(d, dtype=np.float64).reshape(rows, cols)


def random_grid(
    rng: np.random.Generator, rows: int, cols: int, density: float
) -> tuple[npt.NDArray[np.bool_], tuple[int, int], tuple[int, int]]:
    blocked = rng.random((rows, cols)) < density
    start = (int(rng.integers(rows)), int(rng.integers(cols)))
    goal = (int(rng.integers(rows)), int(rng.integers(cols)))
    blocked[start] = blocked[goal] = False
    return blocked, start, goal
