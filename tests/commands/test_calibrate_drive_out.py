"""`--out` of the calibration commands: a path that cannot be written is one line and exit 2, found before the work."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from forestnav.cli import main
from forestnav.sim.magcal import calibration_samples, write_samples_csv
from forestnav.sim.sensors import MagConfig

ROOT = Path(__file__).resolve().parents[2]
SQUARE = str(ROOT / "scenarios" / "square.yaml")
MACHINE = ["--port", "/dev/forestnav-no-such-port", "--gnss", "tcp://127.0.0.1:9", "--yes-the-area-is-clear"]


def cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str]:
    code = main(list(argv))
    return code, capsys.readouterr().err


def one_line(err: str, *fragments: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for f in fragments:
        assert f in lines[0], (f, lines[0])
    return lines[0]


def bad_outs(tmp_path: Path) -> list[tuple[str, str]]:
    """(path, what the line says) for the ways an output file cannot be written."""
    (tmp_path / "a_file").write_text("x")
    return [
        (str(tmp_path), "is a directory"),
        ("/proc/forestnav/drive.yaml", "does not exist"),
        ("/proc/forestnav.yaml", "cannot write"),  # /proc takes no new files, not even for root
        (str(tmp_path / "no_folder" / "drive.yaml"), "does not exist"),
        (str(tmp_path / "a_file" / "drive.yaml"), "is not a directory"),
    ]


@pytest.fixture
def ramps(monkeypatch: pytest.MonkeyPatch) -> list[object]:
    """Records every ramp calibrate-drive starts (and ramps nothing)."""
    import forestnav.actuation.calibrate_drive as cd

    started: list[object] = []
    real = cd.calibrate_drive

    def record(backend: object, cfg: object, **kwargs: object) -> object:
        started.append(backend)
        return real(backend, cfg, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(cd, "calibrate_drive", record)
    return started


@pytest.mark.parametrize("case", range(5))
def test_calibrate_drive_refuses_an_unwritable_out_before_it_ramps(
    case: int, tmp_path: Path, capsys: pytest.CaptureFixture[str], ramps: list[object]
) -> None:
    out, problem = bad_outs(tmp_path)[case]
    code, err = cli(capsys, "calibrate-drive", SQUARE, "--out", out)
    assert code == 2
    one_line(err, "forestnav: error: --out", out, problem)
    assert ramps == []


def test_calibrate_drive_on_the_machine_checks_out_before_it_opens_the_link(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from forestnav.actuation.link import SerialLink

    opened: list[str] = []
    monkeypatch.setattr(SerialLink, "open", classmethod(lambda cls, url, now: opened.append(url)))
    code, err = cli(capsys, "calibrate-drive", *MACHINE, "--out", str(tmp_path))
    assert code == 2
    one_line(err, f"--out {tmp_path}: is a directory")
    assert opened == []  # the machine never moved: five minutes of ramps are not wasted


def test_calibrate_drive_writes_the_levels_as_a_drive_section(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], ramps: list[object]
) -> None:
    out = tmp_path / "drive.yaml"
    out.write_text("an older calibration\n")
    code, _ = cli(capsys, "calibrate-drive", SQUARE, "--out", str(out))
    assert code == 0 and len(ramps) == 1
    assert yaml.safe_load(out.read_text()) == {
        "drive": {"linear_min_level": 66, "linear_max_level": 100, "angular_min_level": 83, "angular_max_level": 100}
    }


def test_the_out_check_leaves_no_file_behind_when_the_run_fails_later(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    new, old = tmp_path / "new.yaml", tmp_path / "old.yaml"
    old.write_text("drive: {linear_min_level: 60}\n")
    for out in (new, old):
        code, err = cli(capsys, "calibrate-drive", str(tmp_path / "nope.yaml"), "--out", str(out))
        assert code == 2
        one_line(err, "nope.yaml", "not found")
    assert not new.exists()
    assert old.read_text() == "drive: {linear_min_level: 60}\n"  # untouched


@pytest.fixture
def samples(tmp_path: Path) -> Path:
    m, a = calibration_samples(MagConfig(), 0.0, np.random.default_rng(0))
    path = tmp_path / "s.csv"
    write_samples_csv(path, m, a, 20.0)
    return path


@pytest.mark.parametrize("case", range(5))
def test_calibrate_mag_refuses_an_unwritable_out_in_one_line(
    case: int, tmp_path: Path, samples: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out, problem = bad_outs(tmp_path)[case]
    code, err = cli(capsys, "calibrate-mag", str(samples), "--out", out)
    assert code == 2
    one_line(err, "forestnav: error: --out", out, problem)


def test_calibrate_mag_checks_out_before_it_reads_the_samples(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, err = cli(capsys, "calibrate-mag", str(tmp_path / "missing.csv"), "--out", "/proc/x")
    assert code == 2
    one_line(err, "--out /proc/x: cannot write")


@pytest.mark.parametrize("case", range(5))
def test_mag_samples_refuses_an_unwritable_out_before_it_samples(
    case: int, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import forestnav.sim.magcal as magcal

    def never(*_: object, **__: object) -> None:
        raise AssertionError("sampled before the output was checked")

    monkeypatch.setattr(magcal, "calibration_samples", never)
    out, problem = bad_outs(tmp_path)[case]
    code, err = cli(capsys, "mag-samples", SQUARE, "--out", out)
    assert code == 2
    one_line(err, "forestnav: error: --out", out, problem)
