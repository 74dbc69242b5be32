"""What the report's figures draw, checked on the artists: goal numbers from 1, the antenna fixes as
markers, the level axis's label, the moved goal; the page's captions; the progress bar."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import pytest

from forestnav.cli import main
from forestnav.report import figures as F
from forestnav.report.digest import digest_record
from forestnav.report.html import write_report


@pytest.fixture(scope="module")
def digest(recorded: tuple[Path, dict[str, object]]) -> Any:
    return digest_record(recorded[0])


def _line(ax: Any, label_start: str) -> Any:
    found = [ln for ln in ax.get_lines() if str(ln.get_label()).startswith(label_start)]
    assert len(found) == 1, [ln.get_label() for ln in ax.get_lines()]
    return found[0]


def test_antenna_fixes_are_small_markers_without_a_line_and_the_legend_says_so(digest: Any) -> None:
    fig, facts = F.trajectory_figure(digest)
    ax = fig.axes[0]
    fixes = _line(ax, "GNSS antenna fixes")
    assert fixes.get_linestyle() == "None" and fixes.get_marker() == "o" and fixes.get_markersize() <= 3
    assert fixes.get_markerfacecolor() == "none"  # hollow: the paths under them stay visible
    assert "markers, not a path" in fixes.get_label()
    assert fixes.get_label() in [t.get_text() for t in ax.get_legend().get_texts()]
    assert facts["gnss_fixes"] == len(fixes.get_xdata()) == facts["gnss_drawn"] > 100
    assert fixes.get_zorder() < _line(ax, "driven (true)").get_zorder()


def test_the_level_axis_says_what_is_plotted_signed_levels(digest: Any) -> None:
    fig, facts = F.speeds_figure(digest)
    label = fig.axes[2].get_ylabel()
    assert "[0..255]" not in label and "sign = direction" in label and "PWM 0..255" in label
    # the turn to goal 2 spins in place: one track runs backwards, so the levels go below zero
    assert facts["level_min"] < -50 and facts["level_abs_max"] <= 255
    lo, _hi = fig.axes[2].get_ylim()
    assert lo < facts["level_min"]


def test_goals_count_from_1_on_the_figures(digest: Any) -> None:
    fig, facts = F.per_goal_figure(digest, 0)  # the record's goal_index 0: the first waypoint
    assert facts["goal"] == 1
    assert fig.axes[0].get_title().startswith("goal 1 (")
    assert "leg to goal 1" in [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    fig, _ = F.trajectory_figure(digest)
    numbers = sorted(t.get_text() for t in fig.axes[0].texts)
    assert numbers == ["1", "2"]  # the waypoints' annotations


def test_the_page_and_the_log_count_goals_from_1(recorded: tuple[Path, dict[str, object]], tmp_path: Path) -> None:
    rep = write_report(recorded[0], tmp_path / "rep")
    page = rep.index.read_text()
    assert {"goal_1", "goal_2"} <= set(rep.figures) and "goal_0" not in rep.figures
    assert "<tr><td>goal 1</td>" in page and "<tr><td>goal 2</td>" in page
    assert "Goal 1: its leg, zoomed" in page and "Goal 2: its leg, zoomed" in page
    assert not re.search(r"[Gg]oal[ _]0\b", page)
    reached = re.findall(r"<td>mission</td><td>(goal \d+ reached)</td>", page)
    assert reached == ["goal 1 reached", "goal 2 reached"]


def test_a_moved_goal_is_drawn_in_the_reports_trajectory(digest: Any) -> None:
    note = "goal 2: goal (10.00, 4.00) m inside an obstacle; moved 1.50 m back along the line to (10.00, 2.50) m"
    digest.summary = {**(digest.summary or {}), "notes": [note]}
    try:
        fig, _ = F.trajectory_figure(digest)
    finally:
        digest.summary = {k: v for k, v in digest.summary.items() if k != "notes"}
    moved = _line(fig.axes[0], "goal 2 moved 1.50 m: inside an obstacle")
    assert moved.get_marker() == "X" and list(moved.get_xdata()) == [10.0] and list(moved.get_ydata()) == [2.5]


def test_the_progress_bar_shows_on_a_terminal_only(recorded: tuple[Path, dict[str, object]], tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str],
                                                   monkeypatch: pytest.MonkeyPatch) -> None:  # fmt: skip
    assert main(["report", str(recorded[0]), "--out", str(tmp_path / "piped")]) == 0
    assert capsys.readouterr().err == ""  # stderr is not a terminal here: no bar
    from forestnav.core import progress

    monkeypatch.setattr(progress, "wanted", lambda json_output=False, stream=None: True)
    assert main(["report", str(recorded[0]), "--out", str(tmp_path / "tty")]) == 0
    captured = capsys.readouterr()
    assert "report: reading" in captured.err and "report: figures" in captured.err
    assert "report:" in captured.out and "report: reading" not in captured.out


def test_a_damaged_chunk_exits_2_with_one_line(recorded: tuple[Path, dict[str, object]], tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:  # fmt: skip
    data = bytearray(recorded[0].read_bytes())
    mid = len(data) // 2
    data[mid : mid + 64] = bytes(64)  # zeros over compressed bytes inside a chunk
    bad = tmp_path / "damaged.mcap"
    bad.write_bytes(bytes(data))
    assert main(["report", str(bad), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("forestnav: error: ") and str(bad) in err[0], err
