"""The CLI's own behaviour: command discovery and start-up cost."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from forestnav.cli import build_parser, main

SQUARE = Path(__file__).resolve().parents[1] / "scenarios" / "square.yaml"


def test_run_imports_no_heavy_library_it_does_not_need() -> None:
    code = (
        "import sys; from forestnav.cli import build_parser; build_parser(['run']).parse_args(['run', 'x.yaml']);"
        "print(','.join(m for m in ('scipy', 'numba', 'matplotlib') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout.strip()
    assert out == ""


def test_help_lists_every_command(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--help"]) == 0
    assert "run" in capsys.readouterr().out


def test_unknown_command_is_one_line_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["fly"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "invalid choice" in err[0]


def test_parser_for_one_command_has_only_that_subcommand() -> None:
    parser = build_parser(["run"])
    args = parser.parse_args(["run", "s.yaml", "--seed", "3"])
    assert (args.command, args.seed) == ("run", 3)


def test_a_square_run_imports_neither_pyproj_nor_an_unused_controller_nor_the_serial_link() -> None:
    # numba (and the scipy it checks for) is loaded: every run measures its coverage with numba's raster kernels
    code = (
        "import sys, io, contextlib; from forestnav.cli import main\n"
        f"with contextlib.redirect_stdout(io.StringIO()): main(['run', {str(SQUARE)!r}])\n"
        "print(','.join(m for m in ('pyproj', 'serial', 'forestnav.control.stanley',"
        " 'forestnav.estimation.simple', 'forestnav.sim.link') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout.strip()
    assert out == ""


@pytest.mark.parametrize(
    ("args", "code"), [(["run", str(SQUARE), "--json"], 0), (["run", "no/such/file.yaml"], 2)]
)
def test_console_script_passes_the_exit_code_through(args: list[str], code: int) -> None:
    exe = Path(sys.executable).with_name("forestnav")
    proc = subprocess.run([str(exe), *args], capture_output=True, text=True)
    assert proc.returncode == code
    if code == 0:
        assert '"completed": true' in proc.stdout.splitlines()[-1]
    else:
        assert len(proc.stderr.strip().splitlines()) == 1
