"""`forestnav calibrate-mag FILE.csv`: hard- and soft-iron calibration of the magnetometer."""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from pathlib import Path

import numpy as np

from forestnav.core.errors import CalibrationError
from forestnav.core.inputs import check_out_file, number_arg, read_input_text, write_out_file
from forestnav.sensing.calibration import (
    MAX_SAMPLE_UT,
    METHODS,
    MagCalibration,
    calibrate,
    field_norm_warning,
    implausible_sample,
    load_mag_calibration,
    mag_calibration_yaml,
    sample_field_norm_ut,
)

NAME = "calibrate-mag"
HELP = "Fit the magnetometer's hard-iron offset and soft-iron matrix from a CSV of raw samples."

REQUIRED = ("mx", "my", "mz")
ACCEL = ("ax", "ay", "az")
CASE_HINT = "columns are case-sensitive: mx,my,mz"

__all__ = ["HELP", "NAME", "add_arguments", "load_mag_calibration", "read_samples", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "file", metavar="FILE.csv", help="a header line naming mx,my,mz (microtesla), optionally t,ax,ay,az; then rows"
    )
    parser.add_argument("--method", choices=METHODS, default="lsq", help="lsq (default) or ellipsoid")
    parser.add_argument(
        "--field-ut",
        type=number_arg(maximum=MAX_SAMPLE_UT, positive=True),
        default=None,
        help="site field strength in microtesla (> 0; e.g. 48 from a WMM model)",
    )
    mirror = parser.add_mutually_exclusive_group()
    mirror.add_argument(
        "--mirror",
        dest="mirror",
        action="store_true",
        default=None,
        help="reflect the samples through the first centre estimate (thesis 4.1.3.2)",
    )
    mirror.add_argument("--no-mirror", dest="mirror", action="store_false")
    parser.add_argument("--no-accel", action="store_true", help="ignore ax,ay,az columns even when present")
    parser.add_argument("--json", action="store_true", help="print the result as one JSON object")
    parser.add_argument("--out", metavar="params.yaml", default=None, help="write the calibration as YAML")


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _check_header(p: Path, line_no: int, header: list[str]) -> None:
    """Refuse a header without mx,my,mz, saying why when the likely slip is a case or a missing header."""
    shown = ",".join(header)
    shown = shown if len(shown) <= 80 else shown[:77] + "..."
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        if all(_is_number(h) for h in header if h):
            raise CalibrationError(
                f"{p}: line {line_no}: no header line (it holds numbers); the first line must"
                f" name the columns, e.g. t,mx,my,mz,ax,ay,az ({CASE_HINT})"
            )
        if all(c in [h.lower() for h in header] for c in REQUIRED):
            raise CalibrationError(f"{p}: line {line_no}: header {shown}: {CASE_HINT}")
        raise CalibrationError(f"{p}: line {line_no}: missing column {missing[0]!r} (header: {shown}; {CASE_HINT})")
    twice = sorted({h for h in header if h and header.count(h) > 1})
    if twice:
        raise CalibrationError(f"{p}: line {line_no}: column {twice[0]!r} appears more than once in the header")


def read_samples(path: str | Path) -> tuple[np.ndarray, np.ndarray | None]:
    """(N, 3) magnetometer samples and, when the columns exist, (N, 3) accelerometer samples.

    Errors name the file and its line number (counting blank and # comment lines, as an editor does).
    """
    p = Path(path)
    text = read_input_text(p)  # regular files only: /dev/zero or a FIFO would never end
    nul = text.find("\0")
    if nul >= 0:
        raise CalibrationError(f"{p}: line {text.count(chr(10), 0, nul) + 1}: binary data (a NUL byte), not CSV text")
    lines = [
        (no, line)
        for no, line in enumerate(text.splitlines(), start=1)
        if line.strip() and not line.lstrip().startswith("#")
    ]
    if not lines:
        raise CalibrationError(f"{p}: empty file; the first line must be the header, e.g. t,mx,my,mz,ax,ay,az")
    try:
        rows = [(no, [f.strip() for f in next(csv.reader([line]))]) for no, line in lines]
    except csv.Error as err:
        raise CalibrationError(f"{p}: not CSV: {err}") from None
    header_no, header = rows[0]
    _check_header(p, header_no, header)
    if len(rows) == 1:
        raise CalibrationError(f"{p}: a header but no samples after it (line {header_no})")
    has_accel = all(c in header for c in ACCEL)
    cols = REQUIRED + (ACCEL if has_accel else ())
    index = [header.index(c) for c in cols]
    mag: list[list[float]] = []
    acc: list[list[float]] = []
    for line_no, fields in rows[1:]:
        if len(fields) != len(header):
            raise CalibrationError(
                f"{p}: line {line_no}: {len(fields)} values, but the header has {len(header)} columns"
            )
        values = []
        for col, i in zip(cols, index, strict=True):
            raw = fields[i]
            try:
                v = float(raw)
            except ValueError:
                raise CalibrationError(f"{p}: line {line_no}: column {col}: not a number: {raw!r}") from None
            if not math.isfinite(v):
                raise CalibrationError(f"{p}: line {line_no}: column {col}: NaN or infinite value")
            values.append(v)
        big = max(abs(v) for v in values[:3])
        if big > MAX_SAMPLE_UT:
            raise CalibrationError(f"{p}: line {line_no}: {implausible_sample(big)}")
        mag.append(values[:3])
        if has_accel:
            acc.append(values[3:6])
    return np.asarray(mag, dtype=float).reshape(-1, 3), (np.asarray(acc, dtype=float) if has_accel else None)


def _summary(cal: MagCalibration) -> str:
    b = cal.hard_iron_ut
    w = cal.soft_iron
    rows = "\n".join("  [" + ", ".join(f"{v:9.5f}" for v in r) + "]" for r in w)
    return (
        f"method {cal.method} ({cal.n_points} points{', mirrored' if cal.mirrored else ''})\n"
        f"hard iron (uT): [{b[0]:.3f}, {b[1]:.3f}, {b[2]:.3f}]\n"
        f"soft iron:\n{rows}\n"
        f"field norm {cal.field_norm_ut:.3f} uT, residual RMS {cal.residual_rms_ut:.4f} uT "
        f"({100 * cal.residual_rms_rel:.2f} %), sphere coverage {100 * cal.coverage:.0f} %"
    )


def _warning(cal: MagCalibration, field_ut: float | None, source: str) -> str | None:
    """One warning line when the field norm cannot be the Earth's (a unit slip, most likely)."""
    found = field_norm_warning(sample_field_norm_ut(cal), "the samples' field norm")
    if found is None and field_ut is not None:
        found = field_norm_warning(field_ut, "--field-ut", "was it given")
    return None if found is None else f"forestnav: warning: {source}: {found}"


def run(args: argparse.Namespace) -> int:
    if args.out:
        check_out_file(args.out)  # before the fit, so a run never finds out at its end that it cannot save
    mag, acc = read_samples(args.file)
    cal = calibrate(
        mag,
        method=args.method,
        field_norm_ut=args.field_ut,
        mirror=args.mirror,
        accel=None if args.no_accel else acc,
        source=str(args.file),
    )
    warning = _warning(cal, args.field_ut, str(args.file))
    if warning is not None:
        sys.stderr.write(warning + "\n")
    if args.out:
        write_out_file(args.out, mag_calibration_yaml(cal))
    if args.json:
        print(json.dumps(cal.to_dict()))
    else:
        print(_summary(cal))
        if args.out:
            print(f"written {args.out}")
    return 0
