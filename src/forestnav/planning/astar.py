"""8-connected A* on an occupancy grid: the thesis's weighted heuristic (thesis §5.2.2.1) or a line cost.

Source: Hart, Nilsson & Raphael (1968), "A Formal Basis for the Heuristic Determination of
Minimum Cost Paths"; heuristic h = We*d_goal + Wo*(1/d_obstacle) + Wl*d_line from thesis §5.2.2.1.

Cost model (shared with D* Lite): a step to one of the 4 side neighbours costs 1 cell, a
diagonal step costs sqrt(2); blocked cells cannot be entered, and a diagonal step is refused
when either of the two cells it passes between is blocked (no corner cutting).

Line cost (the default set `LINE_WEIGHTS`; off in the thesis's set): g itself penalises distance
from the reference line, a step costing length * (1 + Wc * max(0, d - band)) with d the distance of
its midpoint to the line (`line_step_cost`). The thesis steers with Wl in h only, which leaves g
indifferent to where the path runs, so a detour drifts back to the line over 10-20 m; with the
penalty in g, and the octile distance as h (a lower bound of every step's cost, so A* stays exact
for this cost), the least-cost path leaves the line as late and rejoins it as early as the inflated
obstacle allows: at 45 degrees, along the inflation's edge in between (`LINE_WEIGHTS` says why 45).
The thesis itself notes its weights "can be tuned better to achieve a faster return to the reference path".

Heuristic, all terms in cells:
- d_goal: the octile distance to the goal (the exact free-grid distance of this cost model,
  >= the Euclidean distance the thesis names, so with weights (1, 0, 0) A* is exact and
  expands fewer nodes than with the Euclidean distance);
- 1/d_obstacle: taken as max(0, 1/d - 1/R) from a distance transform clipped at range R,
  shifted by 1/R so the term fades to zero at the range edge instead of jumping;
- d_line: distance to the infinite line through two points (by default start and goal; the
  navigator passes the waypoint segment so the path hugs the reference line).
With weights (1, 0, 0) the heuristic is consistent and the returned cost is optimal (with or without
the line cost); with the thesis weights (0.5, 8, 0.5) it is a steering heuristic, not a bound.

Two kernels, both numba (`cache=True`; call `warm_up()` once at start-up so the first control
tick never pays for compilation):
- weights (1, 0, 0), the exact search: fixed-point integer costs (exact sums and ties), a ring of
  1/16-cell buckets on f with LIFO order inside a bucket (equal-f successors first, i.e. towards
  larger g) and lazy deletion, the legal moves of a cell from one 256-entry table on its
  neighbours' free bits, reopening of a node closed less than a bucket width above its best g,
  and the path read back from g (no parent array). See `_exact_kernel`.
- any other weights, the line cost among them: a 4-ary heap on float f (neither the thesis heuristic
  nor the line cost is an integer sum).
With a consistent heuristic on a 25 %-random grid nearly every reached cell has f < C* and is
expanded whatever the tie-breaking (~54k of ~55k reached on 400 x 400 corner to corner), so the
speed comes from the cost per expansion, not from fewer expansions.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numba
import numpy as np
import numpy.typing as npt

from forestnav.core.errors import ForestnavError, GoalInObstacleError, NoPathError
from forestnav.core.types import Segment

if TYPE_CHECKING:
    from forestnav.mapping.grid import OccupancyGrid
    from forestnav.planning.base import AStarConfig

SQRT2 = math.sqrt(2.0)
DEFAULT_OBSTACLE_RANGE_CELLS = 12.0  # 3 m at 0.25 m cells


class InvalidCellError(ForestnavError):
    """A start or goal cell lies outside the grid or on a blocked cell."""


@dataclass(frozen=True, slots=True)
class HeuristicWeights:
    """The search's weights: h = We*d_goal + Wo*(1/d_obstacle) + Wl*d_line (thesis §5.2.2.1; the defaults
    are the thesis's) and the line cost of g (`line_step_cost`; off by default, as in the thesis).

    Named sets: `WEIGHT_SETS` ("thesis", "line"; `weight_set(name)`)."""

    goal: float = 0.5  # We
    obstacle: float = 8.0  # Wo
    line: float = 0.5  # Wl
    line_cost: float = 0.0  # Wc: a step costs length * (1 + Wc * max(0, d - band)), d its distance to the line
    line_band_cells: float = 0.0  # band: deviations up to this cost nothing (the line's own cells)

    def __post_init__(self) -> None:
        for name in ("goal", "obstacle", "line", "line_cost", "line_band_cells"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ForestnavError(f"heuristic weight {name} must be finite and >= 0, got {v}")

    @property
    def optimal(self) -> bool:
        """A* returns the least-cost path: the heuristic is the octile distance at most (We <= 1, Wo = Wl = 0),
        a lower bound of every step's cost with or without the line cost."""
        return self.goal <= 1.0 and self.obstacle == 0.0 and self.line == 0.0


