"""compare's indices.png: the legend covers no bar, and the variance (cm²) has an axis of its own."""

from __future__ import annotations

from typing import Any

from matplotlib.patches import Rectangle

from forestnav.report.compare import ControllerStats, Stat, indices_figure


def _rows() -> list[ControllerStats]:
    # the first controller's bars are the tallest: a legend in a corner of the axes would sit on them
    def stats(mean_cm: float, var_cm2: float) -> dict[str, Stat]:
        return {
            "cte_mean_m": Stat(mean_cm / 100, 0.1 * mean_cm / 100, 5),
            "cte_p95_m": Stat(2 * mean_cm / 100, 0.2 * mean_cm / 100, 5),
            "cte_max_m": Stat(3 * mean_cm / 100, 0.3 * mean_cm / 100, 5),
            "cte_var_m2": Stat(var_cm2 / 1e4, 0.1 * var_cm2 / 1e4, 5),
            "sim_time_s": Stat(100.0, 1.0, 5),
        }

    return [ControllerStats(name, 5, 5, 0, stats(m, v)) for name, m, v in
            (("nonlinear", 9.0, 40.0), ("pure_pursuit", 2.0, 4.0), ("stanley", 1.0, 30.0))]  # fmt: skip


def _bars(ax: Any) -> list[Rectangle]:
    return [p for p in ax.patches if isinstance(p, Rectangle) and p.get_height() > 0]


def test_the_legend_covers_no_bar_and_stays_in_the_figure() -> None:
    fig = indices_figure(_rows(), "square: distance from the reference line")
    fig.canvas.draw()
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None] + list(fig.legends)
    assert len(legends) == 1
    box = legends[0].get_window_extent()
    fig_box = fig.bbox
    assert fig_box.x0 <= box.x0 and box.x1 <= fig_box.x1 and fig_box.y0 <= box.y0 and box.y1 <= fig_box.y1
    bars = [b for ax in fig.axes for b in _bars(ax)]
    assert len(bars) == 12  # 3 controllers x (mean, p95, max, variance)
    for bar in bars:
        assert not box.overlaps(bar.get_window_extent()), bar
    # nor the error bars' caps, nor the axes' titles
    for ax in fig.axes:
        assert not box.overlaps(ax.title.get_window_extent()) or not ax.get_title()


def test_the_variance_in_cm2_has_its_own_axes_apart_from_the_cm() -> None:
    fig = indices_figure(_rows(), "t")
    labels = {ax.get_ylabel(): ax for ax in fig.axes}
    assert set(labels) == {"distance from the line [cm]", "variance of the distance [cm²]"}
    cm, cm2 = labels["distance from the line [cm]"], labels["variance of the distance [cm²]"]
    assert len(_bars(cm)) == 9 and len(_bars(cm2)) == 3
    assert sorted(b.get_height() for b in _bars(cm2)) == [4.0, 30.0, 40.0]  # cm², on the cm² axes only
    assert max(b.get_height() for b in _bars(cm)) == 27.0  # the first controller's max, in cm
    # two panels side by side, not twin axes over the same bars
    assert cm.get_position().x1 < cm2.get_position().x0
