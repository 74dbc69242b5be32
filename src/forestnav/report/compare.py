"""Controller comparison: run every controller on every seed of a scenario, aggregate the
cross-track indices over seeds (mean ± sample sd), and draw the thesis's comparison
figures — grouped bars of the indices per controller (Figure 118) and the trajectories
(Figure 117)."""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from forestnav.sim.runner import RunResult, simulate
from forestnav.sim.scenario import Scenario

METRICS = ("cte_mean_m", "cte_max_m", "cte_var_m2", "cte_p95_m", "sim_time_s")


@dataclass(frozen=True)
class Stat:
    mean: float | None
    sd: float | None
    n: int

    def as_dict(self) -> dict[str, float | int | None]:
        return {"mean": self.mean, "sd": self.sd, "n": self.n}


def mean_sd(values: Iterable[float | None]) -> Stat:
    """Mean and sample standard deviation of the values that exist (sd 0 for one value)."""
    xs = [float(v) for v in values if v is not None]
    if not xs:
        return Stat(None, None, 0)
    m = sum(xs) / len(xs)
    sd = math.sqrt(sum((x - m) ** 2 for x in xs) / (len(xs) - 1)) if len(xs) > 1 else 0.0
    return Stat(m, sd, len(xs))


@dataclass(frozen=True)
class ControllerStats:
    controller: str
    runs: int
    completed: int
    collisions: int
    stats: Mapping[str, Stat]

    @property
    def completion_rate(self) -> float:
        return self.completed / self.runs if self.runs else 0.0

    def as_dict(self) -> dict[str, Any]:
        return {
            "runs": self.runs,
            "completed": self.completed,
            "completion_rate": self.completion_rate,
            "collisions": self.collisions,
            **{k: s.as_dict() for k, s in self.stats.items()},
        }


def aggregate(summaries: Sequence[Mapping[str, Any]], controllers: Sequence[str]) -> list[ControllerStats]:
    out = []
    for name in controllers:
        rows = [s for s in summaries if s["controller"] == name]
        out.append(
            ControllerStats(
                controller=name,
                runs=len(rows),
                completed=sum(1 for s in rows if s["completed"]),
                collisions=sum(int(s["collisions"]) for s in rows),
                stats={k: mean_sd(s.get(k) for s in rows) for k in METRICS},
            )
        )
    return out


@dataclass(frozen=True)
class _Job:
    scenario: Scenario
    controller: str
    seed: int
    keep_trace: bool


def _run_job(job: _Job) -> tuple[dict[str, Any], RunResult | None]:
    try:
        result = simulate(job.scenario, controller=job.controller, seed=job.seed)
    except Exception as err:
        # One failed run is a result of the comparison (not completed, error noted), not the end of it.
        partial: RunResult | None = getattr(err, "partial_result", None)
        if partial is None:
            raise
        result = partial
    return result.summary, (result if job.keep_trace else None)


def run_comparison(
    scenario: Scenario,
    controllers: Sequence[str],
    seeds: Sequence[int],
    *,
    jobs: int = 1,
    keep_traces: bool = False,
    on_done: Callable[[int, int, dict[str, Any]], None] | None = None,
) -> tuple[list[dict[str, Any]], dict[str, RunResult]]:
    """Every controller on every seed. Returns the run summaries (in controller, seed order)
    and, with `keep_traces`, the first seed's full result per controller for plotting."""
    work = [_Job(scenario, c, s, keep_traces and s == seeds[0]) for c in controllers for s in seeds]
    summaries: list[dict[str, Any]] = []
    kept: dict[str, RunResult] = {}

    def take(i: int, summary: dict[str, Any], result: RunResult | None) -> None:
        summaries.append(summary)
        if result is not None:
            kept[summary["controller"]] = result
        if on_done is not None:
            on_done(i + 1, len(work), summary)

    if jobs <= 1:
        for i, job in enumerate(work):
            take(i, *_run_job(job))
    else:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            for i, (summary, result) in enumerate(pool.map(_run_job, work)):
                take(i, summary, result)
    return summaries, kept


def _pm(stat: Stat, scale: float, digits: int) -> str:
    if stat.mean is None or stat.sd is None:
        return "n/a"
    return f"{stat.mean * scale:.{digits}f} ± {stat.sd * scale:.{digits}f}"


TABLE_COLUMNS = (
    ("controller", None, 0, 0),
    ("completed", None, 0, 0),
    ("collisions", None, 0, 0),
    ("cte mean [cm]", "cte_mean_m", 100.0, 2),
    ("cte max [cm]", "cte_max_m", 100.0, 2),
    ("cte var [cm²]", "cte_var_m2", 1e4, 2),
    ("cte p95 [cm]", "cte_p95_m", 100.0, 2),
    ("time [s]", "sim_time_s", 1.0, 1),
)


