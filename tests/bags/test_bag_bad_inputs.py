"""Bags and exports that cannot be: each is exit 2 with one stderr line naming the file or flag, never a traceback."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path

import pytest
from bagdata import Cli, Msg, straight_drive, write_bag

from forestnav.bags import contract as C


class Files:
    """The bags and files the cases use, made once per case in its own folder."""

    def __init__(self, root: Path, record: Path) -> None:
        self.root, self.record = root, record
        self.machine = root / "machine.yaml"
        self.machine.write_text("name: m\nmounts: {antenna_fwd_m: 0.0, antenna_left_m: 0.0}\n")
        self.mission = root / "mission.yaml"
        self.mission.write_text("name: mi\ndatum: {lat: 40.2033, lon: -8.4103}\nwaypoints: [[30, 0]]\n")

    def drive(self, name: str = "drive.bag", fmt: str = "ros1", msgs: list[Msg] | None = None) -> Path:
        return write_bag(fmt, self.root / name, straight_drive(duration_s=2.0) if msgs is None else msgs)

    def text(self, name: str, content: str) -> Path:
        p = self.root / name
        p.write_text(content)
        return p

    def both(self) -> list[str]:
        return ["--machine", str(self.machine), "--mission", str(self.mission)]


def _truncated(f: Files) -> Path:
    bag = f.drive()
    data = bag.read_bytes()
    cut = f.root / "cut.bag"
    cut.write_bytes(data[: len(data) // 3])
    return cut


def _renamed(f: Files) -> Path:
    bag = f.drive()
    return bag.rename(f.root / "drive.data")


def _bad_metadata(f: Files) -> Path:
    bag = f.drive("r2", "ros2")
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: [unclosed\n")
    return bag


def _contract_with_bad_inputs(f: Files) -> Path:
    return f.drive("contract.bag", msgs=[
        Msg(C.SETUP_TOPIC, "text", 0.0, text="{}"),
        Msg(C.INPUTS_TOPIC, "text", 0.05, text='{"t_s": 0.05, "inputs": [{"type": "Imu", "t_s": 0.0}]}'),
    ])  # fmt: skip


def _all_fixes_bad(f: Files) -> Path:
    return f.drive(msgs=[Msg("/gps/fix", "fix", i / 10, math.nan, math.nan, frame="gps") for i in range(5)])


def _two_fix_topics(f: Files) -> Path:
    return f.drive(
        msgs=straight_drive(duration_s=1.0, fix_topic="/a/fix") + straight_drive(1.0, 1.0, fix_topic="/b/fix")
    )


Case = tuple[str, Callable[[Files], list[str]], str]
CASES: list[Case] = [
    (
        "replay text",
        lambda f: ["replay", str(f.text("notes.bag", "hello\n"))],
        "not an MCAP file nor a ROS bag (it starts with neither the MCAP magic, '#ROSBAG V2.0'",
    ),
    (
        "replay a folder without metadata.yaml",
        lambda f: ["replay", str(f.root)],
        "not a file, and not a ROS 2 bag directory (no metadata.yaml in it)",
    ),
    ("foreign bag without --machine", lambda f: ["replay", str(f.drive()), "--mission", str(f.mission)], "--machine: "),
    ("foreign bag without --mission", lambda f: ["replay", str(f.drive()), "--machine", str(f.machine)], "--mission: "),
    (
        "a bag with none of the topics",
        lambda f: ["replay", str(f.drive(msgs=[Msg("/chatter", "text", 0.0, text="hi")])), *f.both()],
        "no sensor_msgs/msg/NavSatFix topic and no forestnav",
    ),
    (
        "--fix-topic absent",
        lambda f: ["replay", str(f.drive()), *f.both(), "--fix-topic", "/nope"],
        "--fix-topic /nope: no such topic in",
    ),
    (
        "--imu-topic of another type",
        lambda f: ["replay", str(f.drive()), *f.both(), "--imu-topic", "/gps/fix"],
        "--imu-topic /gps/fix: a sensor_msgs/msg/NavSatFix topic in",
    ),
    (
        "two NavSatFix topics",
        lambda f: ["replay", str(_two_fix_topics(f)), *f.both()],
        "has 2 sensor_msgs/msg/NavSatFix topics (/a/fix, /b/fix): choose one",
    ),
    (
        "every fix unusable",
        lambda f: ["replay", str(_all_fixes_bad(f)), *f.both()],
        "drive.bag: no usable message on /gps/fix (fix_bad_position 5)",
    ),
    ("truncated ROS 1 bag", lambda f: ["replay", str(_truncated(f)), *f.both()], "cut.bag: cannot read the ROS 1 bag"),
    (
        "ROS 1 bag not named .bag",
        lambda f: ["replay", str(_renamed(f)), *f.both()],
        "drive.data: a ROS 1 bag, but rosbags reads one only when its name ends in .bag",
    ),
    (
        "ROS 2 bag with a broken metadata.yaml",
        lambda f: ["replay", str(_bad_metadata(f)), *f.both()],
        "r2: cannot read the ROS 2 bag",
    ),
    (
        "--machine missing",
        lambda f: ["replay", str(f.drive()), "--machine", str(f.root / "no.yaml"), "--mission", str(f.mission)],
        "--machine " + "{root}/no.yaml: file not found",
    ),
    (
        "contract bag with an input it cannot rebuild",
        lambda f: ["replay", str(_contract_with_bad_inputs(f))],
        "/forestnav/inputs message 0: cannot rebuild the /forestnav/inputs message's inputs",
    ),
    (
        "export over an existing bag",
        lambda f: ["export", str(f.record), "--to", "ros1", str(f.drive("x.bag"))],
        "x.bag: exists; not overwriting it",
    ),
    (
        "export over an existing folder",
        lambda f: ["export", str(f.record), "--to", "ros2", str(f.root)],
        "exists; not overwriting it",
    ),
    (
        "export --to ros3",
        lambda f: ["export", str(f.record), "--to", "ros3", str(f.root / "o")],
        "argument --to: invalid choice: 'ros3'",
    ),
    (
        "export a text file",
        lambda f: ["export", str(f.text("notes.mcap", "hello\n")), "--to", "ros1", str(f.root / "o")],
        "not an MCAP file",
    ),
    (
        "export into a missing folder",
        lambda f: ["export", str(f.record), "--to", "ros1", str(f.root / "no" / "o.bag")],
        "the folder {root}/no does not exist",
    ),
    (
        "export ros2 named .bag",
        lambda f: ["export", str(f.record), "--to", "ros2", str(f.root / "o.bag")],
        "a ROS 2 bag is a directory, and a name ending in .bag reads as a ROS 1 bag",
    ),
    ("export a bag", lambda f: ["export", str(f.drive()), "--to", "ros2", str(f.root / "o")], "not an MCAP file"),
]


def test_there_are_twenty_cases() -> None:
    assert len(CASES) >= 20 and len({name for name, _, _ in CASES}) == len(CASES)


@pytest.mark.parametrize(("name", "argv", "expected"), CASES, ids=[c[0] for c in CASES])
def test_a_bad_bag_or_flag_is_exit_2_with_one_line(
    name: str, argv: Callable[[Files], list[str]], expected: str, tmp_path: Path, square_record: Path, cli: Cli
) -> None:
    f = Files(tmp_path, square_record)
    before = sorted(p.name for p in tmp_path.iterdir())
    args = argv(f)
    made = sorted(p.name for p in tmp_path.iterdir())
    code, lines, err = cli(*args)
    assert code == 2 and lines == [], (name, lines)
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert expected.format(root=tmp_path) in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == made and set(before) <= set(made)  # nothing half-written


def test_a_failed_export_leaves_nothing_behind(square_record: Path, tmp_path: Path, cli: Cli) -> None:
    older = tmp_path / "older.mcap"
    from mcap.reader import make_reader
    from mcap.writer import Writer

    with square_record.open("rb") as src, older.open("wb") as dst:  # the record without its setup metadata
        reader, writer = make_reader(src), Writer(dst)
        writer.start(profile="", library="test")
        for name, meta in ((m.name, m.metadata) for m in reader.iter_metadata()):
            if name != "forestnav.setup":
                writer.add_metadata(name, dict(meta))
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if schema is not None and schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = writer.register_channel(
                    channel.topic, channel.message_encoding, schemas.get(channel.schema_id, 0)
                )
            writer.add_message(channels[channel.id], message.log_time, message.data, message.publish_time)
        writer.finish()
    code, lines, err = cli("export", older, "--to", "ros2", tmp_path / "out", "--json")
    assert code == 2 and lines == [] and "written by an older forestnav" in err and "cannot be exported" in err
    assert not (tmp_path / "out").exists()
    assert json.dumps(sorted(p.name for p in tmp_path.iterdir())) == '["older.mcap"]'
