"""A real ROS master for each test that asks for one: `roscore` on a free port of 127.0.0.1, stopped after.

Tests that use it skip (one line) where rospy cannot be imported: ROS 1 is Debian's, built for
/usr/bin/python3, and `make ros` runs these tests in a venv made from it. The conversions' tests
need no ROS and run everywhere.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import pytest

NO_ROS = "ROS 1 (rospy) is not importable here: `make ros` runs these tests"

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class Master:
    env: dict[str, str]
    proc: subprocess.Popen[bytes]
    home: Path
    children: list[subprocess.Popen[Any]] = field(default_factory=list)

    def start(self, *argv: str, stdout: int | IO[Any] = subprocess.PIPE) -> subprocess.Popen[str]:
        """A forestnav command (or a ROS tool, when argv[0] is not a forestnav command) against this master."""
        cmd = list(argv) if argv[0] in ("rostopic", "rosbag", "rosservice", "rosparam") else [
            sys.executable, "-m", "forestnav.cli", *argv]
        p = subprocess.Popen(cmd, env=self.env, stdout=stdout, stderr=subprocess.PIPE, text=True, cwd=self.home)
        self.children.append(p)
        return p

    def run(self, *argv: str, timeout: float = 30.0) -> subprocess.CompletedProcess[str]:
        cmd = list(argv)
        return subprocess.run(cmd, env=self.env, capture_output=True, text=True, timeout=timeout, cwd=self.home)

    def set_param(self, name: str, value: Any) -> None:
        import rosgraph

        rosgraph.Master("/pytest", master_uri=self.env["ROS_MASTER_URI"]).setParam(name, value)


@pytest.fixture
def roscore(tmp_path: Path) -> Iterator[Master]:
    pytest.importorskip("rospy", reason=NO_ROS)
    port = free_port()
    env = {**os.environ, "ROS_MASTER_URI": f"http://127.0.0.1:{port}", "ROS_IP": "127.0.0.1",
           "ROS_HOSTNAME": "127.0.0.1", "ROS_HOME": str(tmp_path / "ros_home"), "PYTHONUNBUFFERED": "1"}  # fmt: skip
    env.pop("ROS_NAMESPACE", None)
    proc = subprocess.Popen(["roscore", "-p", str(port)], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)  # fmt: skip
    import rosgraph

    master = rosgraph.Master("/pytest", master_uri=env["ROS_MASTER_URI"])
    deadline = time.monotonic() + 30.0
    while True:
        try:
            master.getPid()
            break
        except Exception:
            if time.monotonic() > deadline or proc.poll() is not None:
                proc.kill()
                pytest.fail("roscore did not come up within 30 s")
            time.sleep(0.2)
    m = Master(env, proc, tmp_path)
    try:
        yield m
    finally:
        for c in m.children:
            if c.poll() is None:
                c.terminate()
        for c in m.children:
            try:
                c.wait(10)
            except subprocess.TimeoutExpired:
                c.kill()
        os.killpg(proc.pid, 15)
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, 9)


def last_json(text: str) -> dict[str, Any]:
    for line in reversed(text.strip().splitlines()):
        if line.startswith("{"):
            return dict(json.loads(line))
    raise AssertionError(f"no JSON line in {text[-2000:]!r}")
