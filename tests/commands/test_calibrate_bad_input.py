"""Every bad input to `calibrate-mag`, `calibrate-drive` and `mag-samples`: exit 2 and one stderr line naming it.

Each case builds its command line in a fresh tmp_path; a file that would never end (a FIFO, /dev/zero) must
be refused, not read, so every test here runs under a timeout.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from forestnav.cli import main
from forestnav.sim.magcal import calibration_samples, write_samples_csv
from forestnav.sim.sensors import MagConfig

pytestmark = pytest.mark.timeout(30)

ROOT = Path(__file__).resolve().parents[2]
SQUARE = str(ROOT / "scenarios" / "square.yaml")
CASE_HINT = "columns are case-sensitive: mx,my,mz"
DEV_ZERO = "/dev/zero"
MEMORY_LIMIT_B = 4 << 30  # the child's address space: room for numpy and scipy, not for all of /dev/zero


def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT_B, MEMORY_LIMIT_B))


def cli(capsys: pytest.CaptureFixture[str], argv: list[str]) -> tuple[int, str]:
    if DEV_ZERO in argv:  # a command that reads it fills the memory in seconds: run it fenced in a child
        done = subprocess.run(
            [sys.executable, "-c", "import sys; from forestnav.cli import main; sys.exit(main(sys.argv[1:]))", *argv],
            capture_output=True,
            text=True,
            timeout=15,
            preexec_fn=_limit_memory,
            check=False,
        )
        return done.returncode, done.stderr
    try:
        code = main(argv)
    except SystemExit as done:  # an argparse usage error, should the CLI let it through
        code = int(done.code or 0)
    return code, capsys.readouterr().err


def assert_one_line(err: str, fragments: tuple[str, ...]) -> None:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for f in fragments:
        assert f in lines[0], (f, lines[0])


def good_csv(tmp: Path, scale: float = 1.0) -> Path:
    """The simulated box's calibration dance as calibrate-mag reads it, the magnetometer scaled by `scale`."""
    m, a = calibration_samples(MagConfig(), 0.0, np.random.default_rng(0))
    path = tmp / "good.csv"
    write_samples_csv(path, m * scale, a, 20.0)
    return path


def csv_file(text: str | bytes) -> Callable[[Path], str]:
    def make(tmp: Path) -> str:
        p = tmp / "bad.csv"
        if isinstance(text, bytes):
            p.write_bytes(text)
        else:
            p.write_text(text)
        return str(p)

    return make


def fifo(tmp: Path) -> str:
    p = tmp / "pipe.csv"
    os.mkfifo(p)
    return str(p)


def not_yaml(tmp: Path) -> str:
    p = tmp / "bad.yaml"
    p.write_text("name: [unclosed\nstart: {x: 0\n")
    return str(p)


SPHERE = "".join(f"{40 * np.cos(k)},{40 * np.sin(k)},{40 * np.cos(0.7 * k)}\n" for k in range(40))

