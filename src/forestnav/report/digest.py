"""One pass over a record into what the report draws, in memory that does not grow with the record.

`digest_record` reads the record chunk by chunk (forestnav.record.reader.RecordStream) and keeps, per
figure, decimated series of at most a few thousand points (`Envelope`: the minimum and the maximum of
each bucket of ticks, so a spike survives; `Thinned`: every k-th point of a path), running cross-track
indices (`Indices`), run-length bands of the safety states (`Bands`) and the map at the end.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from forestnav.core.progress import Progress
from forestnav.record import sink as S
from forestnav.record.reader import CHUNK_TICKS, DECODED_TOPICS, Chunk, GridSnapshot, RecordStream
from forestnav.record.writer import RecordError

FloatArray = npt.NDArray[np.float64]
MAX_BUCKETS = 1500  # per time series: a figure about 1000 px wide shows no more
MAX_PATH_POINTS = 4000  # per path on a map
MAX_GOAL_POINTS = 1500  # per goal's zoomed leg
EXACT_VALUES = 500_000  # cross-track samples kept exactly (4 MB) before the indices switch to a quantile sketch
SKETCH_ALPHA = 1e-3  # the sketch's relative accuracy: 0.1 %, 0.01 mm of a 1 cm percentile
MAX_BANDS = 2000  # runs per safety-timeline row before neighbouring runs are merged
MAX_EVENTS = 500  # stop events listed in the page
LOG_HEAD, LOG_TAIL = 1000, 200  # log lines listed: the first and the last
REFS_PER_GOAL = 20  # planned paths drawn per goal: the first ones and the last
MAX_GOAL_LINES = 1000  # "new goal" lines on the time plots
TRAIL_STEP_M = 0.05  # the coverage map's path keeps a pose each time the tool has moved this far
TRAIL_TURN_RADIUS_M = 1.5  # a turn moves the tool's far end by yaw change x this (1.43 m: the default front tool)
MAX_TRAIL_POSES = 400_000  # 20 km of path at 5 cm, 9.6 MB; a longer one keeps every other pose at twice the step
# the report reads neither the inputs nor the GNSS status
REPORT_TOPICS = DECODED_TOPICS - {S.T_GNSS_STATUS}


class Envelope:
    """A time series of unknown length kept as the min and max of buckets of `stride` samples.

    When there are more than `max_buckets` buckets, neighbours merge and the stride doubles, so at most
    3 (max_buckets + 1) points come out (min, max and a NaN after a bucket that held a gap) whatever
    the length; the series' extremes are kept exactly. NaN samples are gaps (untracked stretches).
    """

    def __init__(self, max_buckets: int = MAX_BUCKETS) -> None:
        self.max_buckets = max(2, max_buckets)
        self.stride = 1
        self.n = 0
        self._t = np.zeros((0, 2))
        self._v = np.zeros((0, 2))
        self._gap = np.zeros(0, dtype=bool)
        self._pt = np.zeros(0)
        self._pv = np.zeros(0)

    @staticmethod
    def _buckets(tt: FloatArray, vv: FloatArray) -> tuple[FloatArray, FloatArray, npt.NDArray[np.bool_]]:
        """Rows of samples -> per row its (min, max) in time order, and whether the row held a NaN."""
        nan = np.isnan(vv)
        lo = np.argmin(np.where(nan, np.inf, vv), axis=1)
        hi = np.argmax(np.where(nan, -np.inf, vv), axis=1)
        a, b = np.minimum(lo, hi), np.maximum(lo, hi)
        r = np.arange(vv.shape[0])
        t = np.column_stack((tt[r, a], tt[r, b]))
        v = np.column_stack((vv[r, a], vv[r, b]))
        return t, v, np.asarray(nan.any(axis=1), dtype=bool)

    def add(self, times: npt.ArrayLike, values: npt.ArrayLike) -> None:
        t, v = np.asarray(times, dtype=float), np.asarray(values, dtype=float)
        self.n += t.size
        pt, pv = np.concatenate((self._pt, t)), np.concatenate((self._pv, v))
        s = self.stride
        m = pt.size // s
        if m:
            bt, bv, gap = self._buckets(pt[: m * s].reshape(m, s), pv[: m * s].reshape(m, s))
            self._t, self._v = np.concatenate((self._t, bt)), np.concatenate((self._v, bv))
            self._gap = np.concatenate((self._gap, gap))
            pt, pv = pt[m * s :], pv[m * s :]
        self._pt, self._pv = pt, pv
        while self._gap.size > self.max_buckets:
            self._merge()

    def _merge(self) -> None:
        k = self._gap.size // 2 * 2
        bt, bv, gap = self._buckets(self._t[:k].reshape(-1, 4), self._v[:k].reshape(-1, 4))
        gap |= self._gap[:k].reshape(-1, 2).any(axis=1)
        self._t = np.concatenate((bt, self._t[k:]))
        self._v = np.concatenate((bv, self._v[k:]))
        self._gap = np.concatenate((gap, self._gap[k:]))
        self.stride *= 2

    def series(self) -> tuple[FloatArray, FloatArray]:
        """(t, v) to plot: every bucket's min and max in time order, a NaN after a bucket with a gap."""
        bt, bv, gap = self._t, self._v, self._gap
        if self._pt.size:
            pt, pv, pg = self._buckets(self._pt.reshape(1, -1), self._pv.reshape(1, -1))
            bt, bv, gap = np.concatenate((bt, pt)), np.concatenate((bv, pv)), np.concatenate((gap, pg))
        gt = np.where(gap, bt[:, 1], np.nan)  # a third point per bucket, dropped where there was no gap
        t = np.column_stack((bt, gt)).ravel()
        v = np.column_stack((bv, np.full(gap.size, np.nan))).ravel()
        keep = ~np.isnan(t)
        return t[keep], v[keep]


