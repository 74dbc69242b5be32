"""bags.contract: the texts a ROS node publishes are the MCAP record's, and the readers give them back exactly."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from forestnav.assembly import assemble
from forestnav.bags import contract as C
from forestnav.config.mission import mission_to_dict
from forestnav.config.profile import profile_to_dict
from forestnav.core.types import FixMode, GnssFix, Imu, MagField
from forestnav.navigator import Tick
from forestnav.record import sink as S
from forestnav.record.reader import open_record
from forestnav.record.replay import TickDecision, load_run
from forestnav.record.writer import RecordError


def test_the_setup_text_is_the_records_setup_metadata_and_reads_back(square_record: Path) -> None:
    with open_record(square_record) as (_reader, metadata):
        meta = metadata[S.SETUP_METADATA]
    run = load_run(square_record)
    text = C.setup_text(run.profile, run.mission, run.start_xy)  # what a node assembling the same would send
    assert json.loads(text) == meta and text == C.setup_text_of(meta)
    profile, mission, start = C.parse_setup(text, "node")
    assert profile_to_dict(profile) == profile_to_dict(run.profile) and profile.controller == "nonlinear"
    assert mission_to_dict(mission) == mission_to_dict(run.mission) and start == (0.0, 0.0)
    assert json.loads(C.setup_text(profile, mission, None))["start_xy"] == "null"


def test_every_inputs_text_is_byte_for_byte_the_records_inputs_message(square_record: Path) -> None:
    with open_record(square_record) as (reader, _meta):
        raw = [m.data.decode() for _s, _c, m in reader.iter_messages(topics=[S.T_INPUTS], log_time_order=False)]
    assert len(raw) == 1279
    kinds: dict[type, int] = {}
    for text in raw:
        t_s, ms = C.parse_inputs(text, "node")
        assert C.inputs_text(t_s, ms) == text
        for m in ms:
            kinds[type(m)] = kinds.get(type(m), 0) + 1
    assert (kinds[GnssFix], kinds[Imu], kinds[MagField]) == (639, 6390, 1278)
    # non-finite values travel as the strings JSON can carry, and come back as the same floats
    odd = GnssFix(0.5, math.nan, 1.0, math.inf, FixMode.NONE, -0.0)
    t_s, (fix,) = C.parse_inputs(C.inputs_text(0.5, [odd]), "node")
    assert t_s == 0.5 and math.isnan(fix.lat_deg) and fix.alt_m == math.inf and fix.mode is FixMode.NONE
    assert isinstance(fix, GnssFix) and math.copysign(1.0, fix.h_sigma_m) == -1.0


def test_a_decision_text_gives_back_the_ticks_decision(square_record: Path) -> None:
    run = load_run(square_record)
    nav = assemble(run.profile, run.mission, start_xy=run.start_xy)
    ticks: list[Tick] = [nav.step(t_s, ms) for t_s, ms in run.inputs[:200]]
    for k, tick in enumerate(ticks):
        t_s, d = C.parse_decision(C.decision_text(tick), "node")
        assert (t_s, d) == (tick.t_s, TickDecision.of(tick)) == (run.inputs[k][0], run.decisions[k])
    assert {d.action for d in run.decisions[:200]} >= {"stop", "go"}
    nan = TickDecision("stop", "estop", math.nan, math.inf, 0, 0, "track", 1)
    text = C.decision_text_of(2.5, nan)
    assert json.loads(text)["v_mps"] is None and C.parse_decision(text, "node")[1].w_radps is None


@pytest.mark.parametrize(
    ("reader", "text", "expected"),
    [
        (C.parse_inputs, "{not json", "the /forestnav/inputs message is not JSON"),
        (C.parse_inputs, "[1, 2]", "is not a JSON object, got list"),
        (C.parse_inputs, '{"inputs": []}', "has no 't_s'"),
        (C.parse_inputs, '{"t_s": 1.0, "inputs": [{"type": "Warp"}]}', "input of type 'Warp'"),
        (C.parse_decision, '{"t_s": 1.0}', "the /forestnav/decision message has no 'action'"),
        (
            C.parse_decision,
            json.dumps(
                {
                    "t_s": 1.0,
                    "action": "go",
                    "reason": None,
                    "v_mps": "fast",
                    "w_radps": 0.0,
                    "left_level": 0,
                    "right_level": 0,
                    "phase": "track",
                    "goal_index": 0,
                }
            ),
            "v_mps is not a number or null",
        ),
        (
            C.parse_decision,
            json.dumps(
                {
                    "t_s": 1.0,
                    "action": "go",
                    "reason": None,
                    "v_mps": 0.0,
                    "w_radps": 0.0,
                    "left_level": 1.5,
                    "right_level": 0,
                    "phase": "track",
                    "goal_index": 0,
                }
            ),
            "left_level is not an integer",
        ),
        (C.parse_setup, '{"profile": "name: m\\n", "mission": 3}', "'mission' is not a text"),
        (C.parse_setup, '{"profile": "name: m\\n", "mission": "name: mi\\n"}', "has no 'start_xy'"),
    ],
)
def test_a_malformed_contract_text_is_one_line_naming_its_source(reader: object, text: str, expected: str) -> None:
    with pytest.raises(RecordError) as err:
        reader(text, "bag.bag: message 7")  # type: ignore[operator]
    line = str(err.value)
    assert line.startswith("bag.bag: message 7") and "\n" not in line and expected in line, line