THESIS_WEIGHTS = HeuristicWeights()
EXACT_WEIGHTS = HeuristicWeights(1.0, 0.0, 0.0)
# The line cost: exact A* (octile heuristic) on steps charged for their distance from the reference line.
# Any Wc > 0 makes the least-cost path leave the line as late, and rejoin it as early, as the inflated
# obstacle allows. Coming back one cell by a diagonal costs sqrt(2) * (1 + P), by a sideways step and a step
# on the line 1 + P + 1 (P = Wc * (d - band)), so while P < sqrt(2) (d < 14 cells, 3.5 m, at Wc = 0.1) the
# path leaves and rejoins at 45 degrees and runs along the inflation's edge between.
# 45 degrees is the steepest approach the safety gate lets the machine drive at a tree: a sideways step
# would bring its forward stop corridor onto the tree before it can turn, and the gate forbids pivoting
# that close (tried with Wc = 4: stopped for good 1.5 m short of the first obstacle). The band of half a
# cell lets the path sit on the cells nearest a line that does not run through cell centres.
LINE_WEIGHTS = HeuristicWeights(1.0, 0.0, 0.0, line_cost=0.1, line_band_cells=0.5)
WEIGHT_SETS: dict[str, HeuristicWeights] = {"thesis": THESIS_WEIGHTS, "line": LINE_WEIGHTS, "exact": EXACT_WEIGHTS}
DEFAULT_WEIGHT_SET = "line"


def weight_set(name: str) -> HeuristicWeights:
    """A named weight set (`WEIGHT_SETS`); an unknown name is a ForestnavError naming the known ones."""
    try:
        return WEIGHT_SETS[name]
    except KeyError:
        raise ForestnavError(f"unknown weight set {name!r}; known: {', '.join(WEIGHT_SETS)}") from None


def astar_weights(cfg: AStarConfig) -> HeuristicWeights:
    """The weights an `astar` profile section selects: its set, with its `weights` and `line_cost` in place."""
    w = weight_set(cfg.set_name)
    if cfg.weights is not None:
        w = replace(w, goal=cfg.weights[0], obstacle=cfg.weights[1], line=cfg.weights[2])
    if cfg.line_cost is not None:
        w = replace(w, line_cost=cfg.line_cost)
    return w


def line_step_cost(
    r0: int, c0: int, r1: int, c1: int,
    line: tuple[tuple[float, float], tuple[float, float]], weights: HeuristicWeights,
) -> float:  # fmt: skip
    """Cost (cells) of one 8-connected step (r0, c0) -> (r1, c1) under `weights`' line cost.

    length * (1 + Wc * max(0, d - band)), length 1 or sqrt(2), d the distance in cells from the step's
    midpoint to the infinite line through the two (row, col) points of `line` (a zero-length line: no
    penalty). The kernel charges the same; this is its reference for tests and for costing a path.
    """
    length = SQRT2 if (r0 != r1 and c0 != c1) else 1.0
    (lr0, lc0), (lr1, lc1) = line
    ldr, ldc = lr1 - lr0, lc1 - lc0
    llen = math.hypot(ldr, ldc)
    if weights.line_cost == 0.0 or llen == 0.0:
        return length
    d = abs((0.5 * (r0 + r1) - lr0) * ldc - (0.5 * (c0 + c1) - lc0) * ldr) / llen
    return length * (1.0 + weights.line_cost * max(0.0, d - weights.line_band_cells))


def path_line_cost(
    cells: npt.ArrayLike, line: tuple[tuple[float, float], tuple[float, float]], weights: HeuristicWeights
) -> float:
    """Sum of `line_step_cost` along a cell path (K, 2)."""
    rc = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    return float(sum(line_step_cost(int(a[0]), int(a[1]), int(b[0]), int(b[1]), line, weights)
                     for a, b in itertools.pairwise(rc)))  # fmt: skip


@dataclass(frozen=True, slots=True)
class GridPath:
    """Result of a grid search: cells as (K, 2) [row, col] from start to goal, cost in cells."""

    found: bool
    cells: npt.NDArray[np.int64]
    cost: float
    expansions: int


def as_blocked(grid: npt.ArrayLike, threshold: int = 50) -> npt.NDArray[np.bool_]:
    """A bool mask from a bool mask or a 0..100 value array (cells >= threshold blocked)."""
    arr = np.asarray(grid)
    if arr.ndim != 2:
        raise InvalidCellError(f"grid must be 2-D, got shape {arr.shape}")
    return arr if arr.dtype == np.bool_ else arr >= threshold


def check_cell(blocked: npt.NDArray[np.bool_], cell: tuple[int, int], what: str) -> tuple[int, int]:
    """Validate a start/goal cell: inside the grid and free."""
    r, c = int(cell[0]), int(cell[1])
    rows, cols = blocked.shape
    if not (0 <= r < rows and 0 <= c < cols):
        raise InvalidCellError(f"{what} cell ({r}, {c}) is outside the {rows} x {cols} grid")
    if blocked[r, c]:
        if what == "goal":
            raise GoalInObstacleError(f"goal cell ({r}, {c}) is blocked")
        raise InvalidCellError(f"{what} cell ({r}, {c}) is blocked")
    return r, c


