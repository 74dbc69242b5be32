"""`forestnav sim-machine` refuses bad input with one line and exit 2, before the pty and the ports open."""

from __future__ import annotations

from pathlib import Path

import pytest

from forestnav.cli import main

SQUARE = str(Path(__file__).resolve().parents[2] / "scenarios" / "square.yaml")


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["--seed", "-1"], "argument --seed: a seed is an integer in 0..2**63-1"),
        (["--seed", str(2**64)], "argument --seed: a seed is an integer in 0..2**63-1"),
        (["--out-dir", "/proc/forestnav-nope"], "--out-dir /proc/forestnav-nope: cannot create the folder"),
        (["--out-dir", "/proc"], "--out-dir /proc: cannot write in the folder"),
    ],
)
def test_bad_arguments_give_one_line_and_exit_2(
    capsys: pytest.CaptureFixture[str], argv: list[str], fragment: str
) -> None:
    code = main(["sim-machine", SQUARE, *argv])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and fragment in err[0], err


def test_an_out_dir_that_is_a_file_is_refused(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    f = tmp_path / "f"
    f.write_text("")
    code = main(["sim-machine", SQUARE, "--out-dir", str(f)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and f"--out-dir {f}: exists and is not a directory" in err[0]
