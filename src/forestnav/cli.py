"""forestnav command line: parses arguments and calls library functions; nothing else."""

from __future__ import annotations

import argparse
import gc
import importlib
import os
import pkgutil
import sys
from collections.abc import Sequence
from types import ModuleType

import forestnav.commands as commands_pkg
from forestnav import __version__
from forestnav.core.errors import ForestnavError

EXIT_BAD_INPUT = 2


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as one line and exit code 2 (argparse's own code)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"forestnav: {self.prog}: {message}\n")
        raise SystemExit(EXIT_BAD_INPUT)


def _command_names() -> list[str]:
    """Command module names; a module `calibrate_mag` serves the command `calibrate-mag`."""
    return sorted(m.name for m in pkgutil.iter_modules(commands_pkg.__path__) if not m.name.startswith("_"))


def _command_modules(argv: Sequence[str]) -> list[ModuleType]:
    # Import only the command being run: start-up time counts, and some commands need heavy libraries.
    names = _command_names()
    wanted = argv[0].replace("-", "_") if argv else None
    if wanted in names:
        names = [wanted]
    return [importlib.import_module(f"{commands_pkg.__name__}.{n}") for n in names]


def build_parser(argv: Sequence[str] = ()) -> argparse.ArgumentParser:
    parser = _Parser(prog="forestnav", description="Navigation stack for autonomous forestry tractors.")
    parser.add_argument("--version", action="version", version=f"forestnav {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for mod in _command_modules(argv):
        p = sub.add_parser(mod.NAME, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser(argv).parse_args(argv)
    try:
        return int(args._run(args))
    except ForestnavError as err:
        sys.stderr.write(f"forestnav: error: {err}\n")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        sys.stderr.write("forestnav: interrupted\n")
        return 130
    except BrokenPipeError:  # the reader went away (`| head`): stop quietly, as other tools do
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0


def entry() -> None:
    """The console script: `main`, then exit without the interpreter's last full garbage collection.

    Everything is written and closed by then; freezing the heap skips a traversal of every object
    that costs ~20 ms at exit (of a ~0.6 s square run).
    """
    code = main()
    gc.freeze()
    raise SystemExit(code)


if __name__ == "__main__":
    entry()
