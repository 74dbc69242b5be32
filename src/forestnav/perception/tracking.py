"""Box tracking across LiDAR scans: one-scan ghosts (dust, spray, noise) never reach the navigator, a confirmed
obstacle survives a scan or two in which the clustering missed it, and one seen again after a while out of sight
(behind a trunk the machine drives past) is reported at once. A detection the caller flags `instant` (the pipeline:
a cluster whose returns span 1.5 m of height, which dust and noise never do) confirms its track on its first scan.

Source: M-of-N track confirmation and gated nearest-neighbour association are the classic radar track-initiation
logic (Blackman & Popoli 1999, "Design and Analysis of Modern Tracking Systems", ch. 6 and 7); the smoothing is an
alpha-beta filter (Kalata 1984, "The tracking index", IEEE TAES 20).

Frames: boxes arrive in the sensor frame (x forward, y left). With the sensor's pose in the local frame they are
tracked in the local (world) frame, where static obstacles stand still while the machine drives; without a pose
(before the estimator has one) they are tracked in the sensor frame. Reported boxes are in the sensor frame of the
scan. Deterministic: association is greedy by increasing centre distance with ties broken by track age, then by
detection order; tracks are reported in the order they were created.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
import numpy.typing as npt

from forestnav.core.types import Pose2D

HALF_PI = 0.5 * math.pi
SMALL_ASSOCIATION = 64  # track-detection pairs up to which association runs on plain floats, beyond in numpy


@dataclass(frozen=True)
class TrackerConfig:
    """Association, confirmation and smoothing settings of `BoxTracker`."""

    confirm_hits: int = 2  # M: a track is confirmed once seen in M ...
    confirm_window: int = 3  # ... of the last N scans
    max_coast_scans: int = 2  # a confirmed track is still reported through this many missed scans in a row
    forget_scans: int = 30  # ... then kept unreported (local frame only) until this many misses: seen again, it is
    # reported at once (an obstacle out of sight behind a passing trunk needs no new confirmation)
    gate_min_m: float = 1.0  # a detection may join a track when their centres are within this ...
    gate_size_factor: float = 0.5  # ... plus this times the larger of the two boxes' lengths (metres / metre)
    position_gain: float = 0.7  # alpha of the alpha-beta filter on the centre (0..1, 1: take the detection)
    velocity_gain: float = 0.3  # beta of the alpha-beta filter (0..1; 0: static tracks)
    shape_gain: float = 0.4  # gain of the length, width, yaw and height smoothing (0..1, 1: take the detection)
    max_speed_mps: float = 3.0  # a track's speed is clipped to this (people walk, trees stand)
    max_gap_s: float = 1.0  # a gap between scans longer than this (or time going back) drops every track

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not math.isfinite(v):
                raise ValueError(f"TrackerConfig.{f.name} must be finite, got {v!r}")
        if not 1 <= self.confirm_hits <= self.confirm_window <= 16:
            raise ValueError(f"need 1 <= confirm_hits <= confirm_window <= 16, got {self.confirm_hits} of "
                             f"{self.confirm_window}")
        if not 0 <= self.max_coast_scans <= self.forget_scans:
            raise ValueError(f"need 0 <= max_coast_scans <= forget_scans, got {self.max_coast_scans}, "
                             f"{self.forget_scans}")
        if self.gate_min_m <= 0.0 or self.gate_size_factor < 0.0:
            raise ValueError(f"gate_min_m must be > 0 and gate_size_factor >= 0, got {self.gate_min_m}, "
                             f"{self.gate_size_factor}")
        for name in ("position_gain", "velocity_gain", "shape_gain"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"TrackerConfig.{name} must be in 0..1, got {v}")
        if self.position_gain == 0.0:
            raise ValueError("TrackerConfig.position_gain must be > 0 (a track would never move)")
        if self.max_speed_mps < 0.0 or self.max_gap_s <= 0.0:
            raise ValueError(f"max_speed_mps must be >= 0 and max_gap_s > 0, got {self.max_speed_mps}, "
                             f"{self.max_gap_s}")


@dataclass
class Track:
    """One tracked box in the tracking frame (local frame, or sensor frame without a pose)."""

    track_id: int
    x_m: float
    y_m: float
    vx_mps: float
    vy_mps: float
    length_m: float
    width_m: float
    yaw_rad: float
    height_m: float
    history: int  # bit k set: seen k scans ago (bit 0: this scan)
    misses: int  # scans missed in a row
    confirmed: bool = False
    last_seen_t_s: float = 0.0  # time of the last scan that matched it


def _wrap(a: float) -> float:
    return math.remainder(a, 2.0 * math.pi)


def _closest_form(length: float, width: float, yaw: float, ref_yaw: float) -> tuple[float, float, float]:
    """The same rectangle as (length, width, yaw) written with the yaw nearest `ref_yaw` (a rectangle is the
    same turned by pi, and by pi/2 with its sides swapped)."""
    best = (length, width, yaw)
    best_d = math.inf
    for k in range(4):
        y = yaw + k * HALF_PI
        d = abs(_wrap(y - ref_yaw))
        if d < best_d:
            best_d = d
            best = (width, length, y) if k % 2 else (length, width, y)
    return best[0], best[1], ref_yaw + _wrap(best[2] - ref_yaw)


def _box_form(length: float, width: float, yaw: float) -> tuple[float, float, float]:
    """length >= width, yaw in (-pi/2, pi/2]."""
    if width > length:
        length, width, yaw = width, length, yaw + HALF_PI
    yaw = _wrap(yaw)
    if yaw > HALF_PI:
        yaw -= math.pi
    elif yaw <= -HALF_PI:
        yaw += math.pi
    return length, width, yaw


class BoxTracker:
    """Confirms boxes seen in M of the last N scans, coasts confirmed ones through short misses.

    `update` takes one scan's boxes ((K, 5): x_m, y_m, length_m, width_m, yaw_rad in the sensor frame) and
    their heights, and returns the confirmed tracks' smoothed boxes and heights in that scan's sensor frame. A
    detection flagged `instant` confirms its track at once.
    """

    def __init__(self, config: TrackerConfig | None = None) -> None:
        self.config = config or TrackerConfig()
        self.reset()

    def reset(self) -> None:
        """Forget every track and zero the counters."""
        self.tracks: list[Track] = []
        self._next_id = 0
        self._last_t_s: float | None = None
        self._world: bool | None = None  # the frame the tracks are in: True local, False sensor
        self.ghosts_dropped = 0  # tentative tracks deleted before they were ever confirmed
        self.confirmed_lost = 0  # confirmed tracks deleted (forget_scans misses; max_coast_scans without a pose)
        self.resets = 0  # all tracks dropped: a frame change (pose appeared / vanished) or a time gap

    def update(
        self,
        t_s: float,
        boxes: npt.NDArray[np.float64],
        heights: npt.NDArray[np.float64],
        sensor_pose: Pose2D | None,
        instant: npt.NDArray[np.bool_] | None = None,
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """One scan: `boxes` (K, 5) and `heights` (K,) in the sensor frame, the sensor's local pose (or None);
        `instant` (K,) marks detections that need no confirmation (see `CloudConfig.instant_extent_m`)."""
        cfg = self.config
        det = np.asarray(boxes, dtype=np.float64).reshape(-1, 5)
        hts = np.asarray(heights, dtype=np.float64).reshape(-1)
        if hts.shape[0] != det.shape[0]:
            raise ValueError(f"{det.shape[0]} boxes but {hts.shape[0]} heights")
        now = np.zeros(det.shape[0], dtype=bool) if instant is None else np.asarray(instant, dtype=bool).reshape(-1)
        if now.shape[0] != det.shape[0]:
            raise ValueError(f"{det.shape[0]} boxes but {now.shape[0]} instant flags")
        world = sensor_pose is not None
        dt = 0.0 if self._last_t_s is None else t_s - self._last_t_s
        if self.tracks and (world != self._world or dt < 0.0 or dt > cfg.max_gap_s):
            self.tracks = []
            self.resets += 1
        self._world = world
        self._last_t_s = t_s
        dt = max(dt, 0.0)

        # detections into the tracking frame (as Python floats: a scan has a handful, numpy per box costs more)
        rows: list[list[float]] = det.tolist()
        hl: list[float] = hts.tolist()
        nl: list[bool] = now.tolist()
        if sensor_pose is not None:
            c, s = math.cos(sensor_pose.yaw_rad), math.sin(sensor_pose.yaw_rad)
            px, py, pyaw = sensor_pose.x_m, sensor_pose.y_m, sensor_pose.yaw_rad
            dx = [px + c * b[0] - s * b[1] for b in rows]
            dy = [py + s * b[0] + c * b[1] for b in rows]
            dyaw = [b[4] + pyaw for b in rows]
        else:
            dx, dy, dyaw = [b[0] for b in rows], [b[1] for b in rows], [b[4] for b in rows]

        for tr in self.tracks:  # predict
            tr.x_m += tr.vx_mps * dt
            tr.y_m += tr.vy_mps * dt
            if tr.misses > cfg.max_coast_scans:  # out of sight: assume it stands still
                tr.vx_mps = tr.vy_mps = 0.0

        matched_det = self._associate(dx, dy, [b[2] for b in rows])
        window_mask = (1 << cfg.confirm_window) - 1
        for ti, tr in enumerate(self.tracks):
            k = matched_det[ti]
            tr.history = (tr.history << 1) & window_mask
            if k < 0:
                tr.misses += 1
                continue
            tr.history |= 1
            tr.misses = 0
            tr.confirmed = tr.confirmed or nl[k]
            rx, ry = dx[k] - tr.x_m, dy[k] - tr.y_m
            tr.x_m += cfg.position_gain * rx
            tr.y_m += cfg.position_gain * ry
            gap = t_s - tr.last_seen_t_s  # the residual built up since it was last seen, not over one scan
            tr.last_seen_t_s = t_s
            if gap > 0.0:
                tr.vx_mps += cfg.velocity_gain * rx / gap
                tr.vy_mps += cfg.velocity_gain * ry / gap
                sp = math.hypot(tr.vx_mps, tr.vy_mps)
                if sp > cfg.max_speed_mps:
                    tr.vx_mps *= cfg.max_speed_mps / sp
                    tr.vy_mps *= cfg.max_speed_mps / sp
            ln, wd, yw = _closest_form(rows[k][2], rows[k][3], dyaw[k], tr.yaw_rad)
            g = cfg.shape_gain
            tr.length_m += g * (ln - tr.length_m)
            tr.width_m += g * (wd - tr.width_m)
            tr.yaw_rad = _wrap(tr.yaw_rad + g * (yw - tr.yaw_rad))
            tr.height_m += g * (hl[k] - tr.height_m)

        taken = set(k for k in matched_det if k >= 0)
        for k in range(len(rows)):
            if k not in taken:
                ln, wd, yw = _box_form(rows[k][2], rows[k][3], dyaw[k])
                self.tracks.append(Track(self._next_id, dx[k], dy[k], 0.0, 0.0, ln, wd, yw, hl[k], 1, 0, nl[k],
                                         float(t_s)))
                self._next_id += 1

        kept: list[Track] = []
        tentative_limit = cfg.confirm_window - cfg.confirm_hits + 1  # misses in a row after which M of N is lost
        for tr in self.tracks:
            if not tr.confirmed and tr.history.bit_count() >= cfg.confirm_hits:
                tr.confirmed = True
            if tr.confirmed:
                if tr.misses > (cfg.forget_scans if world else cfg.max_coast_scans):
                    self.confirmed_lost += 1
                    continue
            elif tr.misses >= tentative_limit:
                self.ghosts_dropped += 1
                continue
            kept.append(tr)
        self.tracks = kept
        return self._report(sensor_pose)

    def _associate(self, dx: list[float], dy: list[float], dlen: list[float]) -> list[int]:
        """Detection index per track (-1: none): gated pairs taken greedily by increasing centre distance."""
        nt, nd = len(self.tracks), len(dx)
        out = [-1] * nt
        if nt == 0 or nd == 0:
            return out
        gmin, gf = self.config.gate_min_m, self.config.gate_size_factor
        pairs: list[tuple[float, int, int]] = []
        if nt * nd <= SMALL_ASSOCIATION:  # a few boxes: plain floats beat numpy's per-call cost
            for ti, t in enumerate(self.tracks):
                for di in range(nd):
                    dist = math.hypot(t.x_m - dx[di], t.y_m - dy[di])
                    if dist <= gmin + gf * max(t.length_m, dlen[di]):
                        pairs.append((dist, ti, di))
            pairs.sort()  # distance, then older track, then earlier detection
        else:  # the same pairs and order, in numpy (a dense forest: a hundred tracks and boxes)
            tx = np.array([t.x_m for t in self.tracks])
            ty = np.array([t.y_m for t in self.tracks])
            tl = np.array([t.length_m for t in self.tracks])
            ax, ay, al = np.array(dx), np.array(dy), np.array(dlen)
            dist_a = np.hypot(tx[:, None] - ax[None, :], ty[:, None] - ay[None, :])
            gate = gmin + gf * np.maximum(tl[:, None], al[None, :])
            ti_a, di_a = np.nonzero(dist_a <= gate)
            order = np.lexsort((di_a, ti_a, dist_a[ti_a, di_a]))
            pairs = [(0.0, int(ti_a[o]), int(di_a[o])) for o in order]
        det_used = [False] * nd
        for _, t_i, d_i in pairs:
            if out[t_i] < 0 and not det_used[d_i]:
                out[t_i] = d_i
                det_used[d_i] = True
        return out

    def _report(self, sensor_pose: Pose2D | None) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        conf = [t for t in self.tracks if t.confirmed and t.misses <= self.config.max_coast_scans]
        out = np.zeros((len(conf), 5))
        hts = np.zeros(len(conf))
        if sensor_pose is not None:
            c, s = math.cos(sensor_pose.yaw_rad), math.sin(sensor_pose.yaw_rad)
            px, py, pyaw = sensor_pose.x_m, sensor_pose.y_m, sensor_pose.yaw_rad
        else:
            c, s, px, py, pyaw = 1.0, 0.0, 0.0, 0.0, 0.0
        for i, t in enumerate(conf):
            ex, ey = t.x_m - px, t.y_m - py
            ln, wd, yw = _box_form(t.length_m, t.width_m, t.yaw_rad - pyaw)
            out[i] = (c * ex + s * ey, -s * ex + c * ey, ln, wd, yw)
            hts[i] = t.height_m
        return out, hts
