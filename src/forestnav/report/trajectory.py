"""Trajectory plot of a run: reference segments, the path driven, obstacles, waypoints, people paths."""

from __future__ import annotations

from pathlib import Path

from forestnav.sim.runner import RunResult


def plot_trajectory(result: RunResult, path: Path, title: str | None = None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon as MplPolygon

    sc = result.scenario
    fig, ax = plt.subplots(figsize=(7, 7), dpi=110)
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
    ax.plot(wx, wy, "o", color="tab:green", ms=7, label="waypoints")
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
    ax.set_title((title or sc.name) + "\n" + subtitle, fontsize=10)
    ax.set_xlabel("x east [m]")
    ax.set_ylabel("y north [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