class Thinned:
    """Every `stride`-th row of a sequence of points of unknown length (and always the last one).

    When more than `max_points` are kept, every other one goes and the stride doubles.
    """

    def __init__(self, max_points: int = MAX_PATH_POINTS, width: int = 2) -> None:
        self.max_points = max(2, max_points)
        self.stride = 1
        self.n = 0
        self._kept = np.zeros((0, width))
        self._last: FloatArray | None = None

    def add(self, *cols: Any) -> None:
        rows = np.column_stack([np.asarray(c, dtype=float) for c in cols])
        if rows.shape[0] == 0:
            return
        idx = np.arange(self.n, self.n + rows.shape[0])
        self._kept = np.concatenate((self._kept, rows[idx % self.stride == 0]))
        self.n += rows.shape[0]
        self._last = rows[-1]
        while self._kept.shape[0] > self.max_points:
            self._kept = self._kept[::2]  # rows at multiples of the stride, from 0: these are the multiples of 2x
            self.stride *= 2

    def points(self) -> FloatArray:
        if self._last is None:
            return self._kept
        if (self.n - 1) % self.stride == 0:
            return self._kept  # the last row is already kept
        return np.concatenate((self._kept, self._last[None, :]))


class PoseTrail:
    """The poses (x, y, yaw) of a path of unknown length, one each time it has moved `step_m` since the last
    kept one (a turn counts its yaw change times TRAIL_TURN_RADIUS_M), and always the last one.

    What the coverage map sweeps the tool along: a stop keeps nothing, so the memory grows with the distance
    driven, not with the time; past `max_poses` every other pose goes and the step doubles.
    """

    def __init__(self, step_m: float = TRAIL_STEP_M, max_poses: int = MAX_TRAIL_POSES) -> None:
        self.step_m = step_m
        self.max_poses = max(2, max_poses)
        self.travel_m = 0.0
        self._q = -1.0  # floor(travel / step) at the last pose seen
        self._kept = np.zeros((0, 3))
        self._last: FloatArray | None = None
        self._last_kept = True

    def add(self, x: npt.ArrayLike, y: npt.ArrayLike, yaw: npt.ArrayLike) -> None:
        rows = np.column_stack([np.asarray(c, dtype=float) for c in (x, y, yaw)])
        rows = rows[np.isfinite(rows).all(axis=1)]
        if rows.shape[0] == 0:
            return
        prev = np.concatenate((rows[:1] if self._last is None else self._last[None, :], rows[:-1]))
        turn = np.abs((rows[:, 2] - prev[:, 2] + math.pi) % (2 * math.pi) - math.pi)
        s = self.travel_m + np.cumsum(np.hypot(*(rows[:, :2] - prev[:, :2]).T) + TRAIL_TURN_RADIUS_M * turn)
        q = np.floor(s / self.step_m)
        keep = q > np.r_[self._q, q[:-1]]
        self._kept = np.concatenate((self._kept, rows[keep]))
        self.travel_m, self._q = float(s[-1]), float(q[-1])
        self._last, self._last_kept = rows[-1], bool(keep[-1])
        while self._kept.shape[0] > self.max_poses:
            self._kept = self._kept[::2]
            self.step_m *= 2.0
            self._q = math.floor(self.travel_m / self.step_m)

    def poses(self) -> FloatArray:
        """(n, 3) rows of x, y, yaw: the kept poses and the last one."""
        if self._last is None or self._last_kept:
            return self._kept
        return np.concatenate((self._kept, self._last[None, :]))


