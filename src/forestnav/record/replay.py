"""Replaying a record: the navigator rebuilt from the recorded setup and stepped on the recorded inputs.

`replay(path)` reads the `forestnav.setup` metadata (the machine profile as the navigator was
assembled from it, the mission, the first line's start) and the `/navigator/inputs` channel,
builds the navigator with `forestnav.assembly.assemble` (the one wiring every run uses), steps it
with each tick's inputs in the order the run handed them over, and compares each tick's decision
with the recorded one: action, reason, command (v, w, bit for bit), levels, phase and goal index.

`Navigator.step` holds no thread and reads no clock, so the same code, profile and inputs give
the same decisions exactly; the first tick that differs is where a change of code or of profile
first changed what the machine would have done. `load_run` and `replay_run` let a caller replay
with another profile (what-if studies, tests).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from forestnav.config.mission import MissionPlan, parse_mission
from forestnav.config.profile import MachineProfile, parse_profile
from forestnav.core.errors import ForestnavError
from forestnav.core.types import Measurement
from forestnav.navigator import Tick
from forestnav.record import sink as S
from forestnav.record.inputs import decode
from forestnav.record.reader import open_record
from forestnav.record.writer import RecordError

DECISION_FIELDS = ("action", "reason", "v_mps", "w_radps", "left_level", "right_level", "phase", "goal_index")
_TOPICS = (S.T_INPUTS, S.T_STATE, S.T_COMMAND, S.T_SAFETY)


@dataclass(frozen=True, slots=True)
class TickDecision:
    """What a tick decided, as the record holds it (enums by value; a non-finite command as None)."""

    action: str
    reason: str | None
    v_mps: float | None
    w_radps: float | None
    left_level: int
    right_level: int
    phase: str
    goal_index: int

    @classmethod
    def of(cls, tick: Tick) -> TickDecision:
        return cls(
            tick.action.value, tick.reason.value if tick.reason is not None else None, tick.cmd.v_mps,
            tick.cmd.w_radps, tick.levels.left, tick.levels.right, tick.phase.value, tick.goal_index,
        )  # fmt: skip


@dataclass(frozen=True)
class RecordedRun:
    """A record's setup and ticks: what a replay needs."""

    path: Path
    profile: MachineProfile
    mission: MissionPlan
    start_xy: tuple[float, float] | None  # None: the first line starts at the estimate
    inputs: tuple[tuple[float, tuple[Measurement, ...]], ...]  # per tick: its time and its inputs, in order
    # per tick; one fewer than inputs when the run died inside a tick; None where a bag lost the tick's decision
    decisions: tuple[TickDecision | None, ...]


@dataclass(frozen=True)
class Difference:
    """The first tick whose replayed decision is not the recorded one."""

    tick: int  # index of the tick in the record, from 0
    t_s: float
    fields: Mapping[str, tuple[Any, Any]]  # field name -> (recorded, replayed), only the fields that differ

    def to_json(self) -> dict[str, Any]:
        return {
            "tick": self.tick,
            "t_s": self.t_s,
            "fields": {k: {"recorded": _jsonable(a), "replayed": _jsonable(b)} for k, (a, b) in self.fields.items()},
        }


@dataclass(frozen=True)
class ReplayResult:
    path: Path
    profile: str  # the recorded profile's name
    mission: str
    controller: str  # the plugins of the profile replayed
    planner: str
    estimator: str
    ticks: int  # ticks recorded (inputs messages)
    compared: int  # ticks replayed whose recorded decision was compared
    differing: int  # of those, how many differ in any decision field
    first_difference: Difference | None
    error: str | None = None  # the navigator raised while replaying a tick: the replay stopped there
    differing_fields: dict[str, int] = field(default_factory=dict)  # field name -> ticks where it differs

    def to_json(self) -> dict[str, Any]:
        return {
            "record": str(self.path),
            "profile": self.profile,
            "mission": self.mission,
            "controller": self.controller,
            "planner": self.planner,
            "estimator": self.estimator,
            "ticks": self.ticks,
            "compared": self.compared,
            "differing": self.differing,
            "differing_fields": dict(self.differing_fields),
            "first_difference": self.first_difference.to_json() if self.first_difference is not None else None,
            "error": self.error,
        }


def _jsonable(v: Any) -> Any:
    return repr(v) if isinstance(v, float) and not math.isfinite(v) else v


def _older(p: Path, what: str) -> RecordError:
    return RecordError(
        f"{p}: {what}: it was written by an older forestnav, which did not record the navigator's setup and"
        " inputs, and cannot be replayed"
    )


def setup_of(
    p: str | Path, meta: Mapping[str, str]
) -> tuple[MachineProfile, MissionPlan, tuple[float, float] | None]:
    """The profile, mission and start a `forestnav.setup` mapping holds (an MCAP record's or a bag's); RecordError."""
    for key in ("profile", "mission", "start_xy"):
        if key not in meta:
            raise RecordError(f"{p}: the {S.SETUP_METADATA} metadata has no {key!r}")
    try:
        profile = parse_profile(meta["profile"], f"{p} (recorded profile)")
        mission = parse_mission(meta["mission"], f"{p} (recorded mission)")
    except ForestnavError as err:  # a profile this forestnav no longer reads: a plugin gone, a key renamed
        raise RecordError(f"cannot replay: {err}") from None
    try:
        start = json.loads(meta["start_xy"])
        if start is not None:
            x, y = (float(v) for v in start)
            start = (x, y)
    except (ValueError, TypeError) as err:
        raise RecordError(f"{p}: the recorded start_xy is not [x, y] or null ({err})") from None
    return profile, mission, start


