"""`forestnav report FILE.mcap --out DIR`: turn a run record into an HTML page with figures."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "report"
HELP = "turn a run record (MCAP) into index.html with figures"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("record", type=Path, help="the MCAP file that `forestnav run --record` wrote")
    p.add_argument("--out", type=Path, help="folder for index.html and the PNG figures (default: RECORD without .mcap)")


def run(args: argparse.Namespace) -> int:
    from forestnav.core import progress
    from forestnav.report.html import write_report

    out = args.out if args.out is not None else args.record.with_suffix("")
    # the record streams through in bounded memory; a bar on a terminal shows how far (off when piped)
    rep = write_report(args.record, out, progress=progress.wanted())
    print(f"report: {rep.index} ({len(rep.figures)} figures)")
    return 0
