"""Trajectory plot of a run: reference segments, the path driven, obstacles, waypoints, people paths,
the goals the planner moved (a goal inside an obstacle moves back along its line to a free point;
the navigator notes it in the run summary's `notes`), and under them the coverage map (worked, overlap,
missed: forestnav.coverage.measure)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from forestnav.coverage.measure import Coverage
from forestnav.report.coverage_map import draw_coverage
from forestnav.report.notes import moved_goals
from forestnav.sim.runner import RunResult


def trajectory_figure(result: RunResult, title: str | None = None) -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon as MplPolygon

    sc = result.scenario
    fig, ax = plt.subplots(figsize=(7, 7), dpi=110)
    cov = run_coverage_of(result)
    draw_coverage(ax, cov)
    for i, seg in enumerate(result.segments):
        ax.plot(
            [seg.x0_m, seg.x1_m],
            [seg.y0_m, seg.y1_m],
            "--",
            color="0.45",
            lw=1.2,
            label="reference" if i == 0 else None,
        )
    for i, ob in enumerate(sc.world.obstacles):
        xs, ys = ob.geometry.exterior.xy
        ax.add_patch(
            MplPolygon(
                list(zip(xs, ys, strict=True)),
                closed=True,
                fc="#8b5a2b",
                ec="k",
                alpha=0.7,
                label="obstacle" if i == 0 else None,
            )
        )
    for i, person in enumerate(sc.world.people):
        px, py = zip(*person.path, strict=True)
        ax.plot(px, py, ":", color="tab:red", lw=1.5, label="person path" if i == 0 else None)
    tr = result.trace
    ax.plot(tr.x_m, tr.y_m, "-", color="tab:blue", lw=1.6, label="driven (true)")
    wx, wy = zip(*sc.waypoints, strict=True)
    ax.plot(wx, wy, "o", color="tab:green", ms=7, label="goals (numbered from 1)")
    for k, (x, y) in enumerate(sc.waypoints):
        ax.annotate(f"{k + 1}", (x, y), textcoords="offset points", xytext=(6, 6), fontsize=8, color="tab:green")
    for mg in moved_goals(result.summary.get("notes") or ()):
        (fx, fy), (tx, ty) = mg.from_xy_m, mg.to_xy_m
        ax.annotate("", (tx, ty), (fx, fy), arrowprops={"arrowstyle": "->", "color": "tab:purple", "lw": 1.2})
        ax.plot([tx], [ty], "X", color="tab:purple", ms=9, mec="k", mew=0.6, zorder=5,
                label=f"goal {mg.goal} moved {mg.distance_m:.2f} m: {mg.reason}")  # fmt: skip
    ax.plot([sc.start.x_m], [sc.start.y_m], "s", color="k", ms=7, label="start")
    stops = [(x, y) for x, y, a in zip(tr.x_m, tr.y_m, tr.action, strict=True) if a == "stop"]
    if stops:
        sx, sy = zip(*stops, strict=True)
        ax.plot(sx, sy, ".", color="tab:orange", ms=4, label="stopped")
    s = result.summary
    cte = s.get("cte_mean_m")
    subtitle = f"controller {s['controller']}, planner {s['planner']}, seed {s['seed']}"
    if cte is not None:
        subtitle += (
            f"\nCTE mean {100 * cte:.1f} cm, max {100 * s['cte_max_m']:.1f} cm,"
            f" goals {s['goals_reached']}/{s['goals_total']}"
        )
    if cov.coverage_pct is not None:
        over = "n/a" if cov.overlap_pct is None else f"{cov.overlap_pct:.1f} %"
        subtitle += f"\ncoverage {cov.coverage_pct:.1f} %, {cov.uncovered_m2:.1f} m2 missed, overlap {over}"
    ax.set_title((title or sc.name) + "\n" + subtitle, fontsize=10)
    ax.set_xlabel("x east [m]")
    ax.set_ylabel("y north [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    return fig


def run_coverage_of(result: RunResult) -> Coverage:
    """The run's coverage: the one the run measured, else measured now from its trace."""
    if result.coverage is not None:
        return result.coverage
    from forestnav.sim.runner import trace_coverage

    return trace_coverage(result.scenario, result.profile or result.scenario.profile, result.trace)


def plot_trajectory(result: RunResult, path: Path, title: str | None = None) -> None:
    import matplotlib.pyplot as plt

    fig = trajectory_figure(result, title)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
