"""D* Lite: incremental shortest paths on the 8-connected occupancy grid.

Source: S. Koenig & M. Likhachev (2002), "D* Lite", AAAI-02, Figure 4 (the optimized version:
backward search from the goal, key modifier km, lazy key updates on pop, rhs(s) recomputed
after a raise only when it was c(s, u) + g_old(u), rhs(u) of a raised u kept as it is). The
raise test reads s's successor byte instead (is u the successor rhs(s) came from): the same
recomputations but the ties through another successor, whose rhs keeps its value anyway.

Cost model identical to `forestnav.planning.astar` with weights (1, 0, 0): side steps 1,
diagonal steps sqrt(2) (held as exact fixed-point integers), blocked cells cannot be entered, no
corner cutting. Heuristic: the octile distance from the current start (consistent for this cost
model), so the returned cost is the optimal one after any sequence of cell changes and start moves.

The line cost of `astar`'s default weight set (`LINE_WEIGHTS`: a step charged for its distance from the
reference line) is not charged here, and `dstar_lite` stays the exact shortest path. The repair itself
would not stand in the way (the line is fixed for a goal, and a new goal starts a new search), but its
exactness would cost more than the repair saves: the raise test rhs(s) == c(s, u) + g_old(u) and the stop
test are exact because every cost is a sum of two integer constants; a line cost is a float per edge,
which would have to be rounded to fixed point from the pair's lower-index cell (so that c(u, v) == c(v, u)
bit for bit) at each of the places the kernels relax an edge, turning a table lookup into a few float
operations and a rounding per successor of every vertex repaired or expanded. The planner's role is also
the exact-length peer of `astar` (1, 0, 0), checked cost for cost in the benchmark's replanning study. A
profile that wants detours that return to the line selects `astar` (its default set); benchmarks/detours.py
shows the difference (on the forest pass, this planner's shortest path stays off the line about as long
as the thesis's weights).

A cell that changes state alters the edges of the 3 x 3 block around it (its own edges and
the diagonals that pass beside it), so after a change every vertex of the union of those blocks
gets its rhs recomputed from its successors (once, however many of the changed cells it borders)
before the search resumes. `update_cells` takes the changed cells as a map reports them;
`set_blocked` finds them by diffing a whole mask against the state.

The search state lives in flat numpy arrays worked on by numba kernels (`cache=True`); the
class only holds them, since keeping that state between calls is the whole point. Layout, chosen
for few cache lines per expansion: g and rhs of a vertex side by side in one int64 array, a
blocked byte per cell, a byte per cell naming the successor its rhs came from (so the path is
read by following one byte a step), a heap position per cell, and the queue a 4-ary heap whose
entries (k1, k2, vertex) are three consecutive int64. The legal moves of a cell come from one
256-entry table on its neighbours' blocked bits, as in `astar`. One kernel call per `plan()` runs
ComputeShortestPath and writes the path's rows and columns; one per `update_cells` validates,
applies and repairs; start, goal, km and the queue size live in a small int64 array the kernels
update, so the Python side of a call is a few lines (on a cold cache each Python step is costly).

Cost of a repair: D* Lite rewrites the g (goal distance) of every vertex whose distance changed
and whose key is below the start's, so an obstacle near the tractor is cheap (few vertices route
through it) and one near the goal is not (most of the start's side of the search routes through
it): see benchmark (c), which reports both.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numba
import numpy as np
import numpy.typing as npt

from forestnav.core.errors import NoPathError
from forestnav.core.types import Segment
from forestnav.planning.astar import (
    COST_INF,
    DIAG,
    SQRT2,
    UNIT,
    GridPath,
    _move_tables,
    as_blocked,
    cells_to_polyline,
    check_cell,
    grid_query,
    pad_grid,
)

if TYPE_CHECKING:
    from forestnav.mapping.grid import OccupancyGrid

# Costs are the fixed-point integers of `astar` (side step UNIT = 2**40, diagonal DIAG = round(sqrt(2)
# * UNIT)): sums are exact, so the tests the algorithm relies on - rhs(s) == c(s, u) + g_old(u) when
# a vertex is raised, TopKey < CalculateKey(start) to stop - are exact too, where float sums of the
# same route in another order differ in the last bit and needed an epsilon. See `astar` for the range
# over which the order of two costs is exact (paths of up to ~6e5 steps).
_INF = COST_INF
_OCT = DIAG - UNIT

# Neighbour order N, S, W, E, NW, NE, SW, SE (as `astar`). Arrays, not tuples: numba indexes a tuple
# by a run-time value through a jump table.
_DR = np.array([-1, 1, 0, 0, -1, -1, 1, 1], dtype=np.int64)
_DC = np.array([0, 0, -1, 1, -1, 1, -1, 1], dtype=np.int64)
_CST = np.array([UNIT] * 4 + [DIAG] * 4, dtype=np.int64)
_OPP = np.array([1, 0, 3, 2, 7, 6, 5, 4], dtype=np.uint8)  # the direction back along d


def _moves_by_blocked_bits() -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.uint8]]:
    """`astar`'s legal-move table re-indexed by the neighbours' blocked bits (saves an invert per lookup)."""
    moves, lowbit = _move_tables()
    return moves[255 - np.arange(256)].copy(), lowbit


# Module constants: numba freezes global arrays into the compiled (and cached) code.
_MOVES_B, _LOWBIT = _moves_by_blocked_bits()

# _plan_kernel status codes
_FOUND, _NO_PATH, _GROW = 0, 1, 2
# Slots of the int64 `meta` array the kernels share with the class: everything a call needs besides the
# big arrays, so that a call passes five arrays and the Python side does almost nothing (at ~10 us a
# call on a cold cache, the Python and dispatch overhead is a good part of a small repair).
_M_SIZE, _M_KM, _M_LAST, _M_START, _M_GOAL, _M_ROWS, _M_COLS = range(7)


@numba.njit(cache=True, nogil=True, inline="always")
def _blocked_bits(pad: npt.NDArray[np.uint8], u: int, w: int) -> int:
    """Blocked bits of u's 8 neighbours in `astar`'s order (pad holds 0/1 here)."""
    return (
        pad[u - w] + 2 * pad[u + w] + 4 * pad[u - 1] + 8 * pad[u + 1]
        + 16 * pad[u - w - 1] + 32 * pad[u - w + 1] + 64 * pad[u + w - 1] + 128 * pad[u + w + 1]
    )  # fmt: skip


@numba.njit(cache=True, nogil=True, inline="always")
def _offsets(w: int) -> npt.NDArray[np.int64]:
    return np.array([-w, w, -1, 1, -w - 1, -w + 1, w - 1, w + 1], dtype=np.int64)


@numba.njit(cache=True, nogil=True, inline="always")
def _h(u: int, sr: int, sc: int, w: int, inv_w: float) -> int:
    """Octile distance from the start (row sr, col sc of the padded grid) to padded index u, in cost units.

    Row by a float multiply: a 64-bit integer division costs tens of cycles; (u + 0.5) / w stays
    >= 0.5 / w away from an integer, far above rounding.
    """
    ur = int((u + 0.5) * inv_w)
    dr = abs(ur - sr)
    dc = abs(u - ur * w - sc)
    if dr > dc:
        return dr * UNIT + dc * _OCT
    return dc * UNIT + dr * _OCT


@numba.njit(cache=True, nogil=True, inline="always")
def _sync_km(meta: npt.NDArray[np.int64], w: int) -> None:
    """km += h(s_last, s_start) when the start moved since the last call (Figure 4's km update)."""
    last = meta[_M_LAST]
    start = meta[_M_START]
    if last != start:
        dr = abs(last // w - start // w)
        dc = abs(last % w - start % w)
        meta[_M_KM] += max(dr, dc) * UNIT + min(dr, dc) * _OCT
        meta[_M_LAST] = start


@numba.njit(cache=True, nogil=True, inline="always")
def _sift_up(hp: npt.NDArray[np.int64], pos: npt.NDArray[np.int32], i: int, a: int, b: int, u: int) -> None:
    """Place entry (a, b, u) at slot i or above (4-ary heap, keys compared lexicographically)."""
    while i > 0:
        p = (i - 1) >> 2
        pa = hp[3 * p]
        pb = hp[3 * p + 1]
        if a < pa or (a == pa and b < pb):
            q = hp[3 * p + 2]
            hp[3 * i] = pa
            hp[3 * i + 1] = pb
            hp[3 * i + 2] = q
            pos[q] = i
            i = p
        else:
            break
    hp[3 * i] = a
    hp[3 * i + 1] = b
    hp[3 * i + 2] = u
    pos[u] = i


@numba.njit(cache=True, nogil=True, inline="always")
def _lt(a1: int, a2: int, b1: int, b2: int) -> bool:
    # (a1, a2) < (b1, b2) lexicographically, with non-short-circuit operators so it compiles to flags, not branches
    return (a1 < b1) | ((a1 == b1) & (a2 < b2))


@numba.njit(cache=True, nogil=True, inline="always")
def _sift_down(hp: npt.NDArray[np.int64], pos: npt.NDArray[np.int32], i: int, n: int, a: int, b: int,
               u: int) -> None:  # fmt: skip
    """Place entry (a, b, u) at slot i or below in a heap of n entries.

    The smallest of four children by a two-round tournament of selects: which child wins is
    unpredictable, and a mispredicted branch per comparison cost more than the comparisons.
    """
    while True:
        c = 4 * i + 1
        if c + 3 < n:
            a0 = hp[3 * c]
            b0 = hp[3 * c + 1]
            a1 = hp[3 * c + 3]
            b1 = hp[3 * c + 4]
            a2 = hp[3 * c + 6]
            b2 = hp[3 * c + 7]
            a3 = hp[3 * c + 9]
            b3 = hp[3 * c + 10]
            x = _lt(a1, b1, a0, b0)
            ia = c + 1 if x else c
            pa = a1 if x else a0
            pb = b1 if x else b0
            y = _lt(a3, b3, a2, b2)
            ib = c + 3 if y else c + 2
            qa = a3 if y else a2
            qb = b3 if y else b2
            z = _lt(qa, qb, pa, pb)
            bc = ib if z else ia
            ba = qa if z else pa
            bb = qb if z else pb
        elif c < n:
            bc = c
            ba = hp[3 * c]
            bb = hp[3 * c + 1]
            for j in range(c + 1, n):
                ja = hp[3 * j]
                jb = hp[3 * j + 1]
                if _lt(ja, jb, ba, bb):
                    bc = j
                    ba = ja
                    bb = jb
        else:
            break
        if not _lt(ba, bb, a, b):
            break
        q = hp[3 * bc + 2]
        hp[3 * i] = ba
        hp[3 * i + 1] = bb
        hp[3 * i + 2] = q
        pos[q] = i
        i = bc
    hp[3 * i] = a
    hp[3 * i + 1] = b
    hp[3 * i + 2] = u
    pos[u] = i


@numba.njit(cache=True, nogil=True, inline="always")
def _heap_remove(hp: npt.NDArray[np.int64], pos: npt.NDArray[np.int32], n: int, u: int) -> int:
    """Remove queued vertex u; returns the new size."""
    i = pos[u]
    pos[u] = -1
    n -= 1
    if i == n:
        return n
    a = hp[3 * n]
    b = hp[3 * n + 1]
    q = hp[3 * n + 2]
    p = (i - 1) >> 2
    if i > 0 and (a < hp[3 * p] or (a == hp[3 * p] and b < hp[3 * p + 1])):
        _sift_up(hp, pos, i, a, b, q)
    else:
        _sift_down(hp, pos, i, n, a, b, q)
    return n


@numba.njit(cache=True, nogil=True, inline="always")
def _update_vertex(hp: npt.NDArray[np.int64], pos: npt.NDArray[np.int32], n: int, s: int, gs: int, rs: int,
                   sr: int, sc: int, km: int, w: int, inv_w: float) -> int:  # fmt: skip
    """UpdateVertex of Figure 4 for s with g = gs, rhs = rs; returns the new queue size."""
    p = pos[s]
    if gs != rs:
        m = min(gs, rs)
        a = m + _h(s, sr, sc, w, inv_w) + km
        if p < 0:
            _sift_up(hp, pos, n, a, m, s)
            return n + 1
        if a < hp[3 * p] or (a == hp[3 * p] and m < hp[3 * p + 1]):
            _sift_up(hp, pos, p, a, m, s)
        else:
            _sift_down(hp, pos, p, n, a, m, s)
        return n
    if p >= 0:
        return _heap_remove(hp, pos, n, s)
    return n


@numba.njit(cache=True, nogil=True, inline="always")
def _best_succ(pad: npt.NDArray[np.uint8], gr: npt.NDArray[np.int64], s: int, w: int,
               offs: npt.NDArray[np.int64]) -> tuple[int, int]:  # fmt: skip
    """min over the successors s' of c(s, s') + g(s') (the rhs of a free vertex s), and the direction of s'."""
    best = _INF
    bd = 0
    m = _MOVES_B[_blocked_bits(pad, s, w)]
    while m:
        d = _LOWBIT[m]
        m &= m - 1
        x = gr[2 * (s + offs[d])] + _CST[d]
        if x < best:
            best = x
            bd = d
    return best, bd


@numba.njit(cache=True, nogil=True)
def _plan_kernel(pad: npt.NDArray[np.uint8], gr: npt.NDArray[np.int64], nx: npt.NDArray[np.uint8],
                 pos: npt.NDArray[np.int32], hp: npt.NDArray[np.int64],
                 meta: npt.NDArray[np.int64]) -> tuple[npt.NDArray[np.int64], int, int, int, int]:  # fmt: skip
    """ComputeShortestPath of Figure 4 (Koenig & Likhachev 2002), then the path from the start.

    gr holds g(u) at 2u and rhs(u) at 2u + 1, nx(u) the direction of the successor rhs(u) came from;
    the queue hp has meta[_M_SIZE] entries. Returns (cells (K, 2)
    [row, col], side steps, diagonal steps, expansions, status): status _GROW when the queue array
    may overflow before the next expansion (the caller grows it and calls again; the search state is
    consistent between expansions), _NO_PATH when the start cannot reach the goal.
    """
    n_all = len(pad)
    cap = len(hp) // 3
    w = meta[_M_COLS] + 2
    _sync_km(meta, w)
    km = meta[_M_KM]
    start = meta[_M_START]
    goal = meta[_M_GOAL]
    inv_w = 1.0 / w
    sr = int((start + 0.5) * inv_w)
    sc = start - sr * w
    offs = _offsets(w)
    none = np.empty((0, 2), dtype=np.int64)
    if pad[start]:
        return none, 0, 0, 0, _NO_PATH
    n = meta[_M_SIZE]
    expansions = 0
    while n > 0:
        g_s = gr[2 * start]
        r_s = gr[2 * start + 1]
        m_s = min(g_s, r_s)
        t1 = hp[0]
        t2 = hp[1]
        # exact integer keys: the paper's strict test TopKey < CalculateKey(start), or start underconsistent
        if not (t1 < m_s + km or (t1 == m_s + km and t2 < m_s) or r_s > g_s):
            break
        if n + 8 > cap and cap < n_all:  # an expansion inserts at most its 8 neighbours
            meta[_M_SIZE] = n
            return none, 0, 0, expansions, _GROW
        u = hp[2]
        gu = gr[2 * u]
        ru = gr[2 * u + 1]
        mu = min(gu, ru)
        k1 = mu + _h(u, sr, sc, w, inv_w) + km
        if t1 < k1 or (t1 == k1 and t2 < mu):
            _sift_down(hp, pos, 0, n, k1, mu, u)  # stale key (start moved since it was queued): requeue
            continue
        expansions += 1
        if gu > ru:  # overconsistent: settle g, then lower the rhs of the predecessors through u
            gr[2 * u] = ru
            n = _heap_remove(hp, pos, n, u)
            if pad[u]:
                continue  # only a blocked goal (rhs fixed at 0) gets here: it has no edges
            m = _MOVES_B[_blocked_bits(pad, u, w)]
            while m:
                d = _LOWBIT[m]
                m &= m - 1
                s = u + offs[d]
                v = ru + _CST[d]
                if s == goal or v >= gr[2 * s + 1]:
                    continue
                gr[2 * s + 1] = v
                nx[s] = _OPP[d]
                g_s = gr[2 * s]
                if g_s < v:
                    continue  # still underconsistent with the same key: already queued
                n = _update_vertex(hp, pos, n, s, g_s, v, sr, sc, km, w, inv_w)
        else:  # underconsistent: raise g to inf; rhs(u) does not depend on g(u) and stays
            gr[2 * u] = _INF
            if ru >= _INF:
                n = _heap_remove(hp, pos, n, u)
            else:
                _sift_down(hp, pos, 0, n, ru + _h(u, sr, sc, w, inv_w) + km, ru, u)  # u is the top; its key rose
            if pad[u]:
                continue  # a blocked vertex has no edges: no rhs was c(s, u) + g_old
            m = _MOVES_B[_blocked_bits(pad, u, w)]
            while m:
                d = _LOWBIT[m]
                m &= m - 1
                s = u + offs[d]
                if nx[s] != _OPP[d] or s == goal:
                    continue  # Figure 4: only a predecessor whose rhs came through u is recomputed (below)
                r, nd = _best_succ(pad, gr, s, w, offs)
                gr[2 * s + 1] = r
                nx[s] = nd
                n = _update_vertex(hp, pos, n, s, gr[2 * s], r, sr, sc, km, w, inv_w)
    meta[_M_SIZE] = n
    r_s = gr[2 * start + 1] if start != goal else 0
    if r_s >= _INF:
        return none, 0, 0, expansions, _NO_PATH
    cap_len = min(n_all, r_s // UNIT + 2)
    out = np.empty((cap_len, 2), dtype=np.int64)
    # Path: follow nx, the successor each rhs came from. rhs(s) = c(s, nx(s)) + g(nx(s)) holds at all
    # times (every write of an rhs writes nx), so this is the argmin chain of the paper, one byte load a
    # step instead of eight g loads. Checked: its exact cost must be rhs(start), else the scan below.
    r = sr - 1
    c = sc - 1
    out[0, 0] = r
    out[0, 1] = c
    k = 1
    n_diag = 0
    total = 0
    u = start
    while u != goal and k < cap_len:
        d = nx[u]
        total += _CST[d]
        u += offs[d]
        r += _DR[d]
        c += _DC[d]
        out[k, 0] = r
        out[k, 1] = c
        k += 1
        n_diag += d >= 4
    if u == goal and total == r_s:
        return out[:k], k - 1 - n_diag, n_diag, expansions, _FOUND
    # Fallback (not expected to run): from each vertex step to a successor s' with c(s, s') + g(s') = rhs(s)
    # (rhs is kept equal to that minimum at all times, so any match is an argmin). The previous
    # direction is tried first: paths mostly run straight, so the branch is predictable and the CPU runs
    # ahead along the path instead of waiting on each step's loads.
    r = sr - 1
    c = sc - 1
    out[0, 0] = r
    out[0, 1] = c
    k = 1
    n_diag = 0
    u = start
    bd = -1
    while u != goal:
        if k >= cap_len:
            return none, 0, 0, expansions, _NO_PATH  # cannot happen: g-values along the path decrease
        target = gr[2 * u + 1]
        pd = bd
        v = u + offs[pd]
        if not (
            pd >= 0 and gr[2 * v] + _CST[pd] == target and pad[v] == 0
            and (pd < 4 or (pad[u + _DR[pd] * w] == 0 and pad[u + _DC[pd]] == 0))
        ):  # fmt: skip
            m = _MOVES_B[_blocked_bits(pad, u, w)]
            best = _INF
            bd = -1
            while m:
                d = _LOWBIT[m]
                m &= m - 1
                x = gr[2 * (u + offs[d])] + _CST[d]
                if x < best:
                    best = x
                    bd = d
                    if x == target:
                        break
            if bd < 0 or best >= _INF:
                return none, 0, 0, expansions, _NO_PATH
        u += offs[bd]
        r += _DR[bd]
        c += _DC[bd]
        out[k, 0] = r
        out[k, 1] = c
        k += 1
        if bd >= 4:
            n_diag += 1
    return out[:k], k - 1 - n_diag, n_diag, expansions, _FOUND


@numba.njit(cache=True, nogil=True)
def _apply_kernel(pad: npt.NDArray[np.uint8], gr: npt.NDArray[np.int64], nx: npt.NDArray[np.uint8],
                  pos: npt.NDArray[np.int32], hp: npt.NDArray[np.int64], meta: npt.NDArray[np.int64],
                  cells: npt.NDArray[np.int64], vals: npt.NDArray[np.uint8]) -> int:  # fmt: skip
    """Set cells (K, 2) [row, col] to vals (K, or 1 for all) and repair the rhs around them.

    Returns how many cells changed; -1 when a cell lies outside the grid, -2 when the queue array
    may be too small for the repair (nothing done in either case). The vertices to repair are the
    union of the 3 x 3 blocks round the changed cells, each once (marked with bit 1 of its pad byte
    while the list is built).
    """
    rows = meta[_M_ROWS]
    cols = meta[_M_COLS]
    w = cols + 2
    k = cells.shape[0]
    for i in range(k):
        if not (0 <= cells[i, 0] < rows and 0 <= cells[i, 1] < cols):
            return -1
    n = meta[_M_SIZE]
    if n + 9 * k > len(hp) // 3 and len(hp) // 3 < len(pad):
        return -2
    _sync_km(meta, w)  # keys queued from here on use the current start
    km = meta[_M_KM]
    start = meta[_M_START]
    goal = meta[_M_GOAL]
    inv_w = 1.0 / w
    sr = int((start + 0.5) * inv_w)
    sc = start - sr * w
    offs = _offsets(w)
    one = len(vals) == 1
    changed = np.empty(k, dtype=np.int64)
    nc = 0
    for i in range(k):
        u = (cells[i, 0] + 1) * w + cells[i, 1] + 1
        v = 1 if vals[0 if one else i] else 0
        if pad[u] != v:
            pad[u] = v
            changed[nc] = u
            nc += 1
    if nc == 0:
        return 0
    touched = np.empty(9 * nc, dtype=np.int64)
    nt = 0
    for i in range(nc):
        c = changed[i]
        for dr in (-w, 0, w):
            for dc in (-1, 0, 1):
                u = c + dr + dc
                if pad[u] < 2:
                    pad[u] |= 2
                    touched[nt] = u
                    nt += 1
    for i in range(nt):
        pad[touched[i]] &= 1
    for i in range(nt):
        u = touched[i]
        if u == goal:
            continue
        if pad[u]:
            r = _INF
        else:
            r, nx[u] = _best_succ(pad, gr, u, w, offs)  # nx too when rhs keeps its value through another cell
        if r != gr[2 * u + 1]:
            gr[2 * u + 1] = r
            n = _update_vertex(hp, pos, n, u, gr[2 * u], r, sr, sc, km, w, inv_w)
    meta[_M_SIZE] = n
    return nc


@numba.njit(cache=True, nogil=True)
def _diff_kernel(pad: npt.NDArray[np.uint8], blocked: npt.NDArray[np.uint8], rows: int,
                 cols: int) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.uint8]]:  # fmt: skip
    """Cells (K, 2) [row, col] where a flat 0/1 mask differs from the state, and their new values.

    A first pass counts the differences per row (a branch-free sum the compiler vectorizes); only
    rows with a difference are scanned cell by cell.
    """
    w = cols + 2
    per_row = np.zeros(rows, dtype=np.int64)
    total = 0
    for r in range(rows):
        base = (r + 1) * w + 1
        src = r * cols
        cnt = 0
        for c in range(cols):
            cnt += pad[base + c] ^ blocked[src + c]
        per_row[r] = cnt
        total += cnt
    out = np.empty((total, 2), dtype=np.int64)
    vals = np.empty(total, dtype=np.uint8)
    n = 0
    for r in range(rows):
        if per_row[r] == 0:
            continue
        base = (r + 1) * w + 1
        src = r * cols
        for c in range(cols):
            b = blocked[src + c]
            if pad[base + c] != b:
                out[n, 0] = r
                out[n, 1] = c
                vals[n] = b
                n += 1
    return out, vals


_ONE = np.ones(1, dtype=np.uint8)
_ZERO = np.zeros(1, dtype=np.uint8)


class DStarLite:
    """Incremental planner on a fixed-size grid (Koenig & Likhachev 2002, optimized D* Lite).

    Construct with the blocked mask (True = blocked, or a 0..100 array, >= 50 blocked), the
    start and the goal as (row, col); call `plan()`; after the tractor moves call `move_start`,
    after the map changes call `update_cells` (the changed cells, as a map reports them) or
    `set_blocked` (a whole new mask, diffed against the state), then `plan()` again.
    """

    def __init__(self, grid: npt.ArrayLike, start: tuple[int, int], goal: tuple[int, int]) -> None:
        blocked = as_blocked(grid)
        check_cell(blocked, goal, "goal")
        if not (0 <= start[0] < blocked.shape[0] and 0 <= start[1] < blocked.shape[1]):
            check_cell(blocked, start, "start")
        self.rows, self.cols = blocked.shape
        self._w = self.cols + 2
        self._n = n = (self.rows + 2) * self._w
        self._pad = pad_grid(np.ascontiguousarray(blocked, dtype=np.uint8).ravel(), self.rows, self.cols)
        self._gr = np.full(2 * n, _INF, dtype=np.int64)  # g(u) at 2u, rhs(u) at 2u + 1
        self._nx = np.zeros(n, dtype=np.uint8)  # direction of the successor rhs(u) came from
        self._pos = np.full(n, -1, dtype=np.int32)  # heap slot of u, -1 when not queued
        self._heap = np.empty(3 * min(n, 4096), dtype=np.int64)  # (k1, k2, u) per slot; grown on demand
        g, s = self._index(goal), self._index(start)
        self._meta = np.array([1, 0, s, s, g, self.rows, self.cols], dtype=np.int64)  # see _M_*; km = 0
        self._gr[2 * g + 1] = 0
        self._heap[:3] = (self._octile(s, g), 0, g)  # the goal's key (h(start, goal), 0)
        self._pos[g] = 0
        self.total_expansions = 0

    def _index(self, cell: tuple[int, int]) -> int:
        return (int(cell[0]) + 1) * self._w + int(cell[1]) + 1

    def _cell(self, idx: int) -> tuple[int, int]:
        return (idx // self._w - 1, idx % self._w - 1)

    def _octile(self, a: int, b: int) -> int:
        """Octile distance between padded indices, in cost units (the kernels' _h, in Python ints)."""
        ar, ac = divmod(a, self._w)
        br, bc = divmod(b, self._w)
        dr, dc = abs(ar - br), abs(ac - bc)
        return max(dr, dc) * UNIT + min(dr, dc) * _OCT

    def _grow(self, extra: int) -> None:
        """Enlarge the queue array to hold `extra` more entries (never more than one per vertex)."""
        size = int(self._meta[_M_SIZE])
        cap = len(self._heap) // 3
        new = np.empty(3 * min(self._n, max(size + extra, 2 * cap)), dtype=np.int64)
        new[: 3 * size] = self._heap[: 3 * size]
        self._heap = new

    @property
    def km(self) -> float:
        """The key modifier of the paper, in cells."""
        return int(self._meta[_M_KM]) / UNIT

    @property
    def start(self) -> tuple[int, int]:
        return self._cell(int(self._meta[_M_START]))

    @property
    def goal(self) -> tuple[int, int]:
        return self._cell(int(self._meta[_M_GOAL]))

    def blocked_mask(self) -> npt.NDArray[np.bool_]:
        return self._pad.reshape(self.rows + 2, self._w)[1:-1, 1:-1].astype(bool)

    def move_start(self, cell: tuple[int, int]) -> None:
        """The tractor is now at `cell`; keys stay valid through the km offset (added on the next call)."""
        r, c = int(cell[0]), int(cell[1])
        if not (0 <= r < self.rows and 0 <= c < self.cols):
            check_cell(self.blocked_mask(), (r, c), "start")
        self._meta[_M_START] = self._index((r, c))

    def _apply(self, rc: npt.NDArray[np.int64], vals: npt.NDArray[np.uint8]) -> int:
        while True:
            changed = int(_apply_kernel(self._pad, self._gr, self._nx, self._pos, self._heap, self._meta, rc, vals))
            if changed != -2:
                return changed
            self._grow(9 * len(rc))

    def update_cells(self, cells: npt.ArrayLike, blocked: npt.ArrayLike) -> int:
        """Set cells (K, 2) [row, col] to blocked/free (one value, or K); returns how many actually changed."""
        rc = np.ascontiguousarray(cells, dtype=np.int64)
        if rc.ndim != 2 or rc.shape[1] != 2:
            rc = rc.reshape(-1, 2)
        if blocked is True or blocked is False:  # the common call, without building an array
            vals = _ONE if blocked else _ZERO
        else:
            v = np.asarray(blocked)
            if v.ndim == 0:
                vals = _ONE if v else _ZERO
            else:
                vals = (v.reshape(-1) != 0).view(np.uint8)
                if len(vals) != len(rc) and len(vals) != 1:
                    raise ValueError(f"update_cells: {len(vals)} values for {len(rc)} cells")
        if len(rc) == 0:
            return 0
        changed = self._apply(rc, vals)
        if changed < 0:
            raise ValueError("update_cells: a cell lies outside the grid")
        return changed

    def set_blocked(self, grid: npt.ArrayLike) -> int:
        """Replace the whole mask; only the cells that differ are processed."""
        new = as_blocked(grid)
        if new.shape != (self.rows, self.cols):
            raise ValueError(f"set_blocked: shape {new.shape} != {(self.rows, self.cols)}")
        flat = np.ascontiguousarray(new).ravel().view(np.uint8)  # bool -> uint8 without a copy
        rc, vals = _diff_kernel(self._pad, flat, self.rows, self.cols)
        if len(rc) == 0:
            return 0
        return self._apply(rc, vals)

    def plan(self) -> GridPath:
        """Bring the search up to date and return the current shortest path from the start."""
        expansions = 0
        while True:
            cells, n_side, n_diag, exp, status = _plan_kernel(
                self._pad, self._gr, self._nx, self._pos, self._heap, self._meta
            )
            expansions += exp
            if status != _GROW:
                break
            self._grow(len(self._heap) // 3)  # double the queue array, then resume the search
        self.total_expansions += expansions
        if status != _FOUND:
            return GridPath(False, cells, math.inf, expansions)
        return GridPath(True, cells, float(n_side + SQRT2 * n_diag), expansions)  # as astar.path_cost sums it


def warm_up() -> None:
    """Compile (or load from numba's cache) the D* Lite kernels."""
    free = np.zeros((6, 6), dtype=bool)
    ds = DStarLite(free, (0, 0), (5, 5))
    ds.plan()
    ds.move_start((1, 1))
    ds.update_cells([[2, 2], [3, 3]], [True, True])
    ds.plan()
    ds.update_cells([[2, 2]], False)
    ds.plan()
    free[3, 3] = True
    ds.set_blocked(free)  # the diff kernel, the path the navigator's planner takes
    ds.plan()


class DStarLitePlanner:
    """`dstar_lite` planner: keeps one D* Lite search per goal and map window and repairs it.

    Each call diffs the grid's blocked mask against the last one and moves the start, so a
    replan after a new detection costs a fraction of a fresh search; a new goal, or a shift
    of the rolling window, starts a new search. Paths are smoothed with round_edges.
    """

    def __init__(self, smoothing_tolerance_cells: float = 2.0) -> None:
        self.smoothing_tolerance_cells = smoothing_tolerance_cells
        self.last_note = ""
        self.last_result: GridPath | None = None
        self._search: DStarLite | None = None
        self._key: tuple[float, float, tuple[int, int], tuple[int, int]] | None = None

    def reset(self) -> None:
        self._search = None
        self._key = None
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
        key = (grid.origin_x_m, grid.origin_y_m, grid.shape, q.goal_cell)
        if self._search is None or key != self._key:
            self._search = DStarLite(q.blocked, q.start_cell, q.goal_cell)
            self._key = key
        else:
            self._search.move_start(q.start_cell)
            self._search.set_blocked(q.blocked)
        result = self._search.plan()
        self.last_result = result
        if not result.found:
            raise NoPathError(
                f"no path from ({start_xy[0]:.2f}, {start_xy[1]:.2f}) m to ({q.goal_xy_m[0]:.2f}, "
                f"{q.goal_xy_m[1]:.2f}) m: obstacles close every way round"
            )
        return cells_to_polyline(grid, q, start_xy, result, self.smoothing_tolerance_cells)