# (id, argv from tmp_path, fragments the one line must hold)
MAG: list[tuple[str, Callable[[Path], list[str]], tuple[str, ...]]] = [
    ("missing-file", lambda t: [str(t / "nope.csv")], ("nope.csv", "file not found")),
    ("directory", lambda t: [str(t)], ("is a directory; give a file",)),
    ("dev-zero", lambda t: [DEV_ZERO], (DEV_ZERO, "not a regular file")),
    ("fifo", lambda t: [fifo(t)], ("pipe.csv", "not a regular file")),
    ("empty", lambda t: [csv_file("")(t)], ("bad.csv", "empty file")),
    ("comments-only", lambda t: [csv_file("# nothing\n\n")(t)], ("bad.csv", "empty file")),
    ("header-only", lambda t: [csv_file("mx,my,mz\n")(t)], ("bad.csv", "no samples")),
    ("no-header", lambda t: [csv_file(SPHERE)(t)], ("bad.csv", "line 1: no header line", CASE_HINT)),
    ("upper-case", lambda t: [csv_file("MX,MY,MZ\n" + SPHERE)(t)], ("bad.csv", "header MX,MY,MZ", CASE_HINT)),
    ("missing-column", lambda t: [csv_file("mx,my\n1,2\n")(t)], ("bad.csv", "missing column 'mz'", CASE_HINT)),
    ("twice", lambda t: [csv_file("mx,my,mz,mx\n" + SPHERE)(t)], ("bad.csv", "'mx' appears more than once")),
    ("short-row", lambda t: [csv_file("mx,my,mz\n1,2,3\n1,2\n")(t)], ("bad.csv", "line 3: 2 values", "3 columns")),
    ("long-row", lambda t: [csv_file("mx,my,mz\n1,2,3,4\n")(t)], ("bad.csv", "line 2: 4 values", "3 columns")),
    ("not-a-number", lambda t: [csv_file("mx,my,mz\nx,2,3\n")(t)], ("bad.csv", "line 2: column mx: not a number")),
    ("nan", lambda t: [csv_file("mx,my,mz\n1,nan,3\n")(t)], ("bad.csv", "line 2: column my: NaN or infinite")),
    ("inf", lambda t: [csv_file("mx,my,mz\n1,2,-inf\n")(t)], ("bad.csv", "line 2: column mz: NaN or infinite")),
    ("latin-1", lambda t: [csv_file("mx,my,mz\n1,2,3 \xb5T\n".encode("latin-1"))(t)], ("bad.csv", "not UTF-8")),
    (
        "binary",
        lambda t: [csv_file(np.random.default_rng(5).integers(128, 256, 400, dtype=np.uint8).tobytes())(t)],
        ("bad.csv", "not UTF-8"),
    ),
    ("nul-bytes", lambda t: [csv_file("mx,my,mz\n1,2,3\0\0\n")(t)], ("bad.csv", "line 2: binary data")),
    (
        "1e201",
        lambda t: [csv_file("mx,my,mz\n" + "1e201,-3e201,2e200\n" * 20)(t)],
        ("bad.csv", "line 2:", "3e+201 uT is not a magnetometer reading in microtesla"),
    ),
    ("nanotesla", lambda t: [str(good_csv(t, 1000.0))], ("good.csv", "microtesla", "nanotesla? divide them by 1000")),
    ("too-few", lambda t: [csv_file("mx,my,mz\n" + "1,2,3\n" * 5)(t)], ("bad.csv", "too few points: 5")),
    (
        "coplanar",
        lambda t: [csv_file("mx,my,mz\n" + "".join(f"{np.cos(k)},{np.sin(k)},0.5\n" for k in range(40)))(t)],
        ("bad.csv", "coplanar"),
    ),
    ("field-negative", lambda t: [str(good_csv(t)), "--field-ut", "-5"], ("--field-ut", "> 0")),
    ("field-zero", lambda t: [str(good_csv(t)), "--field-ut", "0"], ("--field-ut", "> 0")),
    ("field-nan", lambda t: [str(good_csv(t)), "--field-ut", "nan"], ("--field-ut", "finite")),
    ("field-1e999", lambda t: [str(good_csv(t)), "--field-ut", "1e999"], ("--field-ut", "finite")),
    ("field-huge", lambda t: [str(good_csv(t)), "--field-ut", "1e6"], ("--field-ut", "<= 10000")),
    ("field-text", lambda t: [str(good_csv(t)), "--field-ut", "strong"], ("--field-ut", "strong")),
    ("method", lambda t: [str(good_csv(t)), "--method", "magic"], ("--method", "invalid choice: 'magic'")),
    ("mirror-both", lambda t: [str(good_csv(t)), "--mirror", "--no-mirror"], ("--no-mirror", "not allowed")),
    ("out-dir", lambda t: [str(good_csv(t)), "--out", str(t)], ("--out", "is a directory")),
    ("out-proc-dir", lambda t: [str(good_csv(t)), "--out", "/proc/x/y"], ("--out /proc/x/y", "does not exist")),
    ("out-proc-file", lambda t: [str(good_csv(t)), "--out", "/proc/x.yaml"], ("--out /proc/x.yaml", "cannot write")),
]

DRIVE: list[tuple[str, Callable[[Path], list[str]], tuple[str, ...]]] = [
    ("seed-negative", lambda t: [SQUARE, "--seed", "-1"], ("--seed", "0..2**63-1", "'-1'")),
    ("seed-huge", lambda t: [SQUARE, "--seed", str(2**63)], ("--seed", "0..2**63-1")),
    ("seed-text", lambda t: [SQUARE, "--seed", "one"], ("--seed", "'one'")),
    ("step-zero", lambda t: [SQUARE, "--step", "0"], ("--step", "1..30", "'0'")),
    ("step-negative", lambda t: [SQUARE, "--step", "-2"], ("--step", "1..30")),
    ("step-huge", lambda t: [SQUARE, "--step", "31"], ("--step", "1..30")),
    ("step-fraction", lambda t: [SQUARE, "--step", "1.5"], ("--step", "expected an integer")),
    ("missing-scenario", lambda t: [str(t / "nope.yaml")], ("nope.yaml", "not found")),
    ("not-yaml", lambda t: [not_yaml(t)], ("bad.yaml", "YAML", "line")),
    ("scenario-dev-zero", lambda t: [DEV_ZERO], (DEV_ZERO, "not a")),
    ("scenario-fifo", lambda t: [fifo(t)], ("pipe.csv", "not a")),
    ("out-dir", lambda t: [SQUARE, "--out", str(t)], ("--out", "is a directory")),
    ("out-proc", lambda t: [SQUARE, "--out", "/proc/x/y"], ("--out /proc/x/y", "does not exist")),
    ("both-forms", lambda t: [SQUARE, "--port", "/dev/ttyACM0"], ("not both",)),
    ("no-form", lambda t: [], ("give SCENARIO",)),
]

