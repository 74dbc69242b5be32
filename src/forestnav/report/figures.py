"""Figures of a recorded run (PNG, matplotlib's Agg backend): one function per figure.

Every figure draws from a `Digest` (forestnav.report.digest): decimated series of a bounded number
of points, whatever the record's length. `X_figure(d)` returns the open figure and what it drew in
numbers (the HTML page and the tests check them, e.g. the CTE indices of a goal); `X(d, path)` saves
the figure as a PNG and returns the numbers.

Goals are numbered from 1 on the figures (the mission's first waypoint after the start is goal 1),
as in the navigator's notes; the record's goal_index counts from 0.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from forestnav.coverage.measure import Coverage, run_coverage
from forestnav.report.coverage_map import draw_coverage
from forestnav.report.digest import Digest, Indices
from forestnav.report.notes import moved_goals

DPI = 110
ACTION_COLORS = {"go": "#2ca02c", "slow": "#ff7f0e", "stop": "#d62728"}
REASON_COLORS = {
    "estop": "#d62728", "person": "#e377c2", "obstacle": "#8c564b", "stale_gnss": "#9467bd",
    "stale_heading": "#17becf", "stale_obstacles": "#bcbd22", "no_state": "#7f7f7f", "no_path": "#1f77b4",
}  # fmt: skip
FIX_COLORS = {"rtk_fixed": "#2ca02c", "rtk_float": "#bcbd22", "dgps": "#ff7f0e", "single": "#ff7f0e",
              "none": "#d62728"}  # fmt: skip
FIX_ORDER = ["none", "single", "dgps", "rtk_float", "rtk_fixed"]
GNSS_LABEL = "GNSS antenna fixes (markers, not a path)"


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> None:
    fig.savefig(path)
    _plt().close(fig)


def indices(cte: np.ndarray) -> dict[str, Any]:
    """Cross-track indices of the tracked samples (NaN entries are ticks not scored)."""
    ix = Indices()
    ix.add(cte)
    return ix.result()


def goal_number(index: int) -> int:
    """The goal's number as the user reads it: the mission's first waypoint is goal 1."""
    return index + 1


def gnss_local(d: Digest) -> tuple[np.ndarray, np.ndarray]:
    """The kept GNSS antenna fixes in the local frame (empty without a datum)."""
    ll = d.gnss.points()
    if d.mission is None or ll.shape[0] == 0:
        return np.zeros(0), np.zeros(0)
    from forestnav.geo.frames import LocalFrame

    dat = d.mission["datum"]
    frame = LocalFrame(dat["lat"], dat["lon"])
    xy = np.array([frame.to_local(a, o) for a, o in ll])
    return xy[:, 0], xy[:, 1]


def _draw_world(ax: Any, d: Digest, *, label: bool = True) -> None:
    from matplotlib.patches import Polygon as MplPolygon

    m = d.mission
    if m is None:
        return
    for i, seg in enumerate(m["segments"]):
        ax.plot(
            [seg["x0_m"], seg["x1_m"]], [seg["y0_m"], seg["y1_m"]], "--", color="0.45", lw=1.2,
            label="reference" if label and i == 0 else None,
        )  # fmt: skip
    for i, ob in enumerate(m["obstacles"]):
        patch = MplPolygon(
            ob, closed=True, fc="#8b5a2b", ec="k", alpha=0.7, label="obstacle" if label and i == 0 else None
        )
        ax.add_patch(patch)
    for i, path in enumerate(m["people_paths"]):
        px, py = zip(*path, strict=True)
        ax.plot(px, py, ":", color="tab:red", lw=1.5, label="person path" if label and i == 0 else None)
    if m["waypoints"]:
        wx, wy = zip(*m["waypoints"], strict=True)
        ax.plot(wx, wy, "o", color="tab:green", ms=7, label="goals (numbered from 1)" if label else None)
        for k, (x, y) in enumerate(m["waypoints"]):
            ax.annotate(f"{goal_number(k)}", (x, y), textcoords="offset points", xytext=(6, 6), fontsize=8,
                        color="tab:green")  # fmt: skip
    ax.plot([m["start"]["x_m"]], [m["start"]["y_m"]], "s", color="k", ms=7, label="start" if label else None)


def _planned_paths(ax: Any, d: Digest, goal: int | None = None) -> int:
    drawn = 0
    for ref in d.planned_paths(goal):
        path = ref["path"]
        if len(path) > 2:  # a straight reference is the segment itself, already drawn
            px, py = zip(*path, strict=True)
            ax.plot(px, py, "-", color="tab:purple", lw=1.0, alpha=0.8, label="planned path" if drawn == 0 else None)
            drawn += 1
    return drawn


def _finish_map(ax: Any, fig: Any, title: str, adjustable: str = "datalim") -> None:
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("x east [m]")
    ax.set_ylabel("y north [m]")
    ax.set_aspect("equal", adjustable=adjustable)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()


def _driven(d: Digest) -> np.ndarray:
    return (d.true if d.has_true else d.est).points()


def trajectory_figure(d: Digest) -> tuple[Any, dict[str, Any]]:
    """The whole mission: reference, planned paths, driven (true and estimated), GNSS fixes, stops."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 7.5), dpi=DPI)
    _draw_world(ax, d)
    planned = _planned_paths(ax, d)
    gx, gy = gnss_local(d)
    if gx.size:
        # markers only, small and hollow, under the paths: at 10 Hz the fixes would otherwise read as a line
        ax.plot(gx, gy, linestyle="none", marker="o", ms=2.5, mfc="none", mec="0.55", mew=0.6, zorder=1,
                label=GNSS_LABEL)  # fmt: skip
    est = d.est.points()
    ax.plot(est[:, 0], est[:, 1], "-", color="tab:orange", lw=1.0, alpha=0.9, label="estimated")
    if d.has_true:
        tr = d.true.points()
        ax.plot(tr[:, 0], tr[:, 1], "-", color="tab:blue", lw=1.6, label="driven (true)")
    stopped = d.stopped.points()
    if stopped.shape[0]:
        ax.plot(stopped[:, 0], stopped[:, 1], ".", color="tab:red", ms=3, label="stopped")
    s = d.summary or {}
    for mg in moved_goals(s.get("notes") or ()):
        (fx, fy), (tx, ty) = mg.from_xy_m, mg.to_xy_m
        ax.annotate("", (tx, ty), (fx, fy), arrowprops={"arrowstyle": "->", "color": "tab:purple", "lw": 1.2})
        ax.plot([tx], [ty], "X", color="tab:purple", ms=9, mec="k", mew=0.6, zorder=5,
                label=f"goal {mg.goal} moved {mg.distance_m:.2f} m: {mg.reason}")  # fmt: skip
    title = f"{d.run_info.get('scenario', '?')}: controller {s.get('controller', '?')}, planner {s.get('planner', '?')}"
    title += f"\ngoals {s.get('goals_reached', '?')}/{s.get('goals_total', '?')}, {d.n_ticks} ticks"
    _finish_map(ax, fig, title)
    return fig, {"planned_paths": planned, "gnss_fixes": d.gnss.n, "gnss_drawn": int(gx.size),
                 "stopped_ticks": d.stopped.n}  # fmt: skip