def tick_inputs(msg: Any) -> tuple[float, tuple[Measurement, ...]]:
    """One parsed `/navigator/inputs` message as its tick's time and measurements; KeyError, TypeError, ValueError."""
    return float(msg["t_s"]), tuple(decode(m) for m in msg["inputs"])


def recorded_decision(
    k: int, state: Mapping[str, Any], command: Mapping[str, Any], safety: Mapping[str, Any]
) -> TickDecision:
    """Tick k's decision from its recorded state, command and safety messages; RecordError when malformed."""

    def num(v: Any) -> float | None:
        return None if v is None else float(v)

    try:
        return TickDecision(
            safety["action"], safety["reason"], num(command["v_mps"]), num(command["w_radps"]),
            int(command["left_level"]), int(command["right_level"]), state["phase"], int(state["goal_index"]),
        )  # fmt: skip
    except (KeyError, TypeError, ValueError) as err:
        raise RecordError(f"tick {k}: malformed recorded decision ({type(err).__name__}: {err})") from None


def load_run(path: str | Path) -> RecordedRun:
    """The record's setup and its ticks' inputs and decisions; RecordError when it cannot be replayed."""
    p = Path(path)
    raw: dict[str, list[dict[str, Any]]] = {t: [] for t in _TOPICS}
    with open_record(p) as (reader, metadata):
        setup = metadata.get(S.SETUP_METADATA)
        if setup is None:
            raise _older(p, f"no {S.SETUP_METADATA} metadata")
        for _schema, channel, message in reader.iter_messages(topics=list(_TOPICS), log_time_order=False):
            raw[channel.topic].append(json.loads(message.data))  # file order: the order they were written
    profile, mission, start = setup_of(p, setup)
    if not raw[S.T_INPUTS]:
        raise RecordError(f"{p}: no tick was recorded (no {S.T_INPUTS} messages): nothing to replay")
    inputs = []
    for k, msg in enumerate(raw[S.T_INPUTS]):
        try:
            t_s, ms = tick_inputs(msg)
        except (KeyError, TypeError, ValueError) as err:
            raise RecordError(f"{p}: tick {k}: cannot rebuild its inputs ({err})") from None
        inputs.append((t_s, ms))
    n = min(len(raw[S.T_STATE]), len(raw[S.T_COMMAND]), len(raw[S.T_SAFETY]), len(inputs))
    decisions = []
    for k in range(n):
        state = raw[S.T_STATE][k]
        if state.get("t_s") != inputs[k][0]:
            raise RecordError(f"{p}: tick {k}: decision at t {state.get('t_s')} s but inputs at t {inputs[k][0]} s")
        decisions.append(recorded_decision(k, state, raw[S.T_COMMAND][k], raw[S.T_SAFETY][k]))
    return RecordedRun(p, profile, mission, start, tuple(inputs), tuple(decisions))


def _same(a: Any, b: Any) -> bool:
    if isinstance(b, float):
        if a is None:
            return not math.isfinite(b)  # the record writes a non-finite number as null
        return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)  # bit for bit: 0.0 is not -0.0
    return bool(a == b)


def replay_run(run: RecordedRun, *, profile: MachineProfile | None = None) -> ReplayResult:
    """Step a navigator assembled from the run's setup (or from `profile` instead) through its inputs."""
    from forestnav.assembly import assemble

    prof = profile if profile is not None else run.profile
    try:
        nav = assemble(prof, run.mission, start_xy=run.start_xy)
    except ValueError as err:
        raise RecordError(f"{run.path}: cannot assemble the recorded navigator: {err}") from None
    first: Difference | None = None
    differing = compared = 0
    by_field: dict[str, int] = {}
    error: str | None = None
    recorded = run.decisions
    for k, (t_s, ms) in enumerate(run.inputs):
        try:
            tick = nav.step(t_s, ms)
        except Exception as err:  # the replay's finding (the run may have died here too), not a failure of it
            error = f"tick {k} (t {t_s:.3f} s): {type(err).__name__}: {err}"
            break
        want = recorded[k] if k < len(recorded) else None
        if want is None:
            continue
        compared += 1
        got = TickDecision.of(tick)
        diff = {
            name: (getattr(want, name), getattr(got, name))
            for name in DECISION_FIELDS
            if not _same(getattr(want, name), getattr(got, name))
        }
        if not diff:
            continue
        differing += 1
        for name in diff:
            by_field[name] = by_field.get(name, 0) + 1
        if first is None:
            first = Difference(k, t_s, diff)
    return ReplayResult(
        path=run.path,
        profile=run.profile.name,
        mission=run.mission.name,
        controller=prof.controller,
        planner=prof.planner,
        estimator=prof.estimator,
        ticks=len(run.inputs),
        compared=compared,
        differing=differing,
        first_difference=first,
        error=error,
        differing_fields=by_field,
    )


def replay(path: str | Path) -> ReplayResult:
    """Replay a record with its own setup; RecordError when it is not a replayable forestnav record."""
    return replay_run(load_run(path))
