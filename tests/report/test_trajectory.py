"""`run --out`'s trajectory.png draws a goal the planner moved out of an obstacle, and why."""

from __future__ import annotations

from pathlib import Path

import pytest

from forestnav.report.notes import MovedGoal, moved_goals
from forestnav.report.trajectory import plot_trajectory, trajectory_figure
from forestnav.sim.runner import simulate
from forestnav.sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]


def test_moved_goals_are_read_from_the_navigators_notes() -> None:
    notes = [
        "goal 2: goal (15.00, 12.00) m inside an obstacle; moved 2.88 m back along the line to (15.00, 9.12) m",
        "goal 2: goal (15.00, 12.00) m inside an obstacle; moved 2.50 m back along the line to (15.00, 9.50) m",
        "goal 3: no path (boxed in)",
        "goal 4: start (1.00, 2.00) m moved out of a safety zone; goal (-3.50, 7.25) m inside an obstacle; "
        "moved 0.75 m back along the line to (-3.50, 6.50) m",
    ]
    assert moved_goals(notes) == [
        MovedGoal(2, (15.0, 12.0), (15.0, 9.12), 2.88, "inside an obstacle"),  # the first move of goal 2
        MovedGoal(4, (-3.5, 7.25), (-3.5, 6.5), 0.75, "inside an obstacle"),
    ]


@pytest.fixture(scope="module")
def goal_in_obstacle() -> object:
    return simulate(load_scenario(ROOT / "scenarios" / "planning" / "goal_in_obstacle.yaml"))


def test_trajectory_png_marks_the_moved_goal_and_its_reason(goal_in_obstacle: object, tmp_path: Path) -> None:
    result = goal_in_obstacle
    fig = trajectory_figure(result)  # type: ignore[arg-type]
    ax = fig.axes[0]
    moved = [ln for ln in ax.get_lines() if str(ln.get_label()).startswith("goal 2 moved")]
    assert len(moved) == 1
    (mx,), (my,) = moved[0].get_xdata(), moved[0].get_ydata()
    assert (mx, my) == (15.0, pytest.approx(9.12, abs=0.01))  # back along the line from (15, 12)
    assert moved[0].get_marker() == "X"
    assert "inside an obstacle" in moved[0].get_label()
    assert moved[0].get_label() in [t.get_text() for t in ax.get_legend().get_texts()]
    arrows = [a for a in ax.texts if getattr(a, "xy", None) == (15.0, pytest.approx(9.12, abs=0.01))]
    assert arrows and arrows[0].xyann == (15.0, 12.0)  # from the waypoint to where it went
    plot_trajectory(result, tmp_path / "trajectory.png")  # type: ignore[arg-type]
    assert (tmp_path / "trajectory.png").stat().st_size > 20_000


def test_trajectory_png_draws_the_coverage_map_under_the_paths(goal_in_obstacle: object) -> None:
    result = goal_in_obstacle
    fig = trajectory_figure(result)  # type: ignore[arg-type]
    ax = fig.axes[0]
    (image,) = ax.get_images()
    cov = result.coverage  # type: ignore[attr-defined]
    assert image.get_extent() == list(cov.map.extent) and image.get_zorder() < min(ln.get_zorder() for ln in ax.lines)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert f"missed: {cov.uncovered_m2:.1f} m2" in labels
    assert any(lb.startswith("worked: ") for lb in labels)
    assert any(lb.startswith("overlap (2+ passes)") for lb in labels)
    assert f"coverage {cov.coverage_pct:.1f} %" in ax.get_title()
