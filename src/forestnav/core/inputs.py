"""The one guard for what a user hands a command: input files, output paths and numbers.

Every command reads its files and flags through these, so each bad input gets the same answer: a
`ConfigError` (the CLI prints one line and exits 2) that names the flag or file and what is wrong.
Files are checked before any work starts, so a run never finds out at its end that it cannot save.

argparse types (`seed_arg`, `number_arg`, `count_arg`) turn a bad flag into argparse's own one-line
usage error, also exit 2.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import stat
from pathlib import Path

from forestnav.core.errors import ConfigError

SEED_LIMIT = 2**63  # numpy's SeedSequence takes any non-negative integer; a run's seed must also fit an int64


def seed_ok(value: int) -> bool:
    return 0 <= value < SEED_LIMIT


def check_input_file(path: str | Path, what: str | None = None) -> Path:
    """`path` once it is a regular file that can be read; ConfigError naming it otherwise.

    A FIFO, a terminal or /dev/zero would never end (or never start), so only regular files pass.
    """
    p = Path(path)
    name = f"{what} {p}" if what else str(p)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise ConfigError(f"{name}: file not found") from None
    except OSError as err:
        raise ConfigError(f"{name}: cannot read: {err.strerror or err}") from None
    if stat.S_ISDIR(st.st_mode):
        raise ConfigError(f"{name}: is a directory; give a file")
    if not stat.S_ISREG(st.st_mode):
        raise ConfigError(f"{name}: not a regular file (a pipe or a device would never end)")
    if not os.access(p, os.R_OK):
        raise ConfigError(f"{name}: cannot read: permission denied")
    return p


def read_input_text(path: str | Path, what: str | None = None) -> str:
    """The UTF-8 text of an input file checked by `check_input_file`."""
    p = check_input_file(path, what)
    name = f"{what} {p}" if what else str(p)
    try:
        return p.read_text(encoding="utf-8")
    except UnicodeDecodeError as err:
        raise ConfigError(f"{name}: not UTF-8 text (byte offset {err.start})") from None
    except OSError as err:
        raise ConfigError(f"{name}: cannot read: {err.strerror or err}") from None


def check_out_file(path: str | Path, flag: str = "--out") -> Path:
    """`path` as a Path once it is known to be a file that can be written; ConfigError naming it otherwise.

    Opening for append (never truncating) proves what a permission check cannot (a read-only file
    system, /proc, running as root); a file that did not exist is removed again.
    """
    p = Path(path)
    if p.is_dir():
        raise ConfigError(f"{flag} {p}: is a directory; give a file name")
    parent = p.parent
    if not parent.is_dir():
        what = "is not a directory" if parent.exists() else "does not exist"
        raise ConfigError(f"{flag} {p}: the folder {parent} {what}")
    if p.exists() and not p.is_file():
        raise ConfigError(f"{flag} {p}: not a regular file")
    existed = p.exists()
    try:
        with open(p, "a", encoding="utf-8"):
            pass
    except OSError as err:
        raise ConfigError(f"{flag} {p}: cannot write: {err.strerror or err}") from None
    if not existed:
        with contextlib.suppress(OSError):  # it could be created, so it will be written: an empty file is harmless
            os.unlink(p)
    return p


def check_out_dir(path: str | Path, flag: str = "--out") -> Path:
    """`path` once it is (or can be made) a folder that can be written; created here, before the work."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ConfigError(f"{flag} {p}: exists and is not a directory; give a folder")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ConfigError(f"{flag} {p}: cannot create the folder: {err.strerror or err}") from None
    probe = p / ".forestnav-write-test"
    try:
        with open(probe, "w", encoding="utf-8"):
            pass
        os.unlink(probe)
    except OSError as err:
        raise ConfigError(f"{flag} {p}: cannot write in the folder: {err.strerror or err}") from None
    return p


def write_out_file(path: str | Path, text: str, flag: str = "--out") -> None:
    """Write `text` to the output file; a failure (the disk filled, the folder went away) is one line."""
    p = Path(path)
    try:
        p.write_text(text, encoding="utf-8")
    except OSError as err:
        raise ConfigError(f"{flag} {p}: cannot write: {err.strerror or err}") from None


def check_number(
    value: float,
    name: str,
    *,
    minimum: float | None = None,
    maximum: float | None = None,
    positive: bool = False,
) -> float:
    """`value` as a float once it is finite and within bounds; ConfigError naming `name` otherwise."""
    try:
        out = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(f"{name}: expected a number, got {value!r}") from None
    if not math.isfinite(out):
        raise ConfigError(f"{name}: expected a finite number, got {value!r}")
    if positive and out <= 0.0:
        raise ConfigError(f"{name}: expected a number > 0, got {value!r}")
    if minimum is not None and out < minimum:
        raise ConfigError(f"{name}: expected a number >= {minimum:g}, got {value!r}")
    if maximum is not None and out > maximum:
        raise ConfigError(f"{name}: expected a number <= {maximum:g}, got {value!r}")
    return out


def number_arg(
    minimum: float | None = None, maximum: float | None = None, *, positive: bool = False
) -> argparse._ActionType:
    """An argparse `type=` for a finite float within bounds (nan, inf and 1e999 are refused)."""

    def parse(text: str) -> float:
        try:
            return check_number(float(text), "value", minimum=minimum, maximum=maximum, positive=positive)
        except (ValueError, ConfigError) as err:
            detail = str(err).removeprefix("value: ") if isinstance(err, ConfigError) else "expected a number"
            raise argparse.ArgumentTypeError(f"{detail} (got {text!r})" if "got" not in detail else detail) from None

    parse.__name__ = "number"
    return parse


def count_arg(minimum: int = 0, maximum: int | None = None) -> argparse._ActionType:
    """An argparse `type=` for an integer within bounds."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < minimum or (maximum is not None and value > maximum):
            bound = f">= {minimum}" if maximum is None else f"in {minimum}..{maximum}"
            raise argparse.ArgumentTypeError(f"expected an integer {bound}, got {text!r}")
        return value

    parse.__name__ = "integer"
    return parse


def seed_arg(text: str) -> int:
    """An argparse `type=` for a random seed: an integer in 0 .. 2**63-1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"a seed is an integer, got {text!r}") from None
    if not seed_ok(value):
        raise argparse.ArgumentTypeError(f"a seed is an integer in 0..2**63-1, got {text!r}")
    return value


seed_arg.__name__ = "seed"
