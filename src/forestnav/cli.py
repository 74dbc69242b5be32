"""forestnav command line: parses arguments and calls library functions; nothing else."""

from __future__ import annotations

import argparse
import gc
import importlib
import os
import pkgutil
import signal
import sys
import threading
from collections.abc import Sequence
from types import ModuleType

import forestnav.commands as commands_pkg
from forestnav import __version__
from forestnav.core.errors import ForestnavError, Terminated

EXIT_BAD_INPUT = 2


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as one line and exit code 2 (argparse's own code)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        # prog is "forestnav" or "forestnav run": the line names the command once
        sys.stderr.write(f"{self.prog}: error: {message}\n")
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


def _terminate(signum: int, frame: object) -> None:
    raise Terminated()


def _on_sigterm() -> object:
    """SIGTERM (systemd, `kill`, a CI timeout) ends a command as Ctrl-C does: what it recorded is written."""
    if threading.current_thread() is not threading.main_thread():
        return None
    if signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:
        return None  # someone (a test harness, an embedding program) chose its own handling
    return signal.signal(signal.SIGTERM, _terminate)


ROS_COMMANDS = ("ros", "ros-sim")  # their FROM:=TO arguments are ROS's (remappings, roslaunch's __name:=, __log:=)


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    remaps: list[str] = []
    if argv and argv[0] in ROS_COMMANDS:  # anywhere on the line, as roslaunch appends them after the options
        remaps = [a for a in argv[1:] if ":=" in a]
        argv = [a for a in argv if ":=" not in a]
    try:
        args = build_parser(argv).parse_args(argv)
    except SystemExit as done:  # a usage error (2, its line written) or --help/--version (0): a code, as below
        return done.code if isinstance(done.code, int) else 0
    if remaps:
        args.remap = remaps
    previous = _on_sigterm()
    try:
        return int(args._run(args))
    except ForestnavError as err:
        sys.stderr.write(f"forestnav: error: {err}\n")
        return EXIT_BAD_INPUT
    except Terminated:
        sys.stderr.write("forestnav: terminated\n")
        return 143  # 128 + SIGTERM, as a shell reports it
    except KeyboardInterrupt:
        sys.stderr.write("forestnav: interrupted\n")
        return 130
    except BrokenPipeError:  # the reader went away (`| head`): stop quietly, as other tools do
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)  # type: ignore[arg-type]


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