def trajectory(d: Digest, path: Path) -> dict[str, Any]:
    fig, facts = trajectory_figure(d)
    _save(fig, path)
    return facts


def digest_coverage(d: Digest) -> Coverage | None:
    """The record's coverage (forestnav.coverage.measure): the recorded profile's tool swept along the kept
    path (true, else estimated: `Digest.trail`) against the recorded mission's target minus the keep-outs of
    its obstacles. None without a mission or a path. A profile or mission this forestnav cannot read back
    leaves the default tool and the waypoint target."""
    m, poses = d.mission, d.trail.poses()
    if m is None or poses.shape[0] == 0:
        return None
    from forestnav.config.mission import parse_mission
    from forestnav.config.profile import MachineProfile, parse_profile
    from forestnav.core.errors import ForestnavError

    setup = d.setup or {}
    profile, area = MachineProfile(), None
    try:
        if "profile" in setup:
            profile = parse_profile(setup["profile"], f"{d.path} (recorded profile)")
        if "mission" in setup:
            area = parse_mission(setup["mission"], f"{d.path} (recorded mission)").area
    except ForestnavError:
        pass  # an older record: the defaults still draw a map
    segs = m["segments"]
    line = [(segs[0]["x0_m"], segs[0]["y0_m"]), *((s["x1_m"], s["y1_m"]) for s in segs)] if segs else []
    obstacles: list[Any] = []
    if m["obstacles"]:
        from shapely.geometry import Polygon

        obstacles = [Polygon(ob) for ob in m["obstacles"] if len(ob) >= 3]
    return run_coverage(poses[:, 0], poses[:, 1], poses[:, 2], area=area, line_xy=line, obstacles=obstacles,
                        geometry=profile.geometry, grid=profile.grid_config())  # fmt: skip


