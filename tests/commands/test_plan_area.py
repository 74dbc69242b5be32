"""`forestnav plan-area`: a mission that loads, the summary as the last line, and each bad input one line, exit 2."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from forestnav.cli import main
from forestnav.config.mission import load_mission

ROOT = Path(__file__).resolve().parents[2]
STAND = ROOT / "scenarios" / "coverage" / "stand.geojson"
RECTANGLE_YAML = """\
# a plan-area input: a polygon in local metres
name: rectangle
datum: {lat: 40.2033, lon: -8.4103}
boundary: [[0, 0], [20, 0], [20, 12], [0, 12]]
"""
DATUM = "40.2033,-8.4103"


def cli(capsys: pytest.CaptureFixture[str], argv: list[str]) -> tuple[int, str, str]:
    code = main(["plan-area", *argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def rectangle(tmp_path: Path) -> Path:
    path = tmp_path / "rectangle.yaml"
    path.write_text(RECTANGLE_YAML)
    return path


def test_a_yaml_area_gives_a_mission_that_loads_and_the_summary_last(
    tmp_path: Path, rectangle: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out_file = tmp_path / "mission.yaml"
    code, out, err = cli(capsys, [str(rectangle), "--tool-width", "1.2", "--out", str(out_file), "--json"])
    assert code == 0 and err == ""
    summary = json.loads(out.strip().splitlines()[-1])
    assert summary["area_m2"] == pytest.approx(240.0) and summary["swaths"] == 7  # ceil((12 - 4.5) / 1.1)
    assert summary["predicted_coverage_pct"] >= 99.0 and summary["angle_deg"] == 0.0
    m = load_mission(out_file)
    assert m.area is not None and m.area.polygon().area == pytest.approx(240.0)
    assert len(m.waypoints) == summary["waypoints"] and m.geofence is not None and m.has_datum
    assert m.datum == (40.2033, -8.4103)  # the area file's datum


def test_geojson_with_a_datum_and_the_options_are_used(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = cli(capsys, [str(STAND), "--tool-width", "1.2", "--datum", DATUM, "--angle", "90",
                                "--order", "snake", "--headland", "auto", "--json"])  # fmt: skip
    assert code == 0
    s = json.loads(out.strip().splitlines()[-1])
    assert s["area_m2"] == pytest.approx(1030.21, abs=0.05) and s["angle_deg"] == 90.0 and s["order"] == "snake"
    assert s["ring_passes"] >= 5  # 2 round the outer edge, the rest round the holes (one merges with the edge)


def test_a_keep_out_file_is_cut_out(tmp_path: Path, rectangle: Path, capsys: pytest.CaptureFixture[str]) -> None:
    keep = tmp_path / "keep.yaml"
    keep.write_text("keep_out: [[[8, 4], [12, 4], [12, 8], [8, 8]]]\n")
    code, out, _ = cli(capsys, [str(rectangle), "--tool-width", "1.2", "--keep-out", str(keep), "--json"])
    assert code == 0
    s = json.loads(out.strip().splitlines()[-1])
    assert s["area_m2"] == pytest.approx(240.0 - 16.0) and s["keep_outs"] == 1


BOWTIE = "boundary: [[0, 0], [10, 10], [10, 0], [0, 10]]\n"
HOLE_OUT = "boundary: [[0, 0], [10, 0], [10, 10], [0, 10]]\nholes: [[[20, 20], [22, 20], [22, 22]]]\n"
POINT = '{"type": "Feature", "geometry": {"type": "Point", "coordinates": [-8.41, 40.2]}}'
SMALL = "boundary: [[0, 0], [30, 0], [30, 4], [0, 4]]\n"


@pytest.mark.parametrize(
    ("name", "text", "args", "message"),
    [
        ("bowtie.yaml", BOWTIE, [], r"bowtie\.yaml: boundary: the boundary is not a simple polygon: self-intersection"),
        ("hole.yaml", HOLE_OUT, [], r"hole\.yaml: holes\[0\]: the hole lies outside the boundary"),
        ("point.geojson", POINT, ["--datum", DATUM], r"point\.geojson: the GeoJSON holds no Polygon or MultiPolygon"),
        ("stand.geojson", None, [], r"stand\.geojson: the coordinates are lat/lon, and no datum was given"),
        ("small.yaml", SMALL, ["--tool-width", "5"], r"small\.yaml: --tool-width 5: 5 m is wider than the area"),
        ("rect.yaml", SMALL + "", ["--tool-width", "0"], r"--tool-width: expected a number > 0"),
        ("rect.yaml", SMALL, ["--tool-width", "-1.2"], r"--tool-width: expected a number > 0"),
        ("rect.yaml", SMALL, ["--headland", "wide"], r"--headland: expected a number"),
        ("rect.yaml", "boundary: [[0, 0], [20, 0], [20, 12], [0, 12]]\n", ["--headland", "0.6"],
         r"rect\.yaml: --headland 0\.6: 0\.6 m leaves no room for \d+ of the machine's turns"),
        ("rect.yaml", SMALL, ["--datum", "91,0"], r"--datum: latitude must be within \[-90, 90\]"),
        ("missing.yaml", None, [], r"AREA .*missing\.yaml: file not found"),
        ("rect.yaml", SMALL, ["--keep-out", "nope.yaml"], r"--keep-out nope\.yaml: file not found"),
        ("rect.yaml", SMALL, ["--out", "/nonexistent/dir/m.yaml"], r"--out /nonexistent/dir/m\.yaml: the folder"),
    ],
)  # fmt: skip
def test_each_bad_input_is_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
    name: str, text: str | None, args: list[str], message: str,
) -> None:  # fmt: skip
    monkeypatch.chdir(tmp_path)
    if name == "stand.geojson":
        (tmp_path / name).write_text(STAND.read_text())
    elif text is not None:
        (tmp_path / name).write_text(text)
    argv = [name, *(["--tool-width", "1.2"] if "--tool-width" not in args else []), *args]
    code, out, err = cli(capsys, argv)
    assert code == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert re.search(message, lines[0]), lines[0]


def test_the_command_offers_the_planners_orders_and_objectives() -> None:
    from forestnav.commands import plan_area
    from forestnav.coverage import plan

    assert plan_area.ORDERS == plan.ORDERS and plan_area.OBJECTIVES == plan.OBJECTIVES
