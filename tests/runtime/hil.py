"""Hardware in the loop without the hardware: `forestnav sim-machine` and `forestnav drive` as two processes.

sim-machine serves the firmware emulator on a pty and the receiver and detection streams on
loopback TCP ports, in real time; drive opens them from the profile sim-machine writes, exactly as
it would open /dev/ttyACM0 and a Duro's port. Each `HilRun` is one such pair; several run at once
(each pair uses a few percent of a core) so the suite waits for the longest, not the sum.
"""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import yaml

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"
CLI = [sys.executable, "-m", "forestnav.cli"]


def _deep_merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in over.items():
        out[k] = _deep_merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def last_json(text: str) -> dict[str, Any]:
    lines = [ln for ln in text.strip().splitlines() if ln.startswith("{")]
    if not lines:
        raise AssertionError(f"no JSON line in output:\n{text[-2000:]}")
    out: dict[str, Any] = json.loads(lines[-1])
    return out


class HilRun:
    """One sim-machine + drive pair. `start()`, then `finish()` for both summaries."""

    def __init__(
        self,
        name: str,
        scenario: Path,
        workdir: Path,
        *,
        gnss_format: str = "sbp",
        seed: int = 1,
        profile_patch: dict[str, Any] | None = None,
        drive_args: tuple[str, ...] = ("--autostart",),
        kill_drive_after_s: float | None = None,
        kill_signal: int = signal.SIGKILL,
    ) -> None:
        self.name = name
        self.scenario = scenario
        self.dir = workdir / name
        self.dir.mkdir(parents=True, exist_ok=True)
        self.gnss_format = gnss_format
        self.seed = seed
        self.profile_patch = profile_patch
        self.drive_args = drive_args
        self.kill_drive_after_s = kill_drive_after_s
        self.kill_signal = kill_signal
        self.drive_out = ""
        self.sim: subprocess.Popen[str] | None = None
        self.drive: subprocess.Popen[str] | None = None
        self.announce: dict[str, Any] = {}
        self.drive_started_s = 0.0
        self.ready_s: float | None = None  # when drive said READY (monotonic): kills are timed from it
        self._err_lines: list[str] = []
        self._out_lines: list[str] = []
        self._readers: list[threading.Thread] = []
        self.killed = False
        self.drive_summary: dict[str, Any] | None = None
        self.drive_code: int | None = None
        self.drive_err = ""
        self.sim_summary: dict[str, Any] = {}
        self.sim_err = ""

    def start_sim(self) -> None:
        self.sim = subprocess.Popen(
            [*CLI, "sim-machine", str(self.scenario), "--gnss-format", self.gnss_format, "--seed", str(self.seed),
             "--out-dir", str(self.dir)],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=self.dir,
        )  # fmt: skip

    def start_drive(self, timeout_s: float = 60.0) -> None:
        assert self.sim is not None and self.sim.stdout is not None
        ready, _, _ = select.select([self.sim.stdout], [], [], timeout_s)
        if not ready:
            raise AssertionError(f"{self.name}: sim-machine printed nothing in {timeout_s} s")
        line = self.sim.stdout.readline()
        if not line.startswith("{"):
            raise AssertionError(f"{self.name}: sim-machine's first line is not JSON: {line!r}")
        self.announce = json.loads(line)
        machine = Path(self.announce["machine"])
        if self.profile_patch:
            doc = yaml.safe_load(machine.read_text())
            machine.write_text(yaml.safe_dump(_deep_merge(doc, self.profile_patch), sort_keys=False))
        self.drive = subprocess.Popen(
            [*CLI, "drive", "--machine", str(machine), "--mission", self.announce["mission"], *self.drive_args,
             "--yes-the-area-is-clear", "--json"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=self.dir,
        )  # fmt: skip
        self.drive_started_s = time.monotonic()
        # both pipes drained as drive writes (a full pipe would stall it), stderr watched for READY
        assert self.drive.stdout is not None and self.drive.stderr is not None
        pipes = ((self.drive.stdout, self._out_lines), (self.drive.stderr, self._err_lines))
        self._readers = [threading.Thread(target=self._read, args=p, daemon=True) for p in pipes]
        for t in self._readers:
            t.start()

    def _read(self, pipe: Any, lines: list[str]) -> None:
        for line in pipe:
            if self.ready_s is None and "drive: READY" in line:
                self.ready_s = time.monotonic()
            lines.append(line)

    def poll_kill(self) -> None:
        """Signal drive `kill_drive_after_s` after it said READY (SIGKILL: no chance to zero anything itself).

        Timed from READY, not from the process's start: on a loaded machine the start-up (imports, the
        kernels' warm-up, the wait for a fix) takes seconds more, and a signal timed from the start would land
        before the machine moved, or before drive had set its handlers."""
        if self.kill_drive_after_s is None or self.killed or self.drive is None or self.ready_s is None:
            return
        if time.monotonic() - self.ready_s >= self.kill_drive_after_s:
            self.drive.send_signal(self.kill_signal)
            self.killed = True

    def drive_done(self) -> bool:
        return self.drive is not None and self.drive.poll() is not None

    def finish(self, timeout_s: float = 240.0, linger_s: float = 0.0) -> None:
        """Wait for drive, then (after `linger_s`) stop sim-machine with SIGINT and read both summaries."""
        assert self.drive is not None and self.sim is not None
        self.drive_code = self.drive.wait(timeout=timeout_s)
        for t in self._readers:
            t.join(timeout=10)  # drive has exited: its pipes end
        self.drive_out, self.drive_err = "".join(self._out_lines), "".join(self._err_lines)
        out = self.drive_out
        if any(ln.startswith("{") for ln in out.splitlines()):
            self.drive_summary = last_json(out)
        if linger_s:
            time.sleep(linger_s)
        if self.sim.poll() is None:
            os.kill(self.sim.pid, signal.SIGINT)
        sim_out, self.sim_err = self.sim.communicate(timeout=60)
        self.sim_summary = last_json(sim_out)

    def close(self) -> None:
        for p in (self.drive, self.sim):
            if p is not None and p.poll() is None:
                p.kill()
                p.communicate(timeout=10)


def run_all(runs: list[HilRun], timeout_s: float = 300.0) -> None:
    """Start every pair, kill drives when due, and wait for all of them."""
    try:
        for r in runs:
            r.start_sim()
        for r in runs:
            r.start_drive()
        deadline = time.monotonic() + timeout_s
        while not all(r.drive_done() for r in runs):
            if time.monotonic() > deadline:
                raise AssertionError(f"drive still running after {timeout_s} s: "
                                     f"{[r.name for r in runs if not r.drive_done()]}")
            for r in runs:
                r.poll_kill()
            time.sleep(0.05)
        for r in runs:
            r.finish(linger_s=1.0 if r.killed else 0.0)
    except BaseException:
        for r in runs:
            r.close()
        raise