def coverage_figure(d: Digest) -> tuple[Any, dict[str, Any]] | None:
    """The coverage map: worked, overlap and missed cells of the target, with the path the tool swept."""
    cov = digest_coverage(d)
    if cov is None:
        return None
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 7.5), dpi=DPI)
    facts = draw_coverage(ax, cov)
    _draw_world(ax, d)
    poses = d.trail.poses()
    which = "true" if d.has_true else "estimated"
    ax.plot(poses[:, 0], poses[:, 1], "-", color="tab:blue", lw=1.0, label=f"driven ({which})")
    pct = "n/a" if cov.coverage_pct is None else f"{cov.coverage_pct:.1f} %"
    title = (f"Coverage: {pct} of the coverable target ({cov.coverable_m2:.1f} m2), {cov.uncovered_m2:.1f} m2"
             f" missed\n{which} path, {cov.map.cell_m * 100:.0f} cm cells")  # fmt: skip
    _finish_map(ax, fig, title)
    return fig, {**facts, "path": which, "poses": int(poses.shape[0]), "coverable_m2": cov.coverable_m2}


def coverage(d: Digest, path: Path) -> dict[str, Any] | None:
    got = coverage_figure(d)
    if got is None:
        return None
    fig, facts = got
    _save(fig, path)
    return facts


def per_goal_figure(d: Digest, goal: int) -> tuple[Any, dict[str, Any]]:
    """One goal's leg, zoomed: its reference segment, what was driven while it was the goal, its CTE indices.

    `goal` is the record's 0-based index; the figure and the facts say goal_number(goal).
    """
    plt = _plt()
    leg = d.goals.get(goal)
    number = goal_number(goal)
    fig, ax = plt.subplots(figsize=(6.5, 5.5), dpi=DPI)
    _draw_world(ax, d, label=False)
    seg = d.mission["segments"][goal] if d.mission is not None else None
    if seg is not None:
        ax.plot([seg["x0_m"], seg["x1_m"]], [seg["y0_m"], seg["y1_m"]], "-", color="tab:green", lw=2.0, alpha=0.5,
                label=f"leg to goal {number}")  # fmt: skip
    _planned_paths(ax, d, goal)
    xy = leg.path.points() if leg is not None else np.zeros((0, 2))
    ax.plot(xy[:, 0], xy[:, 1], "-", color="tab:blue", lw=1.6, label="driven")
    ix = leg.cte.result() if leg is not None else Indices().result()
    if leg is not None and leg.ticks:
        pad = 1.5  # metres round the leg
        ex = [seg["x0_m"], seg["x1_m"]] if seg is not None else []
        ey = [seg["y0_m"], seg["y1_m"]] if seg is not None else []
        ax.set_xlim(min(leg.lo[0], *ex) - pad, max(leg.hi[0], *ex) + pad)
        ax.set_ylim(min(leg.lo[1], *ey) - pad, max(leg.hi[1], *ey) + pad)
    span = f"{leg.t0_s:.1f}-{leg.t1_s:.1f} s" if leg is not None and leg.ticks else "never the goal"
    cte = (
        "no tracked samples"
        if ix["n"] == 0
        else f"CTE mean {100 * ix['mean_m']:.1f} cm, max {100 * ix['max_m']:.1f} cm"
    )
    _finish_map(ax, fig, f"goal {number} ({span})\n{cte}", adjustable="box")
    return fig, {"goal": number, "ticks": leg.ticks if leg is not None else 0, **ix}


def per_goal(d: Digest, goal: int, path: Path) -> dict[str, Any]:
    fig, facts = per_goal_figure(d, goal)
    _save(fig, path)
    return facts