class Indices:
    """Cross-track indices (mean, max, variance, p95) of samples that arrive in pieces.

    Up to EXACT_VALUES samples are kept and the indices are numpy's over them (the run summary's numbers).
    Past that, the mean and variance combine per piece (Chan, Golub & LeVeque 1979, "Updating formulae and a
    pairwise algorithm for computing sample variances"), the maximum is exact and the percentile comes from
    a DDSketch (Masson, Rim & Lee 2019, "DDSketch: a fast and fully-mergeable quantile sketch with
    relative-error guarantees", VLDB): log-spaced buckets, relative error SKETCH_ALPHA, a bounded number of them.
    """

    def __init__(self, exact_max: int = EXACT_VALUES) -> None:
        self.exact_max = exact_max
        self.n = 0
        self.mean = 0.0
        self.m2 = 0.0
        self.max = -math.inf
        self._exact: list[FloatArray] | None = []
        self._sketch: dict[int, int] = {}
        self._zeros = 0
        self._log_gamma = math.log((1 + SKETCH_ALPHA) / (1 - SKETCH_ALPHA))

    @property
    def exact(self) -> bool:
        return self._exact is not None

    def add(self, values: npt.ArrayLike) -> None:
        a = np.asarray(values, dtype=float)
        a = a[~np.isnan(a)]
        if a.size == 0:
            return
        n_b, mean_b = a.size, float(a.mean())
        m2_b = float(((a - mean_b) ** 2).sum())
        n = self.n + n_b
        delta = mean_b - self.mean
        self.mean += delta * n_b / n
        self.m2 += m2_b + delta * delta * self.n * n_b / n
        self.n = n
        self.max = max(self.max, float(a.max()))
        if self._exact is not None:
            self._exact.append(a)
            if self.n > self.exact_max:
                for part in self._exact:
                    self._sketch_add(part)
                self._exact = None
        else:
            self._sketch_add(a)

    def _sketch_add(self, a: FloatArray) -> None:
        tiny = a <= 1e-12  # a distance of zero (or a negative, which a distance is not) has no logarithm
        self._zeros += int(tiny.sum())
        keys, counts = np.unique(np.ceil(np.log(a[~tiny]) / self._log_gamma).astype(np.int64), return_counts=True)
        for k, c in zip(keys.tolist(), counts.tolist(), strict=True):
            self._sketch[k] = self._sketch.get(k, 0) + c

    def _quantile(self, q: float) -> float:
        rank = q * (self.n - 1)
        if rank < self._zeros:
            return 0.0
        seen = self._zeros
        g = math.exp(self._log_gamma)
        for k in sorted(self._sketch):
            seen += self._sketch[k]
            if seen > rank:
                return min(2.0 * g**k / (g + 1.0), self.max)
        return self.max

    def result(self) -> dict[str, Any]:
        if self.n == 0:
            return {"n": 0, "mean_m": None, "max_m": None, "var_m2": None, "p95_m": None}
        if self._exact is not None:
            a = np.concatenate(self._exact)
            return {"n": int(a.size), "mean_m": float(a.mean()), "max_m": float(a.max()), "var_m2": float(a.var()),
                    "p95_m": float(np.percentile(a, 95))}  # fmt: skip
        return {"n": self.n, "mean_m": self.mean, "max_m": self.max, "var_m2": self.m2 / self.n,
                "p95_m": self._quantile(0.95)}  # fmt: skip


