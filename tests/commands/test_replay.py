"""`forestnav replay`: runs recorded with `forestnav run --record` replay tick for tick; bad files exit 2."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml
from mcap.reader import make_reader
from mcap.writer import Writer

from forestnav.cli import main
from forestnav.core.types import EStop, LinkHealth, ObstacleBoxes
from forestnav.record import sink as S
from forestnav.record.reader import read_record
from forestnav.record.replay import load_run
from forestnav.record.writer import RunRecorder
from forestnav.sim.runner import run_profile
from forestnav.sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"


def cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, list[str], str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out.strip().splitlines(), err


def record(capsys: pytest.CaptureFixture[str], out: Path, scenario: str, *extra: str) -> dict[str, Any]:
    code, lines, err = cli(capsys, "run", str(SCENARIOS / scenario), "--record", str(out), "--json", *extra)
    assert code == 0, err
    return json.loads(lines[-1])


def replay_json(capsys: pytest.CaptureFixture[str], path: Path) -> tuple[dict[str, Any], list[str]]:
    code, lines, err = cli(capsys, "replay", str(path), "--json")
    assert code == 0 and err == "", err
    return json.loads(lines[-1]), lines[:-1]


def ticks_of(summary: dict[str, Any]) -> int:
    return round(summary["sim_time_s"] * 20.0) + 1  # ticks at 20 Hz from t = 0 to the last one


@pytest.fixture(scope="module")
def square(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("replay_cli") / "square.mcap"
    sc = load_scenario(SCENARIOS / "square.yaml")
    from forestnav.record.sim import SimRecording
    from forestnav.sim.runner import simulate

    rec = SimRecording(sc, str(path))
    result = simulate(sc, on_tick=rec.on_tick, on_measurements=rec.on_measurements)
    rec.close(result.summary)
    return path


def test_complex_with_astar_replays_every_tick_without_a_difference(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    path = tmp_path / "complex.mcap"
    summary = record(capsys, path, "complex.yaml")
    assert summary["planner"] == "astar" and summary["completed"]
    r, text = replay_json(capsys, path)
    n = ticks_of(summary)
    assert r["first_difference"] is None and r["differing"] == 0 and r["error"] is None
    assert r["compared"] == r["ticks"] == n == read_record(path).n_ticks
    assert (r["mission"], r["planner"], r["controller"]) == ("complex", "astar", "nonlinear")
    assert text[-1] == "  no tick's decision differs from the record"
    seen = [b for _, ms in load_run(path).inputs for m in ms if isinstance(m, ObstacleBoxes) for b in m.boxes]
    assert len(seen) > 1000  # the LiDAR boxes the planner went round are among the replayed inputs


def test_a_serial_link_loss_replays_with_the_link_health_it_had(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    path = tmp_path / "link.mcap"
    summary = record(capsys, path, "faults/serial_link_loss.yaml")
    assert summary["stops"].get("link_lost", 0) >= 2
    health = [m for _, ms in load_run(path).inputs for m in ms if isinstance(m, LinkHealth)]
    assert len(health) == ticks_of(summary) - 1  # the first tick has no report of a send yet
    assert sum(not h.ok for h in health) > 20  # ticks whose levels went unacknowledged
    r, _ = replay_json(capsys, path)
    assert r["first_difference"] is None and r["compared"] == r["ticks"] == ticks_of(summary)


def test_an_estop_with_its_reset_replays_the_latch_and_the_release(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    path = tmp_path / "estop.mcap"
    summary = record(capsys, path, "square_estop.yaml")
    assert summary["stops"]["estop"] == 1 and summary["completed"]
    estops = [m for _, ms in load_run(path).inputs for m in ms if isinstance(m, EStop)]
    assert len(estops) == ticks_of(summary)  # the loop merges the e-stops into one input a tick
    assert sum(e.pressed for e in estops) == 100  # 5 s at 20 Hz
    assert sum(e.reset for e in estops) == 10  # the reset held 0.5 s after the release: without it, no release
    r, _ = replay_json(capsys, path)
    assert r["first_difference"] is None and r["compared"] == r["ticks"] == ticks_of(summary)


def test_plugins_chosen_on_the_command_line_are_the_ones_replayed(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    path = tmp_path / "stanley.mcap"
    summary = record(capsys, path, "square.yaml", "--controller", "stanley", "--planner", "dstar_lite")
    assert (summary["controller"], summary["planner"]) == ("stanley", "dstar_lite")
    r, text = replay_json(capsys, path)
    assert (r["controller"], r["planner"]) == ("stanley", "dstar_lite")  # the scenario names neither
    assert r["first_difference"] is None and r["compared"] == r["ticks"] == ticks_of(summary)
    assert "(controller stanley, planner dstar_lite, estimator ekf)" in text[0]


def rewrite(
    src: Path,
    dst: Path,
    *,
    metadata: Callable[[str, dict[str, str]], dict[str, str] | None] = lambda _name, data: data,
    keep: Callable[[str], bool] = lambda _topic: True,
) -> Path:
    """A copy of an MCAP file with its metadata edited (None drops a record) and only the kept topics."""
    with src.open("rb") as f, dst.open("wb") as out:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        w = Writer(out)
        w.start(profile="", library="test rewrite")
        sids = {sid: w.register_schema(s.name, s.encoding, s.data) for sid, s in summary.schemas.items()}
        cids = {
            cid: w.register_channel(c.topic, c.message_encoding, sids[c.schema_id], dict(c.metadata))
            for cid, c in summary.channels.items()
            if keep(c.topic)
        }
        for meta in reader.iter_metadata():
            data = metadata(meta.name, dict(meta.metadata))
            if data is not None:
                w.add_metadata(meta.name, data)
        for _, c, m in reader.iter_messages(log_time_order=False):
            if c.id in cids:
                w.add_message(cids[c.id], m.log_time, m.data, m.publish_time, m.sequence)
        w.finish()
    return dst


def test_a_record_with_raised_track_levels_first_differs_at_the_first_moving_tick(
    capsys: pytest.CaptureFixture[str], square: Path, tmp_path: Path
) -> None:
    def raise_levels(name: str, data: dict[str, str]) -> dict[str, str]:
        if name == S.SETUP_METADATA:
            profile = yaml.safe_load(data["profile"])
            for k in ("linear_min_level", "linear_max_level", "angular_min_level", "angular_max_level"):
                profile["drive"][k] += 1
            data = {**data, "profile": yaml.safe_dump(profile)}
        return data

    patched = rewrite(square, tmp_path / "patched.mcap", metadata=raise_levels)
    decisions = load_run(square).decisions
    moving = [k for k, d in enumerate(decisions) if d.v_mps or d.w_radps]
    with_levels = [k for k, d in enumerate(decisions) if d.left_level or d.right_level]
    r, text = replay_json(capsys, patched)
    d = r["first_difference"]
    assert d is not None and d["tick"] == moving[0] == with_levels[0]
    was = decisions[moving[0]]
    assert d["t_s"] == pytest.approx(0.05 * moving[0], abs=1e-12)
    assert set(d["fields"]) <= {"left_level", "right_level"} and d["fields"]
    for name, v in d["fields"].items():
        recorded = getattr(was, name)
        assert v == {"recorded": recorded, "replayed": recorded + (1 if recorded > 0 else -1)}
    assert r["differing"] == len(with_levels) and r["compared"] == r["ticks"] == len(decisions)
    assert set(r["differing_fields"]) <= {"left_level", "right_level"}  # the command never changes
    assert text[2].startswith(f"  first difference at tick {moving[0]} (t {0.05 * moving[0]:.3f} s): ")


def one_error_line(capsys: pytest.CaptureFixture[str], path: Path) -> str:
    code, lines, err = cli(capsys, "replay", str(path), "--json")
    assert code == 2 and lines == []
    err_lines = err.strip().splitlines()
    assert len(err_lines) == 1 and "Traceback" not in err, err
    return err_lines[0]


def test_files_that_cannot_be_replayed_exit_2_with_one_line(
    capsys: pytest.CaptureFixture[str], square: Path, tmp_path: Path
) -> None:
    assert "file not found" in one_error_line(capsys, tmp_path / "missing.mcap")
    assert "not a file" in one_error_line(capsys, tmp_path)
    text = tmp_path / "notes.mcap"
    text.write_text("not a record\n")
    assert "not an MCAP file" in one_error_line(capsys, text)
    data = square.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    assert "truncated MCAP file" in one_error_line(capsys, cut)
    foreign = rewrite(square, tmp_path / "foreign.mcap", metadata=lambda name, d: None if name == S.RUN_METADATA else d)
    assert "not a forestnav record" in one_error_line(capsys, foreign)


def test_a_record_of_an_older_forestnav_says_it_cannot_be_replayed(
    capsys: pytest.CaptureFixture[str], square: Path, tmp_path: Path
) -> None:
    older = rewrite(
        square, tmp_path / "older.mcap",
        metadata=lambda name, d: None if name == S.SETUP_METADATA else d, keep=lambda topic: topic != S.T_INPUTS,
    )  # fmt: skip
    assert read_record(older).n_ticks > 1000  # still a good record for `forestnav report`
    line = one_error_line(capsys, older)
    assert "written by an older forestnav" in line and "cannot be replayed" in line and "older.mcap" in line


def test_a_record_with_a_setup_but_no_tick_or_an_unknown_plugin_exits_2(
    capsys: pytest.CaptureFixture[str], square: Path, tmp_path: Path
) -> None:
    empty = tmp_path / "empty.mcap"
    sc = load_scenario(SCENARIOS / "square.yaml")
    with RunRecorder(empty, background=False) as rec:
        rec.setup(profile=run_profile(sc), mission=sc.mission, start_xy=(0.0, 0.0))
    assert "no tick was recorded" in one_error_line(capsys, empty)

    def unknown_controller(name: str, data: dict[str, str]) -> dict[str, str]:
        if name != S.SETUP_METADATA:
            return data
        return {**data, "profile": data["profile"].replace("controller: nonlinear", "controller: warp_drive")}

    renamed = rewrite(square, tmp_path / "renamed.mcap", metadata=unknown_controller)
    line = one_error_line(capsys, renamed)
    assert line.startswith("forestnav: error: cannot replay: ") and "unknown controller 'warp_drive'" in line
