"""The guard for a command's output file (`--out FILE`): checked before the work, written with one-line errors.

A calibration that ramps the machine for minutes, or records a receiver for two, must not find out at
the end that its result cannot be saved; so the path is tried first, the way the write will use it.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

from forestnav.core.errors import ConfigError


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


def write_out_file(path: str | Path, text: str, flag: str = "--out") -> None:
    """Write `text` to the output file; a failure (the disk filled, the folder went away) is one line."""
    p = Path(path)
    try:
        p.write_text(text, encoding="utf-8")
    except OSError as err:
        raise ConfigError(f"{flag} {p}: cannot write: {err.strerror or err}") from None
