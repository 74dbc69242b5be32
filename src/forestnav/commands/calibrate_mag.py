"""`forestnav calibrate-mag FILE.csv`: hard- and soft-iron calibration of the magnetometer."""

from __future__ import annotations

import argparse
import csv
import json
import math
from pathlib import Path

import numpy as np

from forestnav.commands._out import check_out_file
from forestnav.core.errors import CalibrationError, ConfigError
from forestnav.sensing.calibration import (
    METHODS,
    MagCalibration,
    calibrate,
    load_mag_calibration,
    save_mag_calibration,
)

NAME = "calibrate-mag"
HELP = "Fit the magnetometer's hard-iron offset and soft-iron matrix from a CSV of raw samples."

REQUIRED = ("mx", "my", "mz")
ACCEL = ("ax", "ay", "az")

__all__ = ["HELP", "NAME", "add_arguments", "load_mag_calibration", "read_samples", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", metavar="FILE.csv", help="columns mx,my,mz in microtesla (optional t,ax,ay,az)")
    parser.add_argument("--method", choices=METHODS, default="lsq", help="lsq (default) or ellipsoid")
    parser.add_argument("--field-ut", type=float, default=None, help="site field strength in microtesla")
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


def read_samples(path: str | Path) -> tuple[np.ndarray, np.ndarray | None]:
    """(N, 3) magnetometer samples and, when the columns exist, (N, 3) accelerometer samples."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise CalibrationError(f"{p}: no such file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise CalibrationError(f"{p}: cannot read: {err}") from None
    reader = csv.DictReader(line for line in text.splitlines() if line.strip() and not line.startswith("#"))
    header = [h.strip() for h in (reader.fieldnames or [])]
    reader.fieldnames = header
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        raise CalibrationError(f"{p}: missing column {missing[0]!r} (header: {','.join(header) or 'empty'})")
    has_accel = all(c in header for c in ACCEL)
    mag: list[list[float]] = []
    acc: list[list[float]] = []
    for row_no, row in enumerate(reader, start=2):  # line 1 is the header
        values = []
        for col in REQUIRED + (ACCEL if has_accel else ()):
            raw = (row.get(col) or "").strip()
            try:
                v = float(raw)
            except ValueError:
                raise CalibrationError(f"{p}: row {row_no}: column {col}: not a number: {raw!r}") from None
            if not math.isfinite(v):
                raise CalibrationError(f"{p}: row {row_no}: column {col}: NaN or infinite value")
            values.append(v)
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


def run(args: argparse.Namespace) -> int:
    if args.out:
        check_out_file(args.out)
    mag, acc = read_samples(args.file)
    cal = calibrate(
        mag,
        method=args.method,
        field_norm_ut=args.field_ut,
        mirror=args.mirror,
        accel=None if args.no_accel else acc,
        source=str(args.file),
    )
    if args.out:
        try:
            save_mag_calibration(cal, args.out)
        except OSError as err:
            raise ConfigError(f"--out {args.out}: cannot write: {err.strerror or err}") from None
    if args.json:
        print(json.dumps(cal.to_dict()))
    else:
        print(_summary(cal))
        if args.out:
            print(f"written {args.out}")
    return 0
