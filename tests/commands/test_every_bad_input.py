"""A hostile user's inputs to every command: each one gets exit 2 and one stderr line naming the problem.

The cases are the issue's list (seeds, overflowing numbers, far coordinates, unsafe starts, output
paths that cannot be written, duplicate YAML keys, files that are not files) and the obvious
neighbours of each. Every case runs in-process through `forestnav.cli.main`, and each fails before
its work starts, so the whole table takes a few seconds.
"""

from __future__ import annotations

import os
import textwrap
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from forestnav.cli import main

SQUARE = str(Path(__file__).resolve().parents[2] / "scenarios" / "square.yaml")

BASE = """
name: t
start: {x: 0, y: 0, yaw_deg: 0}
waypoints: [[5, 0]]
"""

MACHINE = "name: m\n"
MISSION = "name: mi\nwaypoints: [[5, 0]]\n"


class Files:
    """The bad and good files the cases refer to, made once in a temporary folder."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.fifo = root / "fifo"
        os.mkfifo(self.fifo)
        self.existing = self.text("existing.txt", "already here\n")
        self.garbage = root / "garbage.bin"
        self.garbage.write_bytes(bytes(np.random.default_rng(7).integers(0, 256, 4096, dtype=np.uint8)))
        self.empty = self.text("empty.yaml", "")
        self.machine = self.text("machine.yaml", MACHINE)
        self.mission = self.text("mission.yaml", MISSION)
        grid = np.zeros((5, 5), np.uint8)
        np.save(root / "grid.npy", grid)
        self.grid = root / "grid.npy"
        np.save(root / "objects.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
        self.objects = root / "objects.npy"
        self.count = 0

    def wrong_onnx(self) -> Path:
        """An ONNX model that loads and runs but whose output (1, 7) is no YOLO head."""
        import onnx
        from onnx import TensorProto, helper, numpy_helper

        path = self.root / "wrong.onnx"
        if not path.exists():
            row = numpy_helper.from_array(np.zeros((1, 7), np.float32))
            nodes = [helper.make_node("ReduceMax", ["images"], ["peak"], keepdims=0),
                     helper.make_node("Constant", [], ["row"], value=row),
                     helper.make_node("Add", ["row", "peak"], ["output0"])]
            graph = helper.make_graph(nodes, "wrong", [helper.make_tensor_value_info("images", TensorProto.FLOAT,
                                                                                     [1, 3, 64, 64])],
                                      [helper.make_tensor_value_info("output0", TensorProto.FLOAT, [1, 7])])
            onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)], ir_version=8), str(path))
        return path

    def text(self, name: str, content: str) -> Path:
        p = self.root / name
        p.write_text(content, encoding="utf-8")
        return p

    def scenario(self, extra: str = "", base: str = BASE) -> str:
        self.count += 1
        return str(self.text(f"s{self.count}.yaml", textwrap.dedent(base) + textwrap.dedent(extra)))


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> Files:
    return Files(tmp_path_factory.mktemp("bad"))


Case = tuple[str, Callable[[Files], list[str]], str]

BIG_INT = "9" * 400
NO_START = "name: t\nwaypoints: [[5, 0]]\n"


def _run(extra: str, base: str = BASE) -> Callable[[Files], list[str]]:
    return lambda f: ["run", f.scenario(extra, base)]


RUN_CASES: list[Case] = [
    ("seed -1", lambda f: ["run", SQUARE, "--seed", "-1"], "argument --seed: a seed is an integer in 0..2**63-1"),
    ("seed 2**64", lambda f: ["run", SQUARE, "--seed", str(2**64)], "argument --seed"),
    ("seed word", lambda f: ["run", SQUARE, "--seed", "one"], "argument --seed"),
    ("perception unknown", lambda f: ["run", SQUARE, "--perception", "radar"], "argument --perception"),
    ("lidar model unknown", _run("sensors: {lidar: {model: hdl64}}\n"), "model must be one of oracle, vlp16"),
    ("camera model unknown", _run("sensors: {people: {model: zed}}\n"), "model must be one of oracle, d435"),
    ("vlp16 dropout 2", _run("sensors: {lidar: {model: vlp16, vlp16: {dropout_probability: 2}}}\n"),
     "dropout_probability must be in [0, 1]"),
    ("obstacle height 0", _run("obstacles: [{shape: circle, x: 9, y: 9, radius: 0.3, height: 0}]\n"),
     "obstacles[0].height: expected a positive number"),
    ("seed in file -3", _run("seed: -3\n"), "seed: expected a seed in [0, 2**63)"),
    ("seed in file 1.5", _run("seed: 1.5\n"), "seed: expected an integer"),
    ("400-digit waypoint", _run("", BASE.replace("[[5, 0]]", f"[[{BIG_INT}, 0]]")), "waypoints[0][0]"),
    ("5000-digit number", _run(f"duration_limit_s: {'9' * 5000}\n"), "a value cannot be read"),
    ("start x 1e8", _run("", BASE.replace("x: 0,", "x: 1.0e+8,")), "start: (1e+08, 0) lies 100000 km"),
    ("UTM as local", _run("", BASE.replace("[[5, 0]]", "[[552000, 4450000]]")), "looks like a UTM easting"),
    ("waypoint 1e7 away", _run("", BASE.replace("[[5, 0]]", "[[1e7, 0]]")), "waypoints[0]: (1e+07, 0) lies"),
    ("obstacle far away", _run("obstacles: [{shape: circle, x: 9e6, y: 0, radius: 1}]\n"), "obstacles[0]"),
    ("person far away", _run("people: [{path: [[0, 9e6]]}]\n"), "people[0].path[0]"),
    ("geofence far away", _run("geofence: [[-1, -1], [9e6, -1], [9e6, 9e6]]\n"), "geofence[1]"),
    ("start in a circle", _run("obstacles: [{shape: circle, x: 0.5, y: 0, radius: 1}]\n"), "touches obstacles[0]"),
    ("start in a box", _run("obstacles: [{shape: box, x: 0, y: 1, length: 1, width: 1}]\n"), "touches obstacles[0]"),
    ("start outside the fence", _run("geofence: [[3, -3], [9, -3], [9, 3], [3, 3]]\n"), "is not inside the geofence"),
    ("control rate 1e6", _run("control_rate_hz: 1e6\n"), "control_rate_hz: expected a control rate within"),
    ("control rate 0.001", _run("control_rate_hz: 0.001\n"), "control_rate_hz: expected a control rate within"),
    ("control rate 30", _run("control_rate_hz: 30\n"), "must divide it"),
    ("control rate string", _run("control_rate_hz: fast\n"), "control_rate_hz"),
    ("duplicate name", _run("name: u\n"), "duplicate key 'name' (first at line 2)"),
    ("duplicate waypoints", _run("waypoints: [[6, 0]]\n"), "duplicate key 'waypoints'"),
    ("duplicate nested key", _run("", BASE.replace("yaw_deg: 0", "x: 1")), "duplicate key 'x'"),
    ("duration a year", _run("duration_limit_s: 3.2e7\n"), "duration_limit_s: expected at most 86400 s"),
    ("duration negative", _run("duration_limit_s: -1\n"), "duration_limit_s: expected a positive number"),
    ("duration nan", _run("duration_limit_s: .nan\n"), "duration_limit_s: expected a finite number"),
    ("start x inf", _run("", BASE.replace("x: 0,", "x: .inf,")), "start.x: expected a finite number"),
    ("a 13th month", _run("description: 2026-13-45\n"), "a value cannot be read: month must be in 1..12"),
    ("deep nesting", _run("description: " + "[" * 2000 + "\n"), "not valid YAML"),
    ("a key that is a number", _run("1: one\n"), "keys must be strings"),
    ("misspelt key", _run("waypionts: []\n"), "did you mean 'waypoints'"),
    ("no start", _run("", NO_START), "start: required key is missing"),
    ("start x string", _run("", BASE.replace("x: 0,", "x: east,")), "start.x: expected a number"),
    ("yaw twice", _run("", BASE.replace("yaw_deg: 0", "yaw_deg: 0, yaw_rad: 0")), "either 'yaw_deg' or 'yaw_rad'"),
    ("no waypoints", _run("", BASE.replace("[[5, 0]]", "[]")), "needs at least one waypoint"),
    ("waypoint of one number", _run("", BASE.replace("[[5, 0]]", "[[5]]")), "waypoints[0]"),
    ("waypoint a word", _run("", BASE.replace("[[5, 0]]", "[north]")), "waypoints[0]"),
    ("lat/lon without datum", _run("", BASE.replace("[[5, 0]]", "[{lat: 40.2, lon: -8.4}]")), "needs a 'datum'"),
    ("latitude 100", _run("datum: {lat: 100, lon: 0}\n"), "datum.lat: latitude must be within [-90, 90]"),
    ("shape unknown", _run("obstacles: [{shape: tree, x: 3, y: 3}]\n"), "unknown shape 'tree'"),
    ("radius negative", _run("obstacles: [{shape: circle, x: 3, y: 3, radius: -1}]\n"), "radius"),
    ("person speed negative", _run("people: [{path: [[3, 3]], speed_mps: -1}]\n"), "speed_mps"),
    ("geofence of two points", _run("geofence: [[0, 0], [1, 1]]\n"), "at least 3 points"),
    ("waypoint outside the fence", _run("geofence: [[-2, -2], [3, -2], [3, 2], [-2, 2]]\n"), "outside the geofence"),
    ("gnss mode unknown", _run("gnss: {mode: perfect}\n"), "gnss.mode"),
    ("not a mapping", _run("", "- 1\n- 2\n"), "must be a YAML mapping"),
    ("controller unknown", lambda f: ["run", SQUARE, "--controller", "nope"], "unknown controller 'nope'"),
    ("planner unknown", lambda f: ["run", SQUARE, "--planner", "nope"], "unknown planner 'nope'"),
    ("port 70000", lambda f: ["run", SQUARE, "--dashboard", "--port", "70000"], "argument --port"),
    ("speed -1", lambda f: ["run", SQUARE, "--dashboard", "--speed", "-1"], "argument --speed"),
    ("speed nan", lambda f: ["run", SQUARE, "--dashboard", "--speed", "nan"], "argument --speed"),
    ("--out is a file", lambda f: ["run", SQUARE, "--out", str(f.existing)], "exists and is not a directory"),
    ("--out under /proc", lambda f: ["run", SQUARE, "--out", "/proc/forestnav/x"], "--out /proc/forestnav/x"),
    ("--record is a folder", lambda f: ["run", SQUARE, "--record", str(f.root)], "--record"),
    ("--record under /proc", lambda f: ["run", SQUARE, "--record", "/proc/x.mcap"], "--record /proc/x.mcap"),
    ("scenario missing", lambda f: ["run", str(f.root / "nope.yaml")], "file not found"),
    ("scenario a folder", lambda f: ["run", str(f.root)], "not a file"),
    ("scenario a FIFO", lambda f: ["run", str(f.fifo)], "not a file"),
    ("scenario /dev/zero", lambda f: ["run", "/dev/zero"], "not a file"),
    ("scenario binary", lambda f: ["run", str(f.garbage)], "cannot read the file"),
    ("scenario empty", lambda f: ["run", str(f.empty)], "the file is empty"),
]

COMPARE_CASES: list[Case] = [
    ("seeds negative", lambda f: ["compare", SQUARE, "--seeds", "-1"], "--seeds must be A-B"),
    ("seeds backwards", lambda f: ["compare", SQUARE, "--seeds", "5-1"], "runs backwards"),
    ("seeds too many", lambda f: ["compare", SQUARE, "--seeds", "1-100000"], "more than 1000 seeds"),
    ("seed too big", lambda f: ["compare", SQUARE, "--seeds", str(2**64)], "a seed is an integer in 0..2**63-1"),
    ("jobs 0", lambda f: ["compare", SQUARE, "--jobs", "0"], "argument --jobs"),
    ("jobs word", lambda f: ["compare", SQUARE, "--jobs", "many"], "argument --jobs"),
    ("controller unknown", lambda f: ["compare", SQUARE, "--controllers", "nope"], "unknown controller 'nope'"),
    ("controllers empty", lambda f: ["compare", SQUARE, "--controllers", ","], "--controllers must be"),
    ("set without =", lambda f: ["compare", SQUARE, "--set", "seed"], "--set expects KEY=VALUE"),
    ("set bad YAML", lambda f: ["compare", SQUARE, "--set", "seed=[1"], "is not valid YAML"),
    ("set far start", lambda f: ["compare", SQUARE, "--set", "start.x=1e8"], "start: (1e+08"),
    ("set a number key through", lambda f: ["compare", SQUARE, "--set", "name.x=1"], "name is not a mapping"),
    ("--out is a file", lambda f: ["compare", SQUARE, "--out", str(f.existing)], "exists and is not a directory"),
    ("--out under /proc", lambda f: ["compare", SQUARE, "--out", "/proc/forestnav/x"], "--out /proc/forestnav/x"),
    ("scenario missing", lambda f: ["compare", str(f.root / "nope.yaml")], "file not found"),
    ("scenario duplicate key", lambda f: ["compare", f.scenario("name: u\n")], "duplicate key 'name'"),
]


def _plan(*extra: str, grid: Callable[[Files], Path] = lambda f: f.grid) -> Callable[[Files], list[str]]:
    return lambda f: ["plan", "--grid", str(grid(f)), "--start", "0,0", "--goal", "4,4", *extra]


PLAN_CASES: list[Case] = [
    ("dstar_lite with weights", _plan("--planner", "dstar_lite", "--weights", "0.5,8,0.5"), "applies to astar only"),
    ("grid is text", _plan(grid=lambda f: f.existing), "not a .npy file (no NumPy header)"),
    ("grid is random bytes", _plan(grid=lambda f: f.garbage), "not a .npy file (no NumPy header)"),
    ("grid holds objects", _plan(grid=lambda f: f.objects), "holds Python objects, not a uint8 grid"),
    ("grid a FIFO", _plan(grid=lambda f: f.fifo), "not a regular file"),
    ("grid a folder", _plan(grid=lambda f: f.root), "is a directory"),
    ("grid missing", _plan(grid=lambda f: f.root / "nope.npy"), "file not found"),
    ("weights nan", _plan("--weights", "nan,1,1"), "finite and >= 0"),
    ("start words", lambda f: ["plan", "--grid", str(f.grid), "--start", "a,b", "--goal", "1,1"], "ROW,COL"),
    ("goal outside", lambda f: ["plan", "--grid", str(f.grid), "--start", "0,0", "--goal", f"{2**70},1"], "outside"),
    ("planner unknown", _plan("--planner", "dijkstra"), "argument --planner: invalid choice"),
]

GNSS_CASES: list[Case] = [
    ("file missing", lambda f: ["gnss", str(f.root / "nope.nmea"), "--format", "nmea"], "no such file"),
    ("a folder", lambda f: ["gnss", str(f.root), "--format", "nmea"], "is a directory"),
    ("a FIFO", lambda f: ["gnss", str(f.fifo), "--format", "nmea"], "is a FIFO"),
    ("/dev/zero", lambda f: ["gnss", "/dev/zero", "--format", "sbp"], "is a character device"),
    ("format unknown", lambda f: ["gnss", str(f.existing), "--format", "ubx"], "unknown format 'ubx'"),
    ("text as SBP", lambda f: ["gnss", str(f.existing), "--format", "sbp"], "no SBP position"),
    ("bytes as NMEA", lambda f: ["gnss", str(f.garbage), "--format", "nmea"], "no NMEA fix or heading"),
    ("empty", lambda f: ["gnss", str(f.empty), "--format", "nmea"], "in 0 bytes"),
]

RECORD_CASES: list[Case] = [
    ("replay missing", lambda f: ["replay", str(f.root / "nope.mcap")], "nope.mcap"),
    ("replay text", lambda f: ["replay", str(f.existing)], "existing.txt"),
    ("replay a folder", lambda f: ["replay", str(f.root)], "bad"),
    ("replay a FIFO", lambda f: ["replay", str(f.fifo)], "fifo"),
    ("replay garbage", lambda f: ["replay", str(f.garbage)], "garbage.bin"),
    ("report missing", lambda f: ["report", str(f.root / "nope.mcap")], "nope.mcap"),
    ("report text", lambda f: ["report", str(f.existing)], "existing.txt"),
    ("report a FIFO", lambda f: ["report", str(f.fifo)], "fifo"),
    ("report /dev/zero", lambda f: ["report", "/dev/zero"], "/dev/zero"),
]

DRIVE_CASES: list[Case] = [
    ("machine missing", lambda f: ["drive", "--machine", str(f.root / "no.yaml"), "--mission", str(f.mission),
                                   "--dry-run"], "file not found"),
    ("mission missing", lambda f: ["drive", "--machine", str(f.machine), "--mission", str(f.root / "no.yaml"),
                                   "--dry-run"], "file not found"),
    ("machine a FIFO", lambda f: ["drive", "--machine", str(f.fifo), "--mission", str(f.mission), "--dry-run"],
     "not a file"),
    ("machine binary", lambda f: ["drive", "--machine", str(f.garbage), "--mission", str(f.mission), "--dry-run"],
     "cannot read the file"),
    ("mission duplicate key", lambda f: ["drive", "--machine", str(f.machine), "--mission",
                                         str(f.text("dup.yaml", MISSION + "name: again\n")), "--dry-run"],
     "duplicate key 'name'"),
    ("mission UTM as local", lambda f: ["drive", "--machine", str(f.machine), "--mission",
                                        str(f.text("utm.yaml", "name: u\nwaypoints: [[552000, 4450000]]\n")),
                                        "--dry-run"], "looks like a UTM easting"),
    ("dashboard port", lambda f: ["drive", "--machine", str(f.machine), "--mission", str(f.mission),
                                  "--dashboard-port", "-1"], "argument --dashboard-port"),
    ("record a folder", lambda f: ["drive", "--machine", str(f.machine), "--mission", str(f.mission), "--dry-run",
                                   "--record", str(f.root)], "--record"),
    ("format unknown", lambda f: ["drive", "--machine", str(f.machine), "--mission", str(f.mission),
                                  "--gnss-format", "ubx"], "argument --gnss-format"),
    ("machine rate 1e6", lambda f: ["drive", "--machine", str(f.text("fast.yaml", "name: m\ncontrol_rate_hz: 1e6\n")),
                                    "--mission", str(f.mission), "--dry-run"], "control_rate_hz"),
    ("person model missing", lambda f: ["drive", "--machine", str(f.machine), "--mission", str(f.mission),
                                        "--dry-run", "--person-model", str(f.root / "no.onnx")], "file not found"),
    ("person model not ONNX", lambda f: ["drive", "--machine", str(f.machine), "--mission", str(f.mission),
                                         "--dry-run", "--person-model", str(f.garbage)], "garbage.bin"),
    ("person model wrong output", lambda f: ["drive", "--machine", str(f.machine), "--mission", str(f.mission),
                                             "--dry-run", "--person-model", str(f.wrong_onnx())], "(1, 7)"),
    ("lidar and obstacles both", lambda f: ["drive", "--machine", str(f.machine), "--mission",
                                            str(f.text("datum.yaml", MISSION + "datum: {lat: 40.2, lon: -8.4}\n")),
                                            "--dry-run", "--gnss", "tcp://127.0.0.1:9", "--obstacles",
                                            "tcp://127.0.0.1:9", "--lidar", "udp://0.0.0.0:2368", "--people",
                                            "tcp://127.0.0.1:9"], "devices.obstacles and devices.lidar both set"),
    ("machine lidar mount in perception",
     lambda f: ["drive", "--machine", str(f.text("pm.yaml", "name: m\nperception: {lidar: {mount: {}}}\n")),
                "--mission", str(f.mission), "--dry-run"],
     "perception.lidar.mount: set it as mounts.lidar"),
]

SIM_MACHINE_CASES: list[Case] = [
    ("seed -1", lambda f: ["sim-machine", SQUARE, "--seed", "-1"], "argument --seed"),
    ("start in obstacle",
     lambda f: ["sim-machine", f.scenario("obstacles: [{shape: circle, x: 0, y: 0, radius: 1}]\n")],
     "touches obstacles[0]"),
    ("format unknown", lambda f: ["sim-machine", SQUARE, "--gnss-format", "ubx"], "argument --gnss-format"),
    ("point clouds", lambda f: ["sim-machine", f.scenario("sensors: {lidar: {model: vlp16}}\n")],
     "sensors.lidar.model: vlp16 is simulated by `forestnav run`"),
    ("out-dir a file", lambda f: ["sim-machine", SQUARE, "--out-dir", str(f.existing)], "is not a directory"),
]

CLI_CASES: list[Case] = [
    ("unknown command", lambda f: ["fly"], "invalid choice: 'fly'"),
    ("no command", lambda f: [], "the following arguments are required: command"),
    ("run without a scenario", lambda f: ["run"], "forestnav run: error: the following arguments are required"),
    ("a prefix of a flag", lambda f: ["run", SQUARE, "--se", "-1"], "forestnav run: error: argument --seed"),
]

ALL = [
    *(("run", *c) for c in RUN_CASES),
    *(("compare", *c) for c in COMPARE_CASES),
    *(("plan", *c) for c in PLAN_CASES),
    *(("gnss", *c) for c in GNSS_CASES),
    *(("record", *c) for c in RECORD_CASES),
    *(("drive", *c) for c in DRIVE_CASES),
    *(("sim-machine", *c) for c in SIM_MACHINE_CASES),
    *(("cli", *c) for c in CLI_CASES),
]


def test_the_table_has_over_a_hundred_cases() -> None:
    assert len(ALL) >= 100
    assert len({(group, name) for group, name, _, _ in ALL}) == len(ALL)  # each a named case


@pytest.mark.timeout(20)  # a FIFO or a device that is read would hang: the timeout turns that into a failure
@pytest.mark.parametrize(("group", "name", "argv", "fragment"), ALL, ids=[f"{g}: {n}" for g, n, _, _ in ALL])
def test_bad_input_is_one_line_and_exit_2(
    files: Files, capsys: pytest.CaptureFixture[str], group: str, name: str, argv: Callable[[Files], list[str]],
    fragment: str,
) -> None:
    code = main(argv(files))
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert "Traceback" not in err
    assert code == 2, (code, out, err)
    assert len(lines) == 1, err
    assert fragment in lines[0], lines[0]
    assert not lines[0].startswith("forestnav: forestnav")  # argparse's line names the command once
