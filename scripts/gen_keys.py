#!/usr/bin/env python3
"""Write docs/keys.md, the reference of every scenario, machine-profile and mission key, from the config types.

Run from the repository: `.venv/bin/python scripts/gen_keys.py` (`--check` exits 1 when the file is stale).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from forestnav.config.reference import render

OUT = Path(__file__).resolve().parents[1] / "docs" / "keys.md"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if docs/keys.md differs from the code")
    parser.add_argument("--out", type=Path, default=OUT, help=f"where to write (default {OUT})")
    args = parser.parse_args(argv)
    text = render()
    if args.check:
        current = args.out.read_text(encoding="utf-8") if args.out.is_file() else ""
        if current != text:
            print(f"{args.out}: stale; run scripts/gen_keys.py", file=sys.stderr)
            return 1
        return 0
    args.out.write_text(text, encoding="utf-8")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