@dataclass
class Run:
    t0_s: float
    t1_s: float  # time of the run's last tick
    value: str


class Bands:
    """Runs of equal values of a per-tick state (a safety timeline row), at most `max_runs` of them.

    Past that, neighbouring runs merge pairwise into one that shows the more severe value (`severity`,
    higher first; "" is no band), so a short stop stays visible in a long run; `merged` says how often.
    With `keep_first`, runs past the limit are counted instead (a list of events, not a drawing).
    """

    def __init__(self, severity: Callable[[str], int] | None = None, max_runs: int = MAX_BANDS,
                 keep_first: bool = False) -> None:  # fmt: skip
        self.severity = severity or (lambda v: 1 if v else 0)
        self.max_runs = max_runs
        self.keep_first = keep_first
        self.runs: list[Run] = []
        self.open: Run | None = None
        self.dropped = 0
        self.merged = 0

    def add(self, times: npt.ArrayLike, values: Sequence[str] | npt.NDArray[Any]) -> None:
        if len(values) == 0:
            return
        t = np.asarray(times, dtype=float)
        v = np.asarray(values, dtype=object)
        starts = np.flatnonzero(np.r_[True, v[1:] != v[:-1]])
        ends = np.r_[starts[1:] - 1, len(v) - 1]
        for a, b in zip(starts.tolist(), ends.tolist(), strict=True):
            value = str(v[a])
            if self.open is not None and self.open.value == value:
                self.open.t1_s = float(t[b])
                continue
            self._close()
            self.open = Run(float(t[a]), float(t[b]), value)

    def _close(self) -> None:
        if self.open is None:
            return
        run, self.open = self.open, None
        if not run.value and self.keep_first:
            return  # an event list keeps the events only
        if self.keep_first and len(self.runs) >= self.max_runs:
            self.dropped += 1
            return
        self.runs.append(run)
        if not self.keep_first and len(self.runs) > self.max_runs:
            self._merge()

    def _merge(self) -> None:
        out = []
        for i in range(0, len(self.runs) - 1, 2):
            a, b = self.runs[i], self.runs[i + 1]
            out.append(Run(a.t0_s, b.t1_s, a.value if self.severity(a.value) >= self.severity(b.value) else b.value))
        if len(self.runs) % 2:
            out.append(self.runs[-1])
        self.runs = out
        self.merged += 1

    def finish(self) -> list[Run]:
        self._close()
        return self.runs


ACTION_SEVERITY = {"stop": 3, "slow": 2, "go": 1}
FIX_SEVERITY = {"none": 5, "single": 4, "dgps": 3, "rtk_float": 2, "rtk_fixed": 1}


@dataclass
class GoalLeg:
    """What was driven while one goal was the goal."""

    index: int  # 0-based, as in the record; the page shows index + 1
    ticks: int = 0
    t0_s: float = math.nan
    t1_s: float = math.nan
    path: Thinned = field(default_factory=lambda: Thinned(MAX_GOAL_POINTS))
    cte: Indices = field(default_factory=Indices)
    lo: FloatArray = field(default_factory=lambda: np.full(2, np.inf))  # (x, y) extent of the leg
    hi: FloatArray = field(default_factory=lambda: np.full(2, -np.inf))