def inverse_obstacle_term(dist_cells: npt.NDArray[np.floating], range_cells: float) -> npt.NDArray[np.float32]:
    """max(0, 1/d - 1/R) with d clamped to >= 1 cell: the thesis's 1/d_obstacle, zero at the range edge."""
    d = np.maximum(np.asarray(dist_cells, dtype=np.float32), np.float32(1.0))
    return np.maximum(np.float32(1.0) / d - np.float32(1.0 / range_cells), np.float32(0.0)).astype(np.float32)


# --------------------------------------------------------------------------- numba core
# The grid is copied into a padded flat array (a ring of blocked cells) so neighbour steps need
# no bounds checks; cell states there: 0 free, 1 blocked, 2 closed.
FREE, BLOCKED, CLOSED = 0, 1, 2


@numba.njit(cache=True, nogil=True)
def pad_grid(blocked: npt.NDArray[np.uint8], rows: int, cols: int) -> npt.NDArray[np.uint8]:
    """Flat (rows+2)*(cols+2) copy of a flat grid with a blocked border."""
    w = cols + 2
    pad = np.ones((rows + 2) * w, dtype=np.uint8)
    for r in range(rows):
        pad[(r + 1) * w + 1 : (r + 1) * w + 1 + cols] = blocked[r * cols : (r + 1) * cols]
    return pad


@numba.njit(cache=True, nogil=True, inline="always")
def _heap_push(heap: npt.NDArray[np.float64], n: int, key: float, node: int) -> None:
    """4-ary min-heap of interleaved (key, node) pairs: fewer levels and one cache line per entry."""
    i = n
    while i > 0:
        p = (i - 1) >> 2
        if heap[2 * p] <= key:
            break
        heap[2 * i] = heap[2 * p]
        heap[2 * i + 1] = heap[2 * p + 1]
        i = p
    heap[2 * i] = key
    heap[2 * i + 1] = node


@numba.njit(cache=True, nogil=True, inline="always")
def _heap_pop(heap: npt.NDArray[np.float64], n: int) -> int:
    """Remove the root of a heap of size n (> 0) and return its node; the caller decrements n."""
    top = int(heap[1])
    n -= 1
    key = heap[2 * n]
    node = heap[2 * n + 1]
    i = 0
    while True:
        c = 4 * i + 1
        if c >= n:
            break
        best = c
        bk = heap[2 * c]
        for j in range(c + 1, min(c + 4, n)):
            if heap[2 * j] < bk:
                bk = heap[2 * j]
                best = j
        if key <= bk:
            break
        heap[2 * i] = bk
        heap[2 * i + 1] = heap[2 * best + 1]
        i = best
    heap[2 * i] = key
    heap[2 * i + 1] = node
    return top


