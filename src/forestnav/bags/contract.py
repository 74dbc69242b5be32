"""The forestnav topics a ROS node publishes so that a bag of it replays exactly (`forestnav replay BAG`).

Three `std_msgs/String` topics, each message one JSON text, the same texts an MCAP record holds:

- `SETUP_TOPIC` (`/forestnav/setup`, once, latched): `setup_text(profile, mission, start_xy)`, the JSON of
  the `forestnav.setup` metadata mapping (`format`, `profile` and `mission` as YAML documents, `start_xy`
  as JSON), built by the record writer's own `setup_metadata`;
- `INPUTS_TOPIC` (`/forestnav/inputs`, once a tick, before the tick's decision): `inputs_text(t_s, ms)`,
  every measurement handed to `Navigator.step(t_s, ms)` in order, exactly as one MCAP `/navigator/inputs`
  message (`record.inputs.encode` + `record.inputs_format.format_inputs`: floats read back bit for bit);
- `DECISION_TOPIC` (`/forestnav/decision`, once a tick): `decision_text(tick)`, `{"t_s": ...}` plus the
  `record.replay.TickDecision` fields (action, reason, v_mps, w_radps, left_level, right_level, phase,
  goal_index; a non-finite command as null), which a replay compares its own decisions with.

The `parse_*` readers raise `RecordError` with one line naming the source. Nothing here imports ROS or
rosbags: a node (rospy or rclpy) imports this module and publishes `String(data=text)`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

from forestnav.record.inputs import encode
from forestnav.record.inputs_format import format_inputs
from forestnav.record.writer import RecordError

if TYPE_CHECKING:
    from forestnav.config.mission import MissionPlan
    from forestnav.config.profile import MachineProfile
    from forestnav.core.types import Measurement
    from forestnav.navigator import Tick
    from forestnav.record.replay import TickDecision

SETUP_TOPIC = "/forestnav/setup"
INPUTS_TOPIC = "/forestnav/inputs"
DECISION_TOPIC = "/forestnav/decision"
MSG_TYPE = "std_msgs/String"  # each topic's type, as ROS 1 names it (ROS 2 and rosbags: std_msgs/msg/String)
TOPICS = (SETUP_TOPIC, INPUTS_TOPIC, DECISION_TOPIC)


def setup_text_of(meta: Mapping[str, str]) -> str:
    """A `forestnav.setup` mapping (an MCAP record's metadata) as the text of a SETUP_TOPIC message."""
    return json.dumps(dict(meta), sort_keys=True)


def setup_text(profile: MachineProfile, mission: MissionPlan, start_xy: tuple[float, float] | None) -> str:
    """What the navigator was assembled from (`assemble(profile, mission, start_xy=start_xy)`), as JSON text."""
    from forestnav.record.writer import setup_metadata

    return setup_text_of(setup_metadata(profile, mission, start_xy))


def inputs_text(t_s: float, measurements: Sequence[Measurement]) -> str:
    """One tick's inputs, as one MCAP `/navigator/inputs` message's JSON."""
    return format_inputs(t_s, [encode(m) for m in measurements])


def _finite_or_none(v: float | None) -> float | None:
    return v if v is not None and math.isfinite(v) else None


def decision_text_of(t_s: float, d: TickDecision) -> str:
    """A tick's decision (as the record holds it) as the text of a DECISION_TOPIC message."""
    return json.dumps(
        {
            "t_s": float(t_s), "action": d.action, "reason": d.reason, "v_mps": _finite_or_none(d.v_mps),
            "w_radps": _finite_or_none(d.w_radps), "left_level": d.left_level, "right_level": d.right_level,
            "phase": d.phase, "goal_index": d.goal_index,
        },
        allow_nan=False,
    )  # fmt: skip


def decision_text(tick: Tick) -> str:
    """What `Navigator.step` decided, as JSON text: `t_s` and the TickDecision fields."""
    from forestnav.record.replay import TickDecision

    return decision_text_of(tick.t_s, TickDecision.of(tick))


def _object(text: str, source: str, what: str) -> dict[str, Any]:
    try:
        obj = json.loads(text)
    except (ValueError, RecursionError) as err:
        raise RecordError(f"{source}: the {what} message is not JSON ({err})") from None
    if not isinstance(obj, dict):
        raise RecordError(f"{source}: the {what} message is not a JSON object, got {type(obj).__name__}")
    return obj


def parse_setup(text: str, source: str) -> tuple[MachineProfile, MissionPlan, tuple[float, float] | None]:
    """A SETUP_TOPIC text back as the profile, the mission and the first line's start (None: at the estimate)."""
    from forestnav.record.replay import setup_of

    meta = _object(text, source, SETUP_TOPIC)
    bad = [k for k, v in meta.items() if not isinstance(v, str)]
    if bad:
        raise RecordError(f"{source}: the {SETUP_TOPIC} message's {bad[0]!r} is not a text")
    return setup_of(source, meta)


def parse_inputs(text: str, source: str) -> tuple[float, tuple[Measurement, ...]]:
    """An INPUTS_TOPIC text back as its tick's time and measurements, in the order the navigator got them."""
    from forestnav.record.replay import tick_inputs

    msg = _object(text, source, INPUTS_TOPIC)
    try:
        return tick_inputs(msg)
    except KeyError as err:
        raise RecordError(f"{source}: the {INPUTS_TOPIC} message has no {err.args[0]!r}") from None
    except (TypeError, ValueError) as err:
        raise RecordError(f"{source}: cannot rebuild the {INPUTS_TOPIC} message's inputs ({err})") from None


def _num(d: Mapping[str, Any], key: str) -> float | None:
    v = d[key]
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ValueError(f"{key} is not a number or null: {v!r}")
    return float(v)


def _int(d: Mapping[str, Any], key: str) -> int:
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, int):
        raise ValueError(f"{key} is not an integer: {v!r}")
    return v


def _text(d: Mapping[str, Any], key: str, *, optional: bool = False) -> Any:
    v = d[key]
    if not (isinstance(v, str) or (optional and v is None)):
        raise ValueError(f"{key} is not a text{' or null' if optional else ''}: {v!r}")
    return v


def parse_decision(text: str, source: str) -> tuple[float, TickDecision]:
    """A DECISION_TOPIC text back as its tick's time and decision."""
    from forestnav.record.replay import TickDecision

    d = _object(text, source, DECISION_TOPIC)
    try:
        t_s = _num(d, "t_s")
        if t_s is None:
            raise ValueError("t_s is null")
        decision = TickDecision(
            _text(d, "action"), _text(d, "reason", optional=True), _num(d, "v_mps"), _num(d, "w_radps"),
            _int(d, "left_level"), _int(d, "right_level"), _text(d, "phase"), _int(d, "goal_index"),
        )  # fmt: skip
    except KeyError as err:
        raise RecordError(f"{source}: the {DECISION_TOPIC} message has no {err.args[0]!r}") from None
    except ValueError as err:
        raise RecordError(f"{source}: malformed {DECISION_TOPIC} message ({err})") from None
    return t_s, decision
