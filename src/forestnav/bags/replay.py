"""`forestnav replay` of a ROS bag: a ROS 1 `.bag`, a ROS 2 bag directory, or a ROS 2 `.mcap` / `.db3` file.

`replay_source(path, ...)` tells the kinds apart by content: an MCAP file without the `ros2` profile (a
forestnav record: its `forestnav.run` and `forestnav.setup` metadata) goes to `record.replay` unchanged; an MCAP
file with the `ros2` profile, a directory with a `metadata.yaml`, a file starting `#ROSBAG V2.0` or with
SQLite's header (a `.db3`) is a bag.

A bag with the contract topics (bags.contract: `/forestnav/inputs`, and `/forestnav/setup` or --machine and
--mission) is a `RecordedRun` like an MCAP record's, and `record.replay.replay_run` compares every tick's
decision with `/forestnav/decision`: the same `ReplayResult`.

A foreign bag (no contract topics) needs --machine and --mission. Its `sensor_msgs/NavSatFix`, `Imu` and
`MagneticField` messages (topics `DEFAULT_TOPICS`, or the only topic of the type when the default is absent)
become GnssFix, Imu and MagField, binned into ticks at the profile's control rate by header stamp (the bag's
receive time when a stamp is zero): tick k at k / rate s after the first message's stamp gets the messages
stamped in (t_k - 1/rate, t_k], or a later-arriving older one as a late measurement, as a live run would.
The first tick also gets `Engage(engaged=True)`. A message that cannot be used is skipped and counted by
reason (`REJECT_REASONS`), never a crash. The messages are converted as the ROS node converts them
(`forestnav.ros.convert`): NavSatFix status -> fix mode 0 single, 1 dgps, 2 rtk_fixed when the covariance gives
h_sigma <= convert.RTK_FIXED_SIGMA_M (else rtk_float), h_sigma = sqrt of the mean of the east and north
variances (the mode's nominal sigma without a covariance); the IMU and the magnetometer in body FLU axes
(REP 103; mounts.imu_axes is the raw receiver stream's, not applied here), the field in T as µT. There are
no recorded decisions, so the result (`BagReplayResult`) reports ticks, stops by reason, how far the estimate
moved, fixes by mode and the rejected messages by reason.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import struct
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from forestnav.bags import contract as C
from forestnav.bags import export as E
from forestnav.core.errors import ConfigError, ForestnavError
from forestnav.core.types import Engage, GnssFix, Measurement
from forestnav.record.replay import RecordedRun, ReplayResult, TickDecision
from forestnav.record.writer import RecordError

DEFAULT_TOPICS = {"fix": E.T_FIX, "imu": E.T_IMU, "mag": E.T_MAG}
TOPIC_TYPES = {"fix": E.NAVSATFIX, "imu": E.IMU, "mag": E.MAGNETICFIELD}
FLAGS = {"fix": "--fix-topic", "imu": "--imu-topic", "mag": "--mag-topic"}
STAMP_TOLERANCE_S = 5.0  # a stamp this far off its receive time (beyond the bag's first offset) is on another clock
REJECT_REASONS = (  # forestnav.ros.convert's reasons (the live node's), prefixed by the input, and the bag's own
    "fix_no_fix",  # NavSatFix status -1 (STATUS_NO_FIX)
    "fix_bad_status",  # a status outside -1..2
    "fix_bad_position",  # latitude or longitude NaN, infinite or out of range
    "fix_bad_covariance",  # a covariance said known, but negative or not finite
    "fix_far_from_datum",  # beyond the 50 km a mission may span about its datum (another site, a wrong datum)
    "imu_not_finite",
    "mag_not_finite",
    "<kind>_other_frame",  # a header.frame_id other than the topic's first usable message's (another sensor)
    "<kind>_stamp_off_clock",  # stamp - receive time off the bag's first such offset by > STAMP_TOLERANCE_S
    "<kind>_undecodable",  # the message's bytes do not deserialize as its type
)
ROS1_MAGIC = b"#ROSBAG V2.0"
SQLITE_MAGIC = b"SQLite format 3\x00"
MCAP_MAGIC = b"\x89MCAP0\r\n"
_NS = 1_000_000_000


@dataclass(frozen=True)
class BagReplayResult:
    """A foreign bag's replay: what the navigator did on its sensors (there are no decisions to compare)."""

    path: Path
    bag: str  # ros1 or ros2
    profile: str
    mission: str
    controller: str
    planner: str
    estimator: str
    control_rate_hz: float
    topics: dict[str, str | None]  # fix, imu, mag -> the topic read (None: the bag has none)
    notes: tuple[str, ...]  # topics chosen for an absent default, sensors missing
    ticks: int
    start_stamp_s: float  # ROS time of tick 0 (the first usable message's stamp)
    duration_s: float  # time of the last tick
    messages: dict[str, int]  # topic -> messages handed to the navigator
    rejected: dict[str, int]  # reason -> messages skipped
    receive_time_stamps: int  # messages stamped 0, binned by their receive time
    fixes_by_mode: dict[str, int]  # fixes handed to the navigator, by the mode read from their status
    actions: dict[str, int]  # go, slow, stop -> ticks
    stops: dict[str, int]  # stop reason -> ticks
    estimate_start_xy: tuple[float, float] | None  # the first valid estimate (local ENU about the mission's datum)
    estimate_end_xy: tuple[float, float] | None  # the last valid estimate
    phase: str  # at the last tick
    goal_index: int
    error: str | None = None  # the navigator raised while stepping a tick: the replay stopped there

    @property
    def moved_xy_m(self) -> tuple[float, float] | None:
        if self.estimate_start_xy is None or self.estimate_end_xy is None:
            return None
        return (
            self.estimate_end_xy[0] - self.estimate_start_xy[0],
            self.estimate_end_xy[1] - self.estimate_start_xy[1],
        )

    def to_json(self) -> dict[str, Any]:
        """The keys README's "Bags" paragraph lists; `decisions: null` marks it apart from a record's replay."""
        moved = self.moved_xy_m
        return {
            "record": str(self.path),
            "bag": self.bag,
            "decisions": None,
            "profile": self.profile,
            "mission": self.mission,
            "controller": self.controller,
            "planner": self.planner,
            "estimator": self.estimator,
            "control_rate_hz": self.control_rate_hz,
            "topics": dict(self.topics),
            "notes": list(self.notes),
            "ticks": self.ticks,
            "start_stamp_s": self.start_stamp_s,
            "duration_s": self.duration_s,
            "messages": dict(self.messages),
            "rejected": dict(sorted(self.rejected.items())),
            "receive_time_stamps": self.receive_time_stamps,
            "fixes_by_mode": dict(self.fixes_by_mode),
            "actions": dict(self.actions),
            "stops": dict(sorted(self.stops.items())),
            "estimate_start_xy": list(self.estimate_start_xy) if self.estimate_start_xy is not None else None,
            "estimate_end_xy": list(self.estimate_end_xy) if self.estimate_end_xy is not None else None,
            "moved_east_m": moved[0] if moved is not None else None,
            "moved_north_m": moved[1] if moved is not None else None,
            "moved_m": math.hypot(*moved) if moved is not None else None,
            "phase": self.phase,
            "goal_index": self.goal_index,
            "error": self.error,
        }