SAMPLES: list[tuple[str, Callable[[Path], list[str]], tuple[str, ...]]] = [
    ("duration-negative", lambda t: ["--imu", "tcp://127.0.0.1:9", "--duration", "-1"], ("--duration", "> 0")),
    ("duration-zero", lambda t: ["--imu", "tcp://127.0.0.1:9", "--duration", "0"], ("--duration", "> 0")),
    ("duration-nan", lambda t: ["--imu", "tcp://127.0.0.1:9", "--duration", "nan"], ("--duration", "finite")),
    ("duration-1e999", lambda t: ["--imu", "tcp://127.0.0.1:9", "--duration", "1e999"], ("--duration", "finite")),
    ("duration-day", lambda t: ["--imu", "tcp://127.0.0.1:9", "--duration", "86400"], ("--duration", "<= 3600")),
    ("seed-negative", lambda t: [SQUARE, "--seed", "-1"], ("--seed", "0..2**63-1")),
    ("seed-text", lambda t: [SQUARE, "--seed", "x"], ("--seed", "'x'")),
    ("seed-with-imu", lambda t: ["--imu", "tcp://127.0.0.1:9", "--seed", "3"], ("--seed only applies",)),
    ("duration-with-scenario", lambda t: [SQUARE, "--duration", "30"], ("--duration only applies",)),
    ("both-forms", lambda t: [SQUARE, "--imu", "tcp://127.0.0.1:9"], ("not both",)),
    ("no-form", lambda t: [], ("give SCENARIO",)),
    ("imu-axes", lambda t: [SQUARE, "--imu-axes", "xyz"], ("--imu-axes", "invalid choice")),
    ("missing-scenario", lambda t: [str(t / "nope.yaml")], ("nope.yaml", "not found")),
    ("not-yaml", lambda t: [not_yaml(t)], ("bad.yaml", "YAML")),
    ("out-dir", lambda t: [SQUARE, "--out-dir-marker"], ("--out", "is a directory")),
    ("out-proc", lambda t: [SQUARE, "--out", "/proc/x/y.csv"], ("--out /proc/x/y.csv", "does not exist")),
    ("unreachable-imu", lambda t: ["--imu", "tcp://127.0.0.1:9", "--duration", "1"], ("tcp://127.0.0.1:9", "connect")),
]


def _argv(command: str, build: Callable[[Path], list[str]], tmp_path: Path) -> list[str]:
    args = build(tmp_path)
    if command == "mag-samples":  # its --out is required: give a good one unless the case is about --out
        if "--out-dir-marker" in args:
            args = [a for a in args if a != "--out-dir-marker"] + ["--out", str(tmp_path)]
        elif "--out" not in args:
            args = [*args, "--out", str(tmp_path / "samples.csv")]
    return [command, *args]


CASES = (
    [pytest.param("calibrate-mag", b, f, id=f"mag-{i}") for i, b, f in MAG]
    + [pytest.param("calibrate-drive", b, f, id=f"drive-{i}") for i, b, f in DRIVE]
    + [pytest.param("mag-samples", b, f, id=f"samples-{i}") for i, b, f in SAMPLES]
)


@pytest.mark.timeout(20)
@pytest.mark.parametrize(("command", "build", "fragments"), CASES)
def test_a_bad_input_is_one_line_and_exit_2(
    command: str,
    build: Callable[[Path], list[str]],
    fragments: tuple[str, ...],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    argv = _argv(command, build, tmp_path)
    code, err = cli(capsys, argv)
    assert code == 2, err
    assert_one_line(err, fragments)
    assert not (tmp_path / "samples.csv").exists()  # mag-samples wrote nothing


def test_there_are_at_least_30_cases_and_ten_per_command() -> None:
    assert len(CASES) >= 30
    assert min(len(MAG), len(DRIVE), len(SAMPLES)) >= 10


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a read-only folder")
@pytest.mark.parametrize("command", ["calibrate-mag", "calibrate-drive", "mag-samples"])
def test_out_in_a_read_only_folder_is_refused_before_the_work(
    command: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    source = str(good_csv(tmp_path)) if command == "calibrate-mag" else SQUARE
    try:
        code, err = cli(capsys, [command, source, "--out", str(ro / "x.yaml")])
    finally:
        ro.chmod(0o700)
    assert code == 2
    assert_one_line(err, ("--out", "x.yaml", "cannot write"))
