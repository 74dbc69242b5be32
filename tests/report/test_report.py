"""`forestnav report`: the page and its figures from a record; bad files exit 2 with one line."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from mcap.writer import Writer

from forestnav.cli import main
from forestnav.report.html import write_report

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_report_writes_the_page_and_every_figure(recorded: tuple[Path, dict[str, object]], tmp_path: Path) -> None:
    path, summary = recorded
    assert summary["goals_reached"] == 2
    rep = write_report(path, tmp_path / "rep")
    names = {"trajectory", "coverage", "goal_1", "goal_2", "cte", "speeds", "heading", "occupancy", "safety"}
    assert set(rep.figures) == names
    for png in rep.figures.values():
        data = png.read_bytes()
        assert data[:8] == PNG_MAGIC and len(data) > 20_000, png
    page = rep.index.read_text()
    for png in rep.figures.values():
        assert f'src="{png.name}"' in page
    # the indices table: the whole mission's row carries the run's own figures, in cm
    row = re.search(r"<tr><td>whole mission</td><td>(\d+)</td><td>([\d.]+)</td><td>([\d.]+)</td>", page)
    assert row is not None
    assert float(row.group(2)) == pytest.approx(100 * summary["cte_mean_m"], abs=0.006)  # type: ignore[operator]
    assert float(row.group(3)) == pytest.approx(100 * summary["cte_max_m"], abs=0.006)  # type: ignore[operator]
    goals = [rep.facts[f"goal_{g}"] for g in (1, 2)]
    assert sum(g["n"] for g in goals) == int(row.group(1))  # per-goal samples add up to the whole
    # the map was rebuilt from the LiDAR boxes and holds the box: occupied cells around (5, 2.2)
    occ = rep.facts["occupancy"]
    assert occ["source"] == "rebuilt" and occ["occupied_cells"] >= 8


def test_report_draws_the_coverage_map_of_the_runs_own_figures(
    recorded: tuple[Path, dict[str, object]], tmp_path: Path
) -> None:
    path, summary = recorded
    rep = write_report(path, tmp_path / "cov")
    cov = rep.facts["coverage"]
    # the map sweeps the recorded true path kept every 5 cm, the run swept every tick: the same figures, nearly
    assert cov["path"] == "true" and cov["poses"] > 100
    assert cov["coverage_pct"] == pytest.approx(summary["coverage_pct"], abs=0.5)
    assert cov["worked_m2"] == pytest.approx(summary["worked_m2"], rel=0.01)
    assert cov["uncovered_m2"] == pytest.approx(summary["uncovered_m2"], abs=0.3)
    page = rep.index.read_text()
    assert f"<tr><th>coverage of the coverable target</th><td>{summary['coverage_pct']:.1f} %</td></tr>" in page
    assert 'src="coverage.png"' in page


def test_rebuilt_grid_puts_the_obstacle_where_it_is(recorded: tuple[Path, dict[str, object]]) -> None:
    from forestnav.report.digest import digest_record

    snap = digest_record(recorded[0]).grid
    assert snap is not None and snap.source == "rebuilt"
    rows, cols = np.nonzero(snap.values >= 50)
    xs = snap.origin_x_m + (cols + 0.5) * snap.resolution_m
    ys = snap.origin_y_m + (rows + 0.5) * snap.resolution_m
    assert abs(xs.mean() - 5.0) < 0.5 and abs(ys.mean() - 2.2) < 0.5  # the box's centre
    assert xs.min() > 3.5 and xs.max() < 6.5 and ys.min() > 1.0 and ys.max() < 3.5


def test_report_cli_writes_index_html(recorded: tuple[Path, dict[str, object]], tmp_path: Path,
                                      capsys: pytest.CaptureFixture[str]) -> None:  # fmt: skip
    assert main(["report", str(recorded[0]), "--out", str(tmp_path / "cli")]) == 0
    assert (tmp_path / "cli" / "index.html").exists()
    assert "9 figures" in capsys.readouterr().out


def _one_error_line(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("forestnav: error: "), err
    return lines[0]


def test_a_truncated_record_exits_2_with_one_line(recorded: tuple[Path, dict[str, object]], tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:  # fmt: skip
    data = recorded[0].read_bytes()
    for keep in (len(data) // 2, len(data) - 20, 100):
        cut = tmp_path / f"cut{keep}.mcap"
        cut.write_bytes(data[:keep])
        assert "truncated" in _one_error_line(capsys, ["report", str(cut), "--out", str(tmp_path / "x")])


def test_foreign_files_exit_2_with_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = tmp_path / "notes.mcap"
    text.write_text("not a record\n")
    assert "not an MCAP file" in _one_error_line(capsys, ["report", str(text)])
    other = tmp_path / "other.mcap"
    with other.open("wb") as f:  # a valid MCAP from another program
        w = Writer(f)
        w.start("ros2", "someone else")
        sid = w.register_schema("std_msgs/String", "ros2msg", b"string data")
        cid = w.register_channel("/chatter", "cdr", sid)
        w.add_message(cid, 1, b"\x00\x01\x00\x00\x03\x00\x00\x00hi\x00", 1)
        w.finish()
    assert "not a forestnav record" in _one_error_line(capsys, ["report", str(other)])
    assert "file not found" in _one_error_line(capsys, ["report", str(tmp_path / "missing.mcap")])