@dataclass
class Digest:
    """Everything the report's figures and page need, bounded whatever the record's length."""

    path: Path
    run_info: dict[str, str] = field(default_factory=dict)
    mission: dict[str, Any] | None = None
    summary: dict[str, Any] | None = None
    error: str | None = None
    interrupted: bool = False
    counts: dict[str, int] = field(default_factory=dict)
    n_ticks: int = 0
    size_bytes: int = 0
    chunks: int = 0
    t_first_s: float = math.nan
    t_last_s: float = math.nan
    dt_s: float = 0.05  # the control period (median tick spacing of the first chunk)
    has_true: bool = False
    est: Thinned = field(default_factory=Thinned)  # estimated path (x, y)
    true: Thinned = field(default_factory=Thinned)  # true path (x, y), simulator records only
    trail: PoseTrail = field(default_factory=PoseTrail)  # the path (true, else estimated) the coverage map sweeps
    setup: dict[str, str] | None = None  # the recorded profile, mission and start (forestnav.setup metadata)
    stopped: Thinned = field(default_factory=Thinned)  # where the machine was stopped (x, y)
    gnss: Thinned = field(default_factory=Thinned)  # antenna fixes (lat, lon)
    extent_lo: FloatArray = field(default_factory=lambda: np.full(2, np.inf))  # driven path's (x, y) extent
    extent_hi: FloatArray = field(default_factory=lambda: np.full(2, -np.inf))
    goals: dict[int, GoalLeg] = field(default_factory=dict)
    goal_changes_s: list[float] = field(default_factory=list)
    cte: Envelope = field(default_factory=Envelope)  # cross-track error [m] over time
    cte_indices: Indices = field(default_factory=Indices)
    series: dict[str, Envelope] = field(default_factory=dict)  # speeds and levels by tick column
    maxima: dict[str, float] = field(default_factory=dict)  # of the series, by tick column
    minima: dict[str, float] = field(default_factory=dict)
    heading_raw: Envelope = field(default_factory=Envelope)  # [rad], on the filtered heading's branch
    heading_filtered: Envelope = field(default_factory=Envelope)  # unwrapped [rad]
    heading_true: Envelope = field(default_factory=Envelope)
    heading_sq_err: float = 0.0
    heading_err_n: int = 0
    heading_raw_n: int = 0
    bands: dict[str, Bands] = field(default_factory=dict)  # safety timeline rows
    stop_events: Bands = field(default_factory=lambda: Bands(max_runs=MAX_EVENTS, keep_first=True))
    references: dict[int, list[dict[str, Any]]] = field(default_factory=dict)
    references_total: int = 0
    logs_head: list[dict[str, Any]] = field(default_factory=list)
    logs_tail: deque[dict[str, Any]] = field(default_factory=lambda: deque(maxlen=LOG_TAIL))
    logs_total: int = 0
    grid: GridSnapshot | None = None  # the last recorded grid, else the one rebuilt from the LiDAR boxes

    @property
    def logs(self) -> list[dict[str, Any]]:
        return self.logs_head + list(self.logs_tail)

    @property
    def logs_dropped(self) -> int:
        return self.logs_total - len(self.logs_head) - len(self.logs_tail)

    def planned_paths(self, goal: int | None = None) -> list[dict[str, Any]]:
        if goal is not None:
            return self.references.get(goal, [])
        return [r for g in sorted(self.references) for r in self.references[g]]


SPEED_COLUMNS = ("cmd_wanted_v_mps", "cmd_v_mps", "v_mps", "true_v_mps", "cmd_wanted_w_radps", "cmd_w_radps",
                 "w_radps", "true_w_radps", "cmd_left_level", "cmd_right_level")  # fmt: skip