# ---------------------------------------------------------------------------- what a path is


def _mcap_profile(path: Path) -> str:
    """The MCAP header's profile ("ros2" for a rosbag2 MCAP, "" for a forestnav record), "" when unreadable."""
    try:
        with path.open("rb") as f:
            head = f.read(len(MCAP_MAGIC) + 9 + 4)
            (n,) = struct.unpack_from("<I", head, len(MCAP_MAGIC) + 9)  # magic, opcode u8, length u64, profile u32+text
            return f.read(min(n, 64)).decode("utf-8", errors="replace")
    except (OSError, struct.error):
        return ""


def sniff(path: str | Path) -> str:
    """ "record" (a forestnav MCAP record, or what its reader will refuse with its own line), "ros1" or "ros2"."""
    p = Path(path)
    if p.is_dir():
        if (p / "metadata.yaml").is_file():
            return "ros2"
        raise RecordError(f"{p}: not a file, and not a ROS 2 bag directory (no metadata.yaml in it)")
    if not p.is_file():
        return "record"  # missing, a pipe, a device: the record reader says which
    try:
        with p.open("rb") as f:
            head = f.read(16)
    except OSError:
        return "record"
    if head.startswith(ROS1_MAGIC):
        return "ros1"
    if head.startswith(SQLITE_MAGIC):
        return "ros2"
    if head.startswith(MCAP_MAGIC):
        return "ros2" if _mcap_profile(p) == "ros2" else "record"
    raise RecordError(
        f"{p}: not an MCAP file nor a ROS bag (it starts with neither the MCAP magic, {ROS1_MAGIC.decode()!r}"
        " nor SQLite's header)"
    )