def cte_over_time(d: Digest, path: Path) -> dict[str, Any]:
    plt = _plt()
    t, cte = d.cte.series()
    ix = d.cte_indices.result()
    fig, ax = plt.subplots(figsize=(9, 3.8), dpi=DPI)
    ax.plot(t, 100 * cte, "-", color="tab:blue", lw=1.0, label="cross-track error (tracking)")
    if ix["n"]:
        ax.axhline(100 * ix["mean_m"], color="tab:green", ls="--", lw=1, label=f"mean {100 * ix['mean_m']:.1f} cm")
        ax.axhline(100 * ix["p95_m"], color="tab:orange", ls="--", lw=1, label=f"p95 {100 * ix['p95_m']:.1f} cm")
    for tg in d.goal_changes_s:
        ax.axvline(tg, color="0.7", lw=0.8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("CTE [cm]")
    ax.set_xlim(d.t_first_s, d.t_last_s)  # the whole run, so the untracked stretches show as gaps
    ax.set_title(
        "Cross-track error to the waypoint segment (gaps: aligning or stopped; grey lines: new goal)", fontsize=10
    )
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    _save(fig, path)
    return ix


LEVEL_LABEL = "track level\n(PWM 0..255, sign = direction)"


def speeds_figure(d: Digest) -> tuple[Any, dict[str, Any]]:
    """Linear and angular speed (command, wanted, true or estimated) and the track levels over time."""
    plt = _plt()
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), dpi=DPI, sharex=True)
    a0, a1, a2 = axes
    lines = (
        (a0, "cmd_wanted_v_mps", dict(color="0.6", lw=1.0, label="wanted (before safety)")),
        (a0, "cmd_v_mps", dict(color="tab:blue", lw=1.2, label="command")),
        (a0, "v_mps", dict(color="tab:orange", lw=1.0, alpha=0.8, label="estimated")),
        (a0, "true_v_mps", dict(color="k", lw=0.8, alpha=0.7, label="true")),
        (a1, "cmd_wanted_w_radps", dict(color="0.6", lw=1.0, label="wanted")),
        (a1, "cmd_w_radps", dict(color="tab:blue", lw=1.2, label="command")),
        (a1, "w_radps", dict(color="tab:orange", lw=1.0, alpha=0.8, label="estimated")),
        (a1, "true_w_radps", dict(color="k", lw=0.8, alpha=0.7, label="true")),
        (a2, "cmd_left_level", dict(color="tab:purple", lw=1.0, label="left track")),
        (a2, "cmd_right_level", dict(color="tab:cyan", lw=1.0, label="right track")),
    )
    for ax, key, style in lines:
        if key in d.series:
            t, v = d.series[key].series()
            ax.plot(t, v, **style)
    a0.set_ylabel("v [m/s]")
    a1.set_ylabel("w [rad/s]")
    a2.axhline(0.0, color="0.4", lw=0.6)
    a2.set_ylabel(LEVEL_LABEL)  # levels are signed: negative drives the track backwards
    a2.set_xlabel("time [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    a0.set_title("Speeds and commands", fontsize=10)
    fig.tight_layout()
    lv = [abs(m[k]) for m in (d.maxima, d.minima) for k in ("cmd_left_level", "cmd_right_level") if k in m]
    return fig, {
        "v_cmd_max_mps": d.maxima.get("cmd_v_mps"),
        "level_abs_max": int(max(lv)) if lv else None,
        "level_min": d.minima.get("cmd_left_level"),
    }


def speeds(d: Digest, path: Path) -> dict[str, Any]:
    fig, facts = speeds_figure(d)
    _save(fig, path)
    return facts


def heading(d: Digest, path: Path) -> dict[str, Any]:
    """Raw (compass alone), filtered (the estimator) and true heading, unwrapped, in degrees."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 3.8), dpi=DPI)
    t, raw = d.heading_raw.series()
    ax.plot(t, np.degrees(raw), ".", color="0.6", ms=2, label="raw (compass)")
    t, ref = d.heading_filtered.series()
    ax.plot(t, np.degrees(ref), "-", color="tab:blue", lw=1.2, label="filtered")
    err = None
    if d.heading_err_n:
        t, true = d.heading_true.series()
        ax.plot(t, np.degrees(true), "-", color="k", lw=0.8, alpha=0.7, label="true")
        err = float(np.degrees(math.sqrt(d.heading_sq_err / d.heading_err_n)))
    ax.set_xlabel("time [s]")
    ax.set_ylabel("yaw [deg, ENU]")
    title = "Heading: raw compass, filtered, true"
    if err is not None:
        title += f" (filtered RMS error {err:.2f} deg)"
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    _save(fig, path)
    return {"raw_samples": d.heading_raw_n, "filtered_rms_error_deg": err}


def occupancy(d: Digest, path: Path) -> dict[str, Any] | None:
    """The occupancy grid at the end with the path over it; None when there is no map to draw."""
    snap = d.grid
    if snap is None:
        return None
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 7.5), dpi=DPI)
    shown = np.ma.masked_equal(snap.values, 0)
    im = ax.imshow(shown, origin="lower", extent=snap.extent, cmap="Greys", vmin=0, vmax=100, interpolation="nearest")
    fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04, label="evidence (0..100, occupied >= 50)")
    _draw_world(ax, d)
    _planned_paths(ax, d)
    xy = _driven(d)
    ax.plot(xy[:, 0], xy[:, 1], "-", color="tab:blue", lw=1.4, label="driven")
    occupied = int((snap.values >= 50).sum())
    wps = np.asarray((d.mission or {}).get("waypoints", []), dtype=float).reshape(-1, 2)
    lo = np.fmin(d.extent_lo, wps.min(axis=0)) if wps.size else d.extent_lo
    hi = np.fmax(d.extent_hi, wps.max(axis=0)) if wps.size else d.extent_hi
    ax.set_xlim(lo[0] - 5, hi[0] + 5)
    ax.set_ylim(lo[1] - 5, hi[1] + 5)
    how = "recorded" if snap.source == "recorded" else "rebuilt from the recorded LiDAR boxes"
    title = f"Occupancy grid at {snap.t_s:.1f} s ({how}),\n{snap.resolution_m:.2f} m cells, {occupied} occupied"
    _finish_map(ax, fig, title, adjustable="box")
    _save(fig, path)
    return {"source": snap.source, "occupied_cells": occupied, "t_s": snap.t_s}


def safety_timeline(d: Digest, path: Path) -> dict[str, Any]:
    """Action and stop reason per tick as coloured bands, with e-stop, person in radius and GNSS fix mode."""
    plt = _plt()
    dt = d.dt_s
    fig, ax = plt.subplots(figsize=(9, 3.6), dpi=DPI)
    rows = {"action": 4, "stop reason": 3, "E-STOP": 2, "person": 1, "GNSS fix": 0}
    colors: dict[str, tuple[dict[str, str], str | None]] = {
        "action": (ACTION_COLORS, None),
        "stop reason": (REASON_COLORS, "#444444"),
        "E-STOP": ({"pressed": "#d62728"}, None),
        "person": ({"in": "#e377c2"}, None),
        "GNSS fix": (FIX_COLORS, None),
    }
    merged = 0
    for name, row in rows.items():
        table, default = colors[name]
        bands = d.bands[name]
        merged = max(merged, bands.merged)
        spans: dict[str, list[tuple[float, float]]] = {}
        for run in bands.runs:
            c = table.get(run.value, default) if run.value else None
            if c is not None:
                spans.setdefault(c, []).append((run.t0_s, run.t1_s - run.t0_s + dt))
        for c, xs in spans.items():  # one artist per colour: a long run has many bands
            ax.broken_barh(xs, (row - 0.4, 0.8), color=c)
    ax.set_yticks(list(rows.values()), list(rows.keys()))
    ax.set_ylim(-0.7, 4.7)
    ax.set_xlabel("time [s]")
    title = "Safety timeline (action green go / orange slow / red stop; reasons coloured; fix green = RTK fixed)"
    if merged:
        title += f"\n(a band here joins up to {2**merged} runs and shows the most severe state among them)"
    ax.set_title(title, fontsize=9)
    from matplotlib.patches import Patch

    seen = sorted({r.value for r in d.bands["stop reason"].runs if r.value})
    if seen:
        ax.legend(handles=[Patch(color=REASON_COLORS.get(r, "#444444"), label=r) for r in seen], loc="upper right",
                  fontsize=7, ncol=min(4, len(seen)))  # fmt: skip
    ax.grid(True, axis="x", alpha=0.3)
    fig.tight_layout()
    _save(fig, path)
    events = [(r.t0_s, r.t1_s + dt, r.value) for r in d.stop_events.runs]
    return {"stop_events": events, "stop_events_unlisted": d.stop_events.dropped}