class _GridRebuild:
    """The occupancy grid the recorded LiDAR boxes make at the estimated poses (forestnav.mapping)."""

    def __init__(self, lidar_fwd_m: float) -> None:
        from forestnav.core.types import ObstacleBox, Pose2D

        self.fwd = lidar_fwd_m
        self.grid: Any = None
        self.pending: list[tuple[float, list[dict[str, float]]]] = []
        self.last_pose: tuple[float, float, float] | None = None
        self.t_s = 0.0
        self.messages = 0
        self._box, self._pose = ObstacleBox, Pose2D

    def add(self, t: FloatArray, x: FloatArray, y: FloatArray, yaw: FloatArray,
            boxes: list[tuple[float, list[dict[str, float]]]]) -> None:  # fmt: skip
        from forestnav.mapping.grid import OccupancyGrid

        self.pending.extend(boxes)
        if t.size == 0:
            return
        if self.grid is None:
            self.grid = OccupancyGrid(center_xy_m=(float(x[0]), float(y[0])))
        ready = [b for b in self.pending if b[0] - 1e-9 <= t[-1]]
        self.pending = [b for b in self.pending if b[0] - 1e-9 > t[-1]]  # their tick is in a later chunk
        for tb, bs in ready:
            k = int(np.searchsorted(t, tb - 1e-9))  # the tick that received the boxes
            self._update(tb, float(x[k]), float(y[k]), float(yaw[k]), bs)
        self.last_pose = (float(x[-1]), float(y[-1]), float(yaw[-1]))
        self.t_s = float(t[-1])

    def _update(self, tb: float, x: float, y: float, yaw: float, bs: list[dict[str, float]]) -> None:
        self.messages += 1
        sensor = self._pose(x + self.fwd * math.cos(yaw), y + self.fwd * math.sin(yaw), yaw)
        self.grid.update(
            tb, sensor, [self._box(b["x_m"], b["y_m"], b["length_m"], b["width_m"], b["yaw_rad"]) for b in bs]
        )

    def finish(self) -> GridSnapshot | None:
        if self.grid is None or self.last_pose is None:
            return None
        for tb, bs in self.pending:  # boxes after the last tick: at its pose
            self._update(tb, *self.last_pose, bs)
        if self.messages == 0:
            return None  # no LiDAR in this record: no map to draw
        g = self.grid
        return GridSnapshot(self.t_s, g.values.copy(), g.origin_x_m, g.origin_y_m, g.resolution_m, source="rebuilt")