def format_table(rows: Sequence[ControllerStats]) -> str:
    """Fixed-width text table, one line per controller, mean ± sd over seeds."""
    cells = [[h for h, *_ in TABLE_COLUMNS]]
    for r in rows:
        line = [r.controller, f"{r.completed}/{r.runs}", str(r.collisions)]
        line += [_pm(r.stats[key], scale, digits) for _, key, scale, digits in TABLE_COLUMNS[3:] if key is not None]
        cells.append(line)
    widths = [max(len(row[i]) for row in cells) for i in range(len(TABLE_COLUMNS))]
    text = [
        "  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(row, widths, strict=True)))
        for row in cells
    ]
    text.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(text)


def write_csv(rows: Sequence[ControllerStats], path: Path) -> None:
    """The table in SI units, a mean and an sd column per index."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(
            ["controller", "runs", "completed", "completion_rate", "collisions"]
            + [f"{k}_{part}" for k in METRICS for part in ("mean", "sd")]
        )
        for r in rows:
            vals: list[Any] = [r.controller, r.runs, r.completed, f"{r.completion_rate:.3f}", r.collisions]
            for k in METRICS:
                s = r.stats[k]
                vals += ["" if s.mean is None else f"{s.mean:.6g}", "" if s.sd is None else f"{s.sd:.6g}"]
            w.writerow(vals)


def indices_figure(rows: Sequence[ControllerStats], title: str) -> Any:
    """Grouped bars per controller of the mean, p95 and maximum distance from the line (cm, left panel)
    and its variance (cm², a panel of its own: cm² is not cm), with the seeds' sd as error bars — the
    thesis's Figure 118. The legend sits above the bars, outside the axes, so it covers none of them."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [r.controller for r in rows]
    groups = (("mean", "cte_mean_m", 100.0), ("p95", "cte_p95_m", 100.0), ("max", "cte_max_m", 100.0))
    width = 0.25
    fig, (ax, ax_var) = plt.subplots(
        1, 2, figsize=(max(7.0, 1.7 * len(names) + 3), 4.8), dpi=110,
        gridspec_kw={"width_ratios": (3, 1.4)}, layout="constrained",
    )  # fmt: skip
    xs = list(range(len(names)))
    for k, (label, key, scale) in enumerate(groups):
        means = [(r.stats[key].mean or 0.0) * scale for r in rows]
        sds = [(r.stats[key].sd or 0.0) * scale for r in rows]
        ax.bar([x + (k - 1) * width for x in xs], means, width, yerr=sds, capsize=2, label=label)
    var = [(r.stats["cte_var_m2"].mean or 0.0) * 1e4 for r in rows]
    var_sd = [(r.stats["cte_var_m2"].sd or 0.0) * 1e4 for r in rows]
    ax_var.bar(xs, var, 0.6, yerr=var_sd, capsize=2, color="tab:gray")
    ax.set_xticks(xs, names, rotation=20)
    ax_var.set_xticks(xs, names, rotation=20)
    ax.set_ylabel("distance from the line [cm]")
    ax_var.set_ylabel("variance of the distance [cm²]")
    ax_var.set_title("variance", fontsize=9)
    for a in (ax, ax_var):
        a.grid(True, axis="y", alpha=0.3)
        a.set_ylim(bottom=0.0)
    ax.legend(loc="lower left", bbox_to_anchor=(0.0, 1.01), ncol=3, fontsize=8, borderaxespad=0.0, frameon=False,
              title="bars: mean ± sd over seeds", title_fontsize=8)  # fmt: skip
    fig.suptitle(title, fontsize=10)
    return fig


def plot_indices(rows: Sequence[ControllerStats], path: Path, title: str) -> None:
    """indices_figure, saved as a PNG."""
    import matplotlib.pyplot as plt

    fig = indices_figure(rows, title)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)


def plot_overlay(results: Mapping[str, RunResult], path: Path, title: str) -> None:
    """All controllers' driven paths over the reference lines in one plot (the thesis's Figure 117)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 7), dpi=110)
    first = next(iter(results.values()))
    for i, seg in enumerate(first.segments):
        ax.plot(
            [seg.x0_m, seg.x1_m], [seg.y0_m, seg.y1_m], "--", color="0.3", lw=1.0, label="reference" if i == 0 else None
        )
    for name, r in results.items():
        ax.plot(r.trace.x_m, r.trace.y_m, "-", lw=1.2, label=name)
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("x east [m]")
    ax.set_ylabel("y north [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