@numba.njit(cache=True, nogil=True)
def _astar_kernel(
    blocked: npt.NDArray[np.uint8], rows: int, cols: int, start: int, goal: int,
    we: float, wo: float, wl: float, inv_obs: npt.NDArray[np.float32],
    lr0: float, lc0: float, lr1: float, lc1: float,
    wc: float, band: float,
    pad: npt.NDArray[np.uint8], g: npt.NDArray[np.float64], parent: npt.NDArray[np.int32],
    stack: npt.NDArray[np.int32], heap: npt.NDArray[np.float64],
) -> tuple[npt.NDArray[np.int64], float, int]:  # fmt: skip
    """A* with the weighted heuristic and the line cost (`line_step_cost`); cost -1: the caller's heap is too small."""
    w = cols + 2
    # the work arrays come from the caller and are reused across searches: allocating ~3 MB
    # afresh each time costs more in page faults than the search itself on a busy machine
    pad[:] = 1
    for r in range(rows):
        pad[(r + 1) * w + 1 : (r + 1) * w + 1 + cols] = blocked[r * cols : (r + 1) * cols]
    g[:] = np.inf
    cap = len(heap) // 2
    s = (start // cols + 1) * w + start % cols + 1
    t = (goal // cols + 1) * w + goal % cols + 1
    gr = t // w
    gc = t - gr * w
    ldr = lr1 - lr0
    ldc = lc1 - lc0
    llen = math.sqrt(ldr * ldr + ldc * ldc)
    inv_llen = 1.0 / llen if llen > 0 else 0.0
    use_obs = wo > 0.0
    use_line = wl > 0.0 and llen > 0
    line_cost = wc > 0.0 and llen > 0
    # with a consistent heuristic a successor whose f equals its parent's would be popped next
    # anyway, so it is expanded at once without a heap round trip (the line cost only adds to a
    # step's cost, so the octile distance stays consistent with it)
    immediate = not use_obs and not use_line and we <= 1.0
    k = math.sqrt(2.0) - 1.0
    offs = np.array([-w, w, -1, 1, -w - 1, -w + 1, w - 1, w + 1])
    drs = np.array([-1, 1, 0, 0, -1, -1, 1, 1])
    dcs = np.array([0, 0, -1, 1, -1, 1, -1, 1])
    side_a = np.array([0, 0, 0, 0, -w, -w, w, w])
    side_b = np.array([0, 0, 0, 0, -1, 1, -1, 1])
    half_ds = 0.5 * (drs * ldc - dcs * ldr) * inv_llen  # half of how far each move goes across the line (cells)

    g[s] = 0.0
    parent[s] = s
    n = 0
    _heap_push(heap, n, 0.0, s)
    n += 1
    expansions = 0
    found = False
    while n > 0 and not found:
        u0 = _heap_pop(heap, n)
        n -= 1
        if pad[u0] == CLOSED:
            continue
        pad[u0] = CLOSED
        sp = 0
        stack[sp] = u0
        sp += 1
        while sp > 0:
            sp -= 1
            u = stack[sp]
            expansions += 1
            if u == t:
                found = True
                break
            gu = g[u]
            ur = u // w
            uc = u - ur * w
            a = abs(ur - gr)
            b = abs(uc - gc)
            fu = gu + we * (max(a, b) + k * min(a, b))
            su = 0.0
            if line_cost:
                su = ((ur - 1 - lr0) * ldc - (uc - 1 - lc0) * ldr) * inv_llen  # signed distance (cells) to the line
            for d in range(8):
                v = u + offs[d]
                if pad[v] != FREE:
                    continue
                if d >= 4:
                    # no corner cutting: both cells beside the diagonal must be free
                    if pad[u + side_a[d]] == BLOCKED or pad[u + side_b[d]] == BLOCKED:
                        continue
                    step = 1.4142135623730951
                else:
                    step = 1.0
                if line_cost:
                    e = abs(su + half_ds[d]) - band  # the step's midpoint
                    if e > 0.0:
                        step *= 1.0 + wc * e
                gv = gu + step
                if gv >= g[v]:
                    continue
                g[v] = gv
                parent[v] = u
                vr = ur + drs[d]
                vc = uc + dcs[d]
                a = abs(vr - gr)
                b = abs(vc - gc)
                f = gv + we * (max(a, b) + k * min(a, b))
                if immediate and f <= fu:
                    pad[v] = CLOSED
                    stack[sp] = v
                    sp += 1
                    continue
                if use_obs:
                    f += wo * inv_obs[(vr - 1) * cols + vc - 1]
                if use_line:
                    f += wl * abs((vr - 1 - lr0) * ldc - (vc - 1 - lc0) * ldr) * inv_llen
                if n == cap:
                    # full: the caller grows the heap and searches again (an array reassigned inside
                    # the loop would make numba refcount it on every pass, ~3x slower)
                    return np.empty(0, dtype=np.int64), -1.0, expansions
                _heap_push(heap, n, f, v)
                n += 1
    if not found:
        return np.empty(0, dtype=np.int64), np.inf, expansions
    length = 1
    v = t
    while v != s:
        v = parent[v]
        length += 1
    path = np.empty(length, dtype=np.int64)
    v = t
    for i in range(length - 1, -1, -1):
        path[i] = (v // w - 1) * cols + (v % w - 1)
        v = parent[v]
    return path, g[t], expansions


# --------------------------------------------------------------------------- exact kernel (weights 1, 0, 0)
# Costs in fixed point: a side step is UNIT, a diagonal step DIAG = round(sqrt(2) * UNIT). Sums are exact
# integers, so equal-length routes tie exactly and the order of two path costs is the true one for paths
# of up to ~6e5 steps (distinct values a + b*sqrt(2), a, b <= N, differ by >= ~0.35/N cells; the rounding
# of DIAG adds <= N/2 units); nothing overflows int64 below ~2e6 steps. Shared with D* Lite.
UNIT = 1 << 40
DIAG = 1554944255988  # round(sqrt(2) * 2**40)
COST_INF = 1 << 62
_OCT = DIAG - UNIT
_BUCKET_SHIFT = 36  # open-list buckets 2**36 / 2**40 = 1/16 cell wide
_N_BUCKETS = 64  # a ring: open f values span < 2*sqrt(2) cells (the largest f step along an edge) < 64/16


def _move_tables() -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.uint8]]:
    """MOVES[p]: the legal moves given the free-neighbour bits p (N, S, W, E, NW, NE, SW, SE), a diagonal
    only when both side cells are free (no corner cutting); LOWBIT[m]: index of the lowest set bit."""
    moves = np.zeros(256, dtype=np.uint8)
    for p in range(256):
        n, s, w, e = p & 1, (p >> 1) & 1, (p >> 2) & 1, (p >> 3) & 1
        m = p & 0x0F
        m |= ((p >> 4) & n & w) << 4 | ((p >> 5) & n & e) << 5 | ((p >> 6) & s & w) << 6 | ((p >> 7) & s & e) << 7
        moves[p] = m
    lowbit = np.zeros(256, dtype=np.uint8)
    for m in range(1, 256):
        lowbit[m] = (m & -m).bit_length() - 1
    return moves, lowbit


_MOVES, _LOWBIT = _move_tables()


@numba.njit(cache=True, nogil=True)
def _exact_kernel(
    blocked: npt.NDArray[np.uint8], rows: int, cols: int, start: int, goal: int,
    pad: npt.NDArray[np.uint8], g: npt.NDArray[np.int64],
    e_node: npt.NDArray[np.int32], e_next: npt.NDArray[np.int32],
    moves: npt.NDArray[np.uint8], lowbit: npt.NDArray[np.uint8],
) -> tuple[npt.NDArray[np.int64], int, int]:  # fmt: skip
    """Exact A* (octile heuristic) on a bucketed open list; returns (padded path, steps, expansions).

    Open list: a ring of 1/16-cell buckets on f, each a LIFO list of (node) entries in a shared pool,
    lazy deletion (an entry whose node is closed is dropped). f never decreases along an edge (the
    heuristic is consistent) and its smallest positive step is 2 - sqrt(2) > 1/16, so a bucket only
    receives entries of its own f from the node being expanded: LIFO then expands equal-f successors
    first (depth-first among ties, i.e. towards larger g). Order inside a bucket is otherwise free, so
    a node may be closed with a g up to 1/16 above its best; a later improvement reopens it (the test
    `gv < g[v]` does not look at the closed flag), and the search stops only when the next bucket's
    lower bound reaches g(goal), so the result is exact. Steps = -1: the entry pool was too small.
    """
    w = cols + 2
    n_all = (rows + 2) * w
    for i in range(w + 1):
        pad[i] = BLOCKED
    for r in range(rows):
        base = (r + 1) * w + 1
        src = r * cols
        for c in range(cols):
            pad[base + c] = blocked[src + c]
        pad[base + cols] = BLOCKED
        pad[base + cols + 1] = BLOCKED
    for i in range((rows + 1) * w, n_all):
        pad[i] = BLOCKED
    g[:n_all] = COST_INF
    offs = np.array([-w, w, -1, 1, -w - 1, -w + 1, w - 1, w + 1], dtype=np.int64)
    drs = np.array([-1, 1, 0, 0, -1, -1, 1, 1], dtype=np.int64)
    dcs = np.array([0, 0, -1, 1, -1, 1, -1, 1], dtype=np.int64)
    cst = np.array([UNIT, UNIT, UNIT, UNIT, DIAG, DIAG, DIAG, DIAG], dtype=np.int64)
    head = np.full(_N_BUCKETS, -1, dtype=np.int32)
    cap = len(e_node)
    s = (start // cols + 1) * w + start % cols + 1
    t = (goal // cols + 1) * w + goal % cols + 1
    gr = t // w
    gc = t - gr * w
    inv_w = 1.0 / w
    a = abs(s // w - gr)
    b = abs(s % w - gc)
    g[s] = 0
    cur = (max(a, b) * UNIT + min(a, b) * _OCT) >> _BUCKET_SHIFT
    e_node[0] = s
    e_next[0] = -1
    head[cur & (_N_BUCKETS - 1)] = 0
    ne = 1
    live = 1
    expansions = 0
    while live > 0:
        hb = cur & (_N_BUCKETS - 1)
        e = head[hb]
        if e < 0:
            cur += 1
            if (cur << _BUCKET_SHIFT) >= g[t]:
                break  # every open f is >= g(goal): g(goal) is optimal
            continue
        head[hb] = e_next[e]
        live -= 1
        u = e_node[e]
        if pad[u] == CLOSED:
            continue
        gu = g[u]
        ur = int((u + 0.5) * inv_w)  # u // w without an integer division
        uc = u - ur * w
        a = abs(ur - gr)
        b = abs(uc - gc)
        if gu + max(a, b) * UNIT + min(a, b) * _OCT >= g[t]:
            continue  # cannot improve on the goal's g
        pad[u] = CLOSED
        expansions += 1
        if ne + 8 > cap:
            return np.empty(0, dtype=np.int64), -1, expansions
        p = (
            (pad[u - w] != BLOCKED) | (pad[u + w] != BLOCKED) << 1 | (pad[u - 1] != BLOCKED) << 2
            | (pad[u + 1] != BLOCKED) << 3 | (pad[u - w - 1] != BLOCKED) << 4 | (pad[u - w + 1] != BLOCKED) << 5
            | (pad[u + w - 1] != BLOCKED) << 6 | (pad[u + w + 1] != BLOCKED) << 7
        )  # fmt: skip
        m = moves[p]
        while m:
            d = lowbit[m]
            m &= m - 1
            v = u + offs[d]
            gv = gu + cst[d]
            if gv < g[v]:
                g[v] = gv
                pad[v] = FREE  # open (again)
                a = abs(ur + drs[d] - gr)
                b = abs(uc + dcs[d] - gc)
                bb = ((gv + max(a, b) * UNIT + min(a, b) * _OCT) >> _BUCKET_SHIFT) & (_N_BUCKETS - 1)
                e_node[ne] = v
                e_next[ne] = head[bb]
                head[bb] = ne
                ne += 1
                live += 1
    if g[t] >= COST_INF:
        return np.empty(0, dtype=np.int64), 0, expansions
    # walk back from the goal through neighbours whose g plus the step equals g exactly (integers)
    steps = 0
    v = t
    gv = g[t]
    while v != s:
        gv = g[v]
        nxt = -1
        for d in range(8):
            u = v + offs[d]
            if pad[u] == BLOCKED or g[u] >= gv:
                continue
            if d >= 4 and (pad[v + drs[d] * w] == BLOCKED or pad[v + dcs[d]] == BLOCKED):
                continue
            if g[u] + cst[d] == gv:
                nxt = u
                break
        if nxt < 0:  # cannot happen: every reached g is a realised path length
            return np.empty(0, dtype=np.int64), -2, expansions
        e_node[steps] = v
        steps += 1
        v = nxt
    e_node[steps] = s
    path = np.empty(steps + 1, dtype=np.int64)
    for i in range(steps + 1):
        q = e_node[steps - i]
        path[i] = (q // w - 1) * cols + (q % w - 1)
    return path, steps, expansions


# --------------------------------------------------------------------------- public API
class _Workspace:
    """Reusable work arrays of one grid size (a scratch cache, not planner state)."""

    def __init__(self, n_cells: int) -> None:
        self.pad = np.empty(n_cells, dtype=np.uint8)
        self.g = np.empty(n_cells, dtype=np.float64)
        self.parent = np.empty(n_cells, dtype=np.int32)
        self.stack = np.empty(n_cells, dtype=np.int32)
        self.heap = np.empty(2 * 8192, dtype=np.float64)
        self.g_fixed = np.empty(n_cells, dtype=np.int64)
        self.e_node = np.empty(2 * n_cells, dtype=np.int32)
        self.e_next = np.empty(2 * n_cells, dtype=np.int32)


_WORKSPACES: dict[int, _Workspace] = {}


def _workspace(n_cells: int) -> _Workspace:
    ws = _WORKSPACES.get(n_cells)
    if ws is None:
        if len(_WORKSPACES) >= 4:  # a few grid sizes at most; drop the oldest
            _WORKSPACES.pop(next(iter(_WORKSPACES)))
        ws = _WORKSPACES[n_cells] = _Workspace(n_cells)
    return ws


def astar(
    grid: npt.ArrayLike,
    start: tuple[int, int],
    goal: tuple[int, int],
    weights: HeuristicWeights = LINE_WEIGHTS,
    obstacle_distance_cells: npt.NDArray[np.floating] | None = None,
    obstacle_range_cells: float = DEFAULT_OBSTACLE_RANGE_CELLS,
    line: tuple[tuple[float, float], tuple[float, float]] | None = None,
) -> GridPath:
    """Search the 8-connected grid (no corner cutting) from `start` to `goal` (both (row, col)).

    `grid` is a bool mask (True = blocked) or a 0..100 array (>= 50 blocked).
    `obstacle_distance_cells` (cells, clipped at `obstacle_range_cells`) feeds the Wo term and
    is computed from the mask when Wo > 0 and it is not given. `line` gives the two (row, col)
    points of the d_line term and of the line cost (default: start and goal). `cost` is the path's
    g: its length in cells, plus the line cost's penalty when Wc > 0. Raises InvalidCellError /
    GoalInObstacleError for a bad start or goal; an unreachable goal gives found=False.
    """
    blocked = as_blocked(grid)
    s = check_cell(blocked, start, "start")
    t = check_cell(blocked, goal, "goal")
    rows, cols = blocked.shape
    if weights.obstacle > 0:
        if obstacle_distance_cells is None:
            from forestnav.mapping.grid import clipped_distance_cells

            obstacle_distance_cells = clipped_distance_cells(blocked, obstacle_range_cells)
        inv = inverse_obstacle_term(obstacle_distance_cells, obstacle_range_cells).ravel()
    else:
        inv = np.zeros(1, dtype=np.float32)
    (lr0, lc0), (lr1, lc1) = line if line is not None else (s, t)
    flat = np.ascontiguousarray(blocked, dtype=np.uint8).ravel()
    ws = _workspace((rows + 2) * (cols + 2))
    si, ti = s[0] * cols + s[1], t[0] * cols + t[1]
    if weights == EXACT_WEIGHTS:
        while True:
            path, steps, expansions = _exact_kernel(
                flat, rows, cols, si, ti, ws.pad, ws.g_fixed, ws.e_node, ws.e_next, _MOVES, _LOWBIT
            )
            if steps != -1:
                break
            ws.e_node = np.empty(2 * len(ws.e_node), dtype=np.int32)  # entry pool full: grow, search again
            ws.e_next = np.empty(2 * len(ws.e_next), dtype=np.int32)
        if steps == -2:
            raise RuntimeError("astar: path reconstruction failed (internal error)")
        cells = np.column_stack((path // cols, path % cols)).astype(np.int64)
        cost = path_cost(cells) if len(path) else math.inf
        return GridPath(bool(len(path)), cells, cost, int(expansions))
    while True:
        path, cost, expansions = _astar_kernel(
            flat, rows, cols, si, ti,
            float(weights.goal), float(weights.obstacle), float(weights.line), inv,
            float(lr0), float(lc0), float(lr1), float(lc1),
            float(weights.line_cost), float(weights.line_band_cells),
            ws.pad, ws.g, ws.parent, ws.stack, ws.heap,
        )  # fmt: skip
        if cost != -1.0:
            break
        ws.heap = np.empty(2 * len(ws.heap), dtype=np.float64)  # heap full: grow, search again
    cells = np.column_stack((path // cols, path % cols)).astype(np.int64)
    return GridPath(bool(len(path)), cells, float(cost), int(expansions))


def path_cost(cells: npt.ArrayLike) -> float:
    """Length in cells of a cell path: 1 per side step, sqrt(2) per diagonal step."""
    rc = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    if len(rc) < 2:
        return 0.0
    d = np.abs(np.diff(rc, axis=0)).sum(axis=1)
    return float(np.count_nonzero(d == 1) + SQRT2 * np.count_nonzero(d == 2))


def is_valid_path(blocked: npt.NDArray[np.bool_], cells: npt.ArrayLike) -> bool:
    """True when every cell is free, every step is to an 8-neighbour and no diagonal cuts a corner."""
    rc = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    if len(rc) == 0 or blocked[rc[:, 0], rc[:, 1]].any():
        return False
    for (r0, c0), (r1, c1) in itertools.pairwise(rc):
        dr, dc = r1 - r0, c1 - c0
        if max(abs(dr), abs(dc)) != 1:
            return False
        if dr and dc and (blocked[r0, c1] or blocked[r1, c0]):
            return False
    return True


def warm_up() -> None:
    """Compile (or load from numba's cache) the search kernels; call once at start-up."""
    free = np.zeros((6, 6), dtype=bool)
    free[2, 1:5] = True
    astar(free, (0, 0), (5, 5), EXACT_WEIGHTS)
    astar(free, (0, 0), (5, 5), THESIS_WEIGHTS)
    from forestnav.planning import dstar_lite, smoothing

    dstar_lite.warm_up()
    smoothing.warm_up()


# --------------------------------------------------------------------------- metres <-> grid glue
@dataclass(frozen=True, slots=True)
class GridQuery:
    """A planning request translated onto the occupancy grid (see `grid_query`)."""

    blocked: npt.NDArray[np.bool_]
    start_cell: tuple[int, int]
    goal_cell: tuple[int, int]
    goal_xy_m: tuple[float, float]  # where the grid path should end (moved goal, or the goal itself)
    tail_xy_m: tuple[tuple[float, float], ...]  # appended after the grid path (goal beyond the window)
    line_cells: tuple[tuple[float, float], tuple[float, float]]  # the segment, as fractional (row, col)
    start_exact: bool  # the start lies in the start cell (not moved out of an inflated zone)
    note: str


def _frac_cell(grid: OccupancyGrid, x_m: float, y_m: float) -> tuple[float, float]:
    res = grid.resolution_m
    return ((y_m - grid.origin_y_m) / res - 0.5, (x_m - grid.origin_x_m) / res - 0.5)


def grid_query(grid: OccupancyGrid, start_xy: tuple[float, float], segment: Segment) -> GridQuery:
    """Map start and segment end onto free grid cells, moving them as little as needed.

    - a start inside the inflated zone (obstacle seen late) moves to the nearest free cell within
      one inflation radius; farther than that: NoPathError;
    - a goal beyond the rolling window is replaced by the last in-window point of the segment,
      and the real goal is appended after the grid path (unseen space is free);
    - a goal inside an obstacle moves back along the segment to the nearest free point before it
      (thesis §5.2.1 check_goal); none free: GoalInObstacleError.
    """
    blocked = grid.blocked_mask()
    res = grid.resolution_m
    notes: list[str] = []
    sr, sc = grid.world_to_cell(*start_xy)
    if not grid.in_bounds(sr, sc):
        raise NoPathError(f"start ({start_xy[0]:.2f}, {start_xy[1]:.2f}) m lies outside the map window")
    start_exact = True
    if blocked[sr, sc]:
        free = _nearest_free(blocked, (sr, sc), math.ceil(grid.config.inflation_radius_m / res) + 1)
        if free is None:
            raise NoPathError(
                f"start ({start_xy[0]:.2f}, {start_xy[1]:.2f}) m is inside an obstacle's safety zone "
                "with no free cell nearby"
            )
        notes.append(f"start inside an obstacle's safety zone; left it at cell {free}")
        sr, sc = free
        start_exact = False
    gx, gy = segment.x1_m, segment.y1_m
    ax, ay = segment.x0_m, segment.y0_m
    tail: tuple[tuple[float, float], ...] = ()
    n = max(math.ceil(segment.length_m / (0.5 * res)), 1)
    ts = np.linspace(1.0, 0.0, n + 1)  # from the goal back to the segment's start
    pts = np.column_stack((ax + ts * (gx - ax), ay + ts * (gy - ay)))
    if not grid.contains(gx, gy):
        inside = [i for i, (x, y) in enumerate(pts) if grid.contains(float(x), float(y))]
        if not inside:
            raise NoPathError(f"segment to ({gx:.2f}, {gy:.2f}) m does not cross the map window")
        tail = ((gx, gy),)
        pts = pts[inside[0] :]
        gx, gy = float(pts[0, 0]), float(pts[0, 1])
    gr, gc = grid.world_to_cell(gx, gy)
    if blocked[gr, gc]:
        moved = None
        for x, y in pts:
            r, c = grid.world_to_cell(float(x), float(y))
            if grid.in_bounds(r, c) and not blocked[r, c]:
                moved = (float(x), float(y))
                break
        if moved is None:
            raise GoalInObstacleError(
                f"goal ({segment.x1_m:.2f}, {segment.y1_m:.2f}) m is inside an obstacle and no free point "
                "on the line before it"
            )
        d = math.hypot(moved[0] - gx, moved[1] - gy)
        notes.append(
            f"goal ({gx:.2f}, {gy:.2f}) m inside an obstacle; moved {d:.2f} m back along the line "
            f"to ({moved[0]:.2f}, {moved[1]:.2f}) m"
        )
        if tail:
            tail = ()  # the obstacle sits on the line ahead: stop short of it, replan when closer
        gx, gy = moved
        gr, gc = grid.world_to_cell(gx, gy)
    line = (_frac_cell(grid, ax, ay), _frac_cell(grid, segment.x1_m, segment.y1_m))
    return GridQuery(blocked, (sr, sc), (gr, gc), (gx, gy), tail, line, start_exact, "; ".join(notes))


def _nearest_free(blocked: npt.NDArray[np.bool_], cell: tuple[int, int], radius: int) -> tuple[int, int] | None:
    r0, c0 = max(cell[0] - radius, 0), max(cell[1] - radius, 0)
    win = blocked[r0 : cell[0] + radius + 1, c0 : cell[1] + radius + 1]
    free = np.argwhere(~win)
    if len(free) == 0:
        return None
    d2 = (free[:, 0] + r0 - cell[0]) ** 2 + (free[:, 1] + c0 - cell[1]) ** 2
    i = int(np.argmin(d2))
    return (int(free[i, 0] + r0), int(free[i, 1] + c0))


def cells_to_polyline(
    grid: OccupancyGrid,
    query: GridQuery,
    start_xy: tuple[float, float],
    result: GridPath,
    tolerance_cells: float,
) -> list[tuple[float, float]]:
    """Smooth a grid path with round_edges and return it in local metres, start to goal."""
    from forestnav.planning.smoothing import round_edges

    kept = round_edges(result.cells, tolerance_cells, query.blocked)
    xy = grid.cells_to_world(kept)
    out = [(float(x), float(y)) for x, y in xy]
    if query.start_exact:
        out[0] = (float(start_xy[0]), float(start_xy[1]))
    else:
        out.insert(0, (float(start_xy[0]), float(start_xy[1])))
    if len(out) >= 2:
        out[-1] = query.goal_xy_m  # inside the goal cell, so the last chord stays in free cells
    else:
        out.append(query.goal_xy_m)
    out.extend(query.tail_xy_m)
    return out


class AStarPlanner:
    """`astar` planner: A* on the occupancy grid, then round_edges (§5.2.2.1); by default the line
    cost (`LINE_WEIGHTS`), or the thesis's heuristic weights (`THESIS_WEIGHTS`), or any `HeuristicWeights`."""

    def __init__(
        self,
        weights: HeuristicWeights = LINE_WEIGHTS,
        smoothing_tolerance_cells: float = 2.0,
    ) -> None:
        self.weights = weights
        self.smoothing_tolerance_cells = smoothing_tolerance_cells
        self.last_note = ""
        self.last_result: GridPath | None = None

    def reset(self) -> None:
        self.last_note = ""
        self.last_result = None

    def plan(self, start_xy: tuple[float, float], segment: Segment, world_map: Any) -> list[tuple[float, float]]:
        """Polyline (local metres) from start_xy to the segment's end round what the grid holds."""
        if world_map is None:
            self.last_note = ""
            return [(float(start_xy[0]), float(start_xy[1])), (segment.x1_m, segment.y1_m)]
        grid: OccupancyGrid = world_map
        q = grid_query(grid, start_xy, segment)
        self.last_note = q.note
        cfg = grid.config
        range_cells = cfg.obstacle_range_m / cfg.resolution_m
        dist = grid.obstacle_distance_m() / np.float32(cfg.resolution_m) if self.weights.obstacle > 0 else None
        result = astar(q.blocked, q.start_cell, q.goal_cell, self.weights, dist, range_cells, q.line_cells)
        self.last_result = result
        if not result.found:
            raise NoPathError(
                f"no path from ({start_xy[0]:.2f}, {start_xy[1]:.2f}) m to ({q.goal_xy_m[0]:.2f}, "
                f"{q.goal_xy_m[1]:.2f}) m: obstacles close every way round"
            )
        return cells_to_polyline(grid, q, start_xy, result, self.smoothing_tolerance_cells)