def _one_line(err: BaseException) -> str:
    return " ".join(f"{type(err).__name__}: {err}".split())


@contextmanager
def open_bag(path: Path, kind: str) -> Iterator[Any]:
    """A rosbags AnyReader of the bag, open; whatever goes wrong inside becomes one RecordError naming it."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    want = {"ros1": ".bag", "ros2": None}[kind]
    if want is not None and path.suffix != want:
        raise RecordError(f"{path}: a ROS 1 bag, but rosbags reads one only when its name ends in .bag; rename it")
    if kind == "ros2" and path.is_file() and path.suffix not in (".mcap", ".db3"):
        raise RecordError(f"{path}: a ROS 2 bag file, but rosbags reads one only when its name ends in .mcap or .db3")
    if kind == "ros2" and path.is_dir() and path.suffix == ".bag":
        raise RecordError(f"{path}: a ROS 2 bag directory named *.bag, which rosbags takes for a ROS 1 bag; rename it")
    store = get_typestore(Stores.ROS1_NOETIC if kind == "ros1" else Stores.ROS2_HUMBLE)  # for bags without definitions
    what = "ROS 1 bag" if kind == "ros1" else "ROS 2 bag"
    try:
        reader = AnyReader([path], default_typestore=store)
        reader.open()
    except ForestnavError:
        raise
    except Exception as err:  # rosbags' reader errors, a damaged index, bad metadata.yaml, sqlite3 errors
        raise RecordError(f"{path}: cannot read the {what} ({_one_line(err)})") from None
    try:
        yield reader
    except ForestnavError:
        raise
    except Exception as err:  # a damaged chunk found while reading
        raise RecordError(f"{path}: cannot read the {what} ({_one_line(err)})") from None
    finally:
        with contextlib.suppress(Exception):  # closing after an error: the first error is what the user needs
            reader.close()


# ---------------------------------------------------------------------------- the entry point


def _load_profile(machine: Path | None) -> Any:
    if machine is None:
        return None
    from forestnav.config.profile import load_profile
    from forestnav.core.inputs import check_input_file

    check_input_file(machine, "--machine")
    return load_profile(machine)


def _load_mission(mission: Path | None) -> Any:
    if mission is None:
        return None
    from forestnav.config.mission import load_mission
    from forestnav.core.inputs import check_input_file

    check_input_file(mission, "--mission")
    return load_mission(mission)


def replay_source(
    path: str | Path,
    *,
    machine: Path | None = None,
    mission: Path | None = None,
    fix_topic: str | None = None,
    imu_topic: str | None = None,
    mag_topic: str | None = None,
    assume_clear: bool = False,
) -> ReplayResult | BagReplayResult:
    """Replay a record or a bag (module docstring); --machine/--mission replace a recorded setup (what-if)."""
    from forestnav.record.replay import load_run, replay, replay_run

    p = Path(path)
    kind = sniff(p)
    profile, plan = _load_profile(machine), _load_mission(mission)
    if kind == "record":
        if profile is None and plan is None:
            return replay(p)  # exactly as before bags
        run = load_run(p)
        if plan is not None:
            run = dataclasses.replace(run, mission=plan)
        return replay_run(run, profile=profile)
    with open_bag(p, kind) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        if C.INPUTS_TOPIC in types:
            run = contract_run(reader, p, profile, plan)
            return replay_run(run, profile=profile)
        if C.SETUP_TOPIC in types or C.DECISION_TOPIC in types:
            raise RecordError(f"{p}: forestnav topics but no {C.INPUTS_TOPIC}: the ticks' inputs were not recorded")
        if profile is None or plan is None:
            flag = "--machine" if profile is None else "--mission"
            raise ConfigError(
                f"{flag}: {p} has no forestnav topics ({C.INPUTS_TOPIC}, {C.SETUP_TOPIC}): a foreign bag replays"
                " only with --machine M.yaml and --mission MI.yaml"
            )
        wanted = {"fix": fix_topic, "imu": imu_topic, "mag": mag_topic}
        return replay_foreign(reader, p, kind, profile, plan, wanted, assume_clear=assume_clear)


# ---------------------------------------------------------------------------- a bag with the contract topics


def contract_run(reader: Any, path: Path, profile: Any, mission: Any) -> RecordedRun:
    """The bag's setup (or the given profile and mission), inputs and decisions, as an MCAP record's."""
    conns = [c for c in reader.connections if c.topic in C.TOPICS]
    for c in conns:
        if c.msgtype != E.STRING:
            raise RecordError(f"{path}: {c.topic} is a {c.msgtype} topic, not {E.STRING}")
    setup: str | None = None
    inputs: list[tuple[float, tuple[Measurement, ...]]] = []
    decisions: list[tuple[float, TickDecision]] = []
    for conn, _t, raw in reader.messages(connections=conns):
        n = len(inputs) if conn.topic == C.INPUTS_TOPIC else len(decisions)
        src = f"{path}: {conn.topic} message {n}"
        try:
            text = reader.deserialize(raw, conn.msgtype).data
        except Exception as err:
            raise RecordError(f"{src}: cannot be read as {E.STRING} ({_one_line(err)})") from None
        if conn.topic == C.INPUTS_TOPIC:
            inputs.append(C.parse_inputs(text, src))
        elif conn.topic == C.DECISION_TOPIC:
            decisions.append(C.parse_decision(text, src))
        elif setup is None:  # latched and published once; a repeat (a node restarted) does not replace it
            setup = text
    if not inputs:
        raise RecordError(f"{path}: no tick was recorded (no {C.INPUTS_TOPIC} messages): nothing to replay")
    start = None
    if setup is not None:
        rec_profile, rec_mission, start = C.parse_setup(setup, f"{path}: {C.SETUP_TOPIC}")
    elif profile is None or mission is None:
        raise ConfigError(
            f"--machine: {path} has no {C.SETUP_TOPIC} message: give --machine M.yaml and --mission MI.yaml"
        )
    else:
        rec_profile, rec_mission = profile, mission
    # a tick's inputs and decision carry the same t_s: lined up by it, a decision a live recording missed
    # (rosbag connects to each topic on its own) leaves its tick uncompared instead of shifting the rest
    by_t = dict(decisions)
    if len(by_t) != len(decisions):
        raise RecordError(f"{path}: {C.DECISION_TOPIC}: two decisions for one tick (two nodes in one bag?)")
    decided: list[TickDecision | None] = [by_t.pop(t_s, None) for t_s, _ in inputs]
    if by_t:
        t_s = min(by_t)
        raise RecordError(f"{path}: a decision at t {t_s} s has no inputs message: the inputs of a tick were lost")
    return RecordedRun(
        path, rec_profile, mission if mission is not None else rec_mission, start, tuple(inputs), tuple(decided)
    )


# ---------------------------------------------------------------------------- a foreign bag


def _pick_topics(
    types: dict[str, str], wanted: dict[str, str | None], path: Path
) -> tuple[dict[str, str | None], list[str]]:
    chosen: dict[str, str | None] = {}
    notes: list[str] = []
    for kind, given in wanted.items():
        want, flag, default = TOPIC_TYPES[kind], FLAGS[kind], DEFAULT_TOPICS[kind]
        of_type = sorted(t for t, ty in types.items() if ty == want)
        if given is not None:
            if given not in types:
                listed = ", ".join(of_type) if of_type else "none"
                raise ConfigError(f"{flag} {given}: no such topic in {path} (its {want} topics: {listed})")
            if types[given] != want:
                raise ConfigError(f"{flag} {given}: a {types[given]} topic in {path}, not {want}")
            chosen[kind] = given
        elif types.get(default) == want:
            chosen[kind] = default
        elif len(of_type) == 1:
            chosen[kind] = of_type[0]
            why = "absent" if default not in types else f"a {types[default]} topic"
            notes.append(f"{flag}: {default} is {why}; using {of_type[0]}, the bag's only {want} topic")
        elif not of_type:
            chosen[kind] = None
            notes.append(f"no {want} topic: the replay has no {kind} input")
        else:
            raise ConfigError(f"{flag}: {path} has {len(of_type)} {want} topics ({', '.join(of_type)}): choose one")
    if chosen["fix"] is None:
        listed = ", ".join(f"{t} ({ty})" for t, ty in sorted(types.items())) or "none"
        raise RecordError(
            f"{path}: no {E.NAVSATFIX} topic and no forestnav topics: nothing to replay (its topics: {listed})"
        )
    return chosen, notes


class _Converter:
    """ROS messages to measurements with the ROS node's own conversions (forestnav.ros.convert), so that a bag
    and the live node read a message the same way; a message that cannot be used gives its reason instead."""

    def __init__(self, mission: Any) -> None:
        from forestnav.config.mission import LOCAL_EXTENT_M
        from forestnav.ros import convert

        self.frame = mission.frame
        self.extent_m = LOCAL_EXTENT_M
        self._convert = {"fix": convert.navsatfix, "imu": convert.imu, "mag": convert.magnetic_field}
        self._rejected = convert.Rejected

    def __call__(self, kind: str, msg: Any) -> Measurement | str:
        """The measurement (stamped 0: the caller sets its time), or `<kind>_<reason>`."""
        m = self._convert[kind](msg, 0.0)
        if isinstance(m, self._rejected):
            return f"{kind}_{m.reason}"
        if isinstance(m, GnssFix):
            x, y = self.frame.to_local(m.lat_deg, m.lon_deg)
            if not math.hypot(x, y) <= self.extent_m:
                return "fix_far_from_datum"
        return m


@dataclass
class _Tally:
    messages: dict[str, int] = field(default_factory=dict)
    rejected: dict[str, int] = field(default_factory=dict)
    fixes: dict[str, int] = field(default_factory=dict)
    actions: dict[str, int] = field(default_factory=dict)
    stops: dict[str, int] = field(default_factory=dict)
    receive_time: int = 0

    def reject(self, reason: str) -> None:
        self.rejected[reason] = self.rejected.get(reason, 0) + 1


def replay_foreign(
    reader: Any,
    path: Path,
    kind: str,
    profile: Any,
    mission: Any,
    wanted: dict[str, str | None],
    *,
    assume_clear: bool = False,
) -> BagReplayResult:
    """Step a navigator assembled from `profile` and `mission` through the bag's sensor messages (module docstring).

    `assume_clear` hands every tick an empty ObstacleBoxes and PersonDetections (a what-if: the bag has no
    detections, and without them the safety gate stops for stale_obstacles, as it would on the machine).
    """
    from forestnav.assembly import assemble
    from forestnav.core.types import ObstacleBoxes, PersonDetections
    from forestnav.safety.supervisor import Action

    types = {c.topic: c.msgtype for c in reader.connections}
    topics, notes = _pick_topics(types, wanted, path)
    if assume_clear:
        notes.append("--assume-clear: every tick got an empty obstacle and person detection (the area taken as clear)")
    else:
        notes.append(
            "no obstacle or person detections come from a foreign bag: once the estimate is valid the"
            " safety gate stops for stale_obstacles, as on the machine (--assume-clear to take the area as clear)"
        )
    kind_of = {t: k for k, t in topics.items() if t is not None}
    conns = [c for c in reader.connections if c.topic in kind_of]
    try:
        nav = assemble(profile, mission, start_xy=None)
    except ValueError as err:
        raise RecordError(f"{path}: cannot assemble the navigator: {err}") from None
    convert = _Converter(mission)
    dt_ns = round(_NS / profile.control_rate_hz)
    tally = _Tally()
    frames: dict[str, str] = {}
    offset_ns: int | None = None  # stamp - receive time of the first stamped message
    origin_ns: int | None = None  # stamp of tick 0
    k = 0  # the tick being filled
    pending: list[Measurement] = []
    first_xy: tuple[float, float] | None = None
    last_xy: tuple[float, float] | None = None
    last_tick: Any = None
    error: str | None = None

    def step(k: int, ms: list[Measurement]) -> bool:
        nonlocal first_xy, last_xy, last_tick, error
        t_s = k * dt_ns * 1e-9
        if assume_clear:
            ms = [*ms, ObstacleBoxes(t_s, ()), PersonDetections(t_s, ())]
        try:
            tick = nav.step(t_s, ms)
        except Exception as err:  # the replay's finding (as record.replay reports it), not a failure of it
            error = f"tick {k} (t {t_s:.3f} s): {type(err).__name__}: {err}"
            return False
        last_tick = tick
        a = tick.action.value
        tally.actions[a] = tally.actions.get(a, 0) + 1
        if tick.action is Action.STOP:
            r = tick.reason.value if tick.reason is not None else "none"
            tally.stops[r] = tally.stops.get(r, 0) + 1
        if tick.state.valid:
            last_xy = (tick.state.pose.x_m, tick.state.pose.y_m)
            first_xy = first_xy or last_xy
        return True

    for conn, bag_ns, raw in reader.messages(connections=conns):
        what = kind_of[conn.topic]
        try:
            msg = reader.deserialize(raw, conn.msgtype)
            stamp_ns = int(msg.header.stamp.sec) * _NS + int(msg.header.stamp.nanosec)
            frame = str(msg.header.frame_id).lstrip("/")
            m = convert(what, msg)
        except Exception:  # bytes that are not the type they claim: counted, not fatal
            tally.reject(f"{what}_undecodable")
            continue
        if isinstance(m, str):
            tally.reject(m)
            continue
        if frames.setdefault(what, frame) != frame:
            tally.reject(f"{what}_other_frame")
            continue
        receive = stamp_ns == 0
        if receive:
            stamp_ns = bag_ns + (offset_ns or 0)
        elif offset_ns is None:
            offset_ns = stamp_ns - bag_ns
        elif abs(stamp_ns - bag_ns - offset_ns) > STAMP_TOLERANCE_S * _NS:
            tally.reject(f"{what}_stamp_off_clock")
            continue
        tally.receive_time += receive
        if origin_ns is None:
            origin_ns = stamp_ns
            pending.append(Engage(0.0, True))  # the runtime's permission: the bag's machine was driving
        m = dataclasses.replace(m, t_s=(stamp_ns - origin_ns) * 1e-9)
        tick_k = max(0, -((origin_ns - stamp_ns) // dt_ns))  # ceil((stamp - origin) / dt): the tick it belongs to
        if tick_k > k:
            if not step(k, pending):
                break
            pending = []
            if not all(step(gap, []) for gap in range(k + 1, tick_k)):  # a gap in the bag: the navigator still ticks
                break
            k = tick_k
        pending.append(m)
        tally.messages[conn.topic] = tally.messages.get(conn.topic, 0) + 1
        if isinstance(m, GnssFix):
            tally.fixes[m.mode.label] = tally.fixes.get(m.mode.label, 0) + 1
    if origin_ns is None:
        rejected = ", ".join(f"{r} {n}" for r, n in sorted(tally.rejected.items())) or "no messages"
        raise RecordError(f"{path}: no usable message on {', '.join(sorted(kind_of))} ({rejected})")
    if error is None:
        step(k, pending)
    ticks = sum(tally.actions.values())
    return BagReplayResult(
        path=path, bag=kind, profile=profile.name, mission=mission.name, controller=profile.controller,
        planner=profile.planner, estimator=profile.estimator, control_rate_hz=profile.control_rate_hz,
        topics=topics, notes=tuple(notes), ticks=ticks, start_stamp_s=origin_ns * 1e-9,
        duration_s=(ticks - 1) * dt_ns * 1e-9 if ticks else 0.0, messages=tally.messages, rejected=tally.rejected,
        receive_time_stamps=tally.receive_time, fixes_by_mode=tally.fixes, actions=tally.actions, stops=tally.stops,
        estimate_start_xy=first_xy, estimate_end_xy=last_xy,
        phase=last_tick.phase.value if last_tick is not None else "",
        goal_index=last_tick.goal_index if last_tick is not None else 0, error=error,
    )  # fmt: skip