class _Digester:
    def __init__(self, d: Digest, max_buckets: int, max_points: int) -> None:
        self.d = d
        self.max_buckets = max_buckets
        self.max_goal_points = min(max_points, MAX_GOAL_POINTS)
        d.est, d.true, d.stopped, d.gnss = (Thinned(max_points) for _ in range(4))
        d.cte = Envelope(max_buckets)
        d.heading_raw, d.heading_filtered, d.heading_true = (Envelope(max_buckets) for _ in range(3))
        d.bands = {
            "action": Bands(lambda v: ACTION_SEVERITY.get(v, 4 if v else 0)),
            "stop reason": Bands(),
            "E-STOP": Bands(),
            "person": Bands(),
            "GNSS fix": Bands(lambda v: FIX_SEVERITY.get(v, 6 if v else 0)),
        }
        self.n_goals = 0
        self.rebuild: _GridRebuild | None = None
        self.recorded_grid: GridSnapshot | None = None
        self.last_goal: float | None = None
        self.unwrap_raw: float | None = None  # last filtered yaw, as recorded and unwrapped
        self.unwrap_out = 0.0

    def chunk(self, c: Chunk, mission: dict[str, Any] | None) -> None:
        d = self.d
        d.chunks += 1
        if d.mission is None and mission is not None:
            d.mission = mission
            self.n_goals = len(mission["segments"])
        if mission is not None and self.rebuild is None:
            self.rebuild = _GridRebuild(float(mission.get("lidar_fwd_m", 0.0)))
        self._events(c)
        tk = c.ticks
        if c.n_ticks == 0:
            if self.rebuild is not None:
                self.rebuild.pending.extend(c.boxes)
            return
        t = tk["t_s"]
        if d.n_ticks == 0:
            d.t_first_s = float(t[0])
            if t.size > 1:
                d.dt_s = float(np.median(np.diff(t)))
        d.n_ticks += t.size
        d.t_last_s = float(t[-1])
        d.has_true = d.has_true or "true_x_m" in tk
        key = "true_" if "true_x_m" in tk else "est_"
        xs, ys = tk[key + "x_m"], tk[key + "y_m"]
        d.est.add(tk["est_x_m"], tk["est_y_m"])
        if "true_x_m" in tk:
            d.trail.add(tk["true_x_m"], tk["true_y_m"], tk["true_yaw_rad"])
        else:
            d.trail.add(tk["est_x_m"], tk["est_y_m"], tk["filtered_yaw_rad"])
        if "true_x_m" in tk:
            d.true.add(tk["true_x_m"], tk["true_y_m"])
        xy = np.column_stack((xs, ys))
        d.extent_lo = np.fmin(d.extent_lo, np.nanmin(xy, axis=0))
        d.extent_hi = np.fmax(d.extent_hi, np.nanmax(xy, axis=0))
        action = np.asarray(tk["action"], dtype=object)
        stop = action == "stop"
        d.stopped.add(xs[stop], ys[stop])
        self._goals(t, tk, xs, ys)
        cte = tk["cte_m"]
        d.cte.add(t, cte)
        d.cte_indices.add(cte)
        for k in SPEED_COLUMNS:
            if k in tk and not np.all(np.isnan(tk[k])):
                d.series.setdefault(k, Envelope(self.max_buckets)).add(t, tk[k])
                d.maxima[k] = max(d.maxima.get(k, -math.inf), float(np.nanmax(tk[k])))
                d.minima[k] = min(d.minima.get(k, math.inf), float(np.nanmin(tk[k])))
        self._heading(t, tk)
        self._safety(t, tk, stop)
        if "lat" in c.gnss and c.gnss["lat"].size:
            d.gnss.add(c.gnss["lat"], c.gnss["lon"])
        if c.grids:
            self.recorded_grid = c.grids[-1]
            self.rebuild = None  # the run's own map: no need to rebuild one
        elif self.rebuild is not None and self.recorded_grid is None:
            self.rebuild.add(t, tk["est_x_m"], tk["est_y_m"], tk["filtered_yaw_rad"], c.boxes)

    def _events(self, c: Chunk) -> None:
        d = self.d
        for lg in c.logs:
            d.logs_total += 1
            (d.logs_head if len(d.logs_head) < LOG_HEAD else d.logs_tail).append(lg)
        for ref in c.references:
            d.references_total += 1
            refs = d.references.setdefault(int(ref["goal_index"]), [])
            if len(refs) < REFS_PER_GOAL:
                refs.append(ref)
            else:
                refs[-1] = ref  # the latest plan replaces the one before it

    def _goals(self, t: FloatArray, tk: dict[str, Any], xs: FloatArray, ys: FloatArray) -> None:
        d = self.d
        goal = tk["goal_index"]
        prev = np.r_[goal[0] if self.last_goal is None else self.last_goal, goal[:-1]]
        for k in np.flatnonzero(goal != prev).tolist():
            if len(d.goal_changes_s) < MAX_GOAL_LINES:
                d.goal_changes_s.append(float(t[k]))
        self.last_goal = float(goal[-1])
        for g in np.unique(goal[~np.isnan(goal)]).astype(int).tolist():
            if not 0 <= g < self.n_goals:
                continue  # past the last goal (the mission is done)
            sel = goal == g
            leg = d.goals.get(g) or d.goals.setdefault(g, GoalLeg(g, path=Thinned(self.max_goal_points)))
            ts = t[sel]
            if leg.ticks == 0:
                leg.t0_s = float(ts[0])
            leg.t1_s = float(ts[-1])
            leg.ticks += int(sel.sum())
            leg.path.add(xs[sel], ys[sel])
            leg.cte.add(tk["cte_m"][sel])
            xy = np.column_stack((xs[sel], ys[sel]))
            leg.lo = np.fmin(leg.lo, np.nanmin(xy, axis=0))
            leg.hi = np.fmax(leg.hi, np.nanmax(xy, axis=0))

    def _heading(self, t: FloatArray, tk: dict[str, Any]) -> None:
        d = self.d
        valid = np.asarray(tk["valid"], dtype=bool)  # before the first estimate the filter's yaw is a placeholder
        if not valid.any():
            return
        tv, yaw = t[valid], tk["filtered_yaw_rad"][valid]
        # np.unwrap across chunks: continue from the previous chunk's last sample
        if self.unwrap_raw is None:
            ref = np.unwrap(yaw)
        else:
            u = np.unwrap(np.r_[self.unwrap_raw, yaw])
            ref = u[1:] - u[0] + self.unwrap_out
        self.unwrap_raw, self.unwrap_out = float(yaw[-1]), float(ref[-1])

        def near(a: FloatArray, base: FloatArray) -> FloatArray:  # put each sample on the filtered heading's branch
            return base + (a - base + math.pi) % (2 * math.pi) - math.pi

        raw = tk["raw_yaw_rad"][valid]
        ok = ~np.isnan(raw)
        d.heading_raw_n += int(ok.sum())
        d.heading_raw.add(tv[ok], near(raw[ok], ref[ok]))
        d.heading_filtered.add(tv, ref)
        if "true_yaw_rad" in tk and not np.all(np.isnan(tk["true_yaw_rad"])):
            true = near(tk["true_yaw_rad"][valid], ref)
            d.heading_true.add(tv, true)
            err = (ref - true) ** 2
            d.heading_sq_err += float(np.nansum(err))
            d.heading_err_n += int((~np.isnan(err)).sum())

    def _safety(self, t: FloatArray, tk: dict[str, Any], stop: npt.NDArray[np.bool_]) -> None:
        b = self.d.bands
        b["action"].add(t, tk["action"])
        reasons = np.where(stop, np.asarray(tk["reason"], dtype=object), "")
        b["stop reason"].add(t, reasons)
        self.d.stop_events.add(t, reasons)
        b["E-STOP"].add(t, np.where(tk["estop_pressed"], "pressed", ""))
        b["person"].add(t, np.where(tk["person_in_radius"], "in", ""))
        b["GNSS fix"].add(t, tk["fix_mode"])

    def finish(self, stream: RecordStream) -> Digest:
        d = self.d
        d.run_info, d.summary, d.error = stream.run_info, stream.summary, stream.error
        d.setup = stream.setup
        d.interrupted = stream.interrupted
        d.counts = dict(stream.counts)
        if d.mission is None:
            d.mission = stream.mission
        for b in d.bands.values():
            b.finish()
        d.stop_events.finish()
        if self.recorded_grid is not None:
            d.grid = self.recorded_grid
        elif self.rebuild is not None:
            d.grid = self.rebuild.finish()
        return d


def digest_record(
    path: str | Path,
    *,
    chunk_ticks: int = CHUNK_TICKS,
    max_buckets: int = MAX_BUCKETS,
    max_points: int = MAX_PATH_POINTS,
    progress: bool = False,
) -> Digest:
    """Read the record once, chunk by chunk, into a Digest; raises RecordError as read_record does.

    `progress` shows a bar of the megabytes read (forestnav.core.progress).
    """
    p = Path(path)
    mb = 1e6
    size = p.stat().st_size if p.is_file() else 0
    with Progress(round(size / mb, 1) or None, "report: reading", enabled=progress, unit="MB") as bar:
        stream = RecordStream(p, chunk_ticks=chunk_ticks, topics=REPORT_TOPICS,
                              on_bytes=lambda offset: bar.set_to(round(offset / mb, 1)))  # fmt: skip
        d = Digest(path=p, size_bytes=size)
        work = _Digester(d, max_buckets, max_points)
        for chunk in stream.chunks():
            work.chunk(chunk, stream.mission)
        bar.set_to(round(size / mb, 1))
    if d.n_ticks == 0:
        raise RecordError(f"{d.path}: the record holds no control tick")
    return work.finish(stream)
