"""The JSON-lines detection parser: LiDAR boxes and person detections, never raising on bad input."""

from __future__ import annotations

import json
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from forestnav.core.types import Measurement, ObstacleBox, ObstacleBoxes, PersonDetection, PersonDetections
from forestnav.drivers.detections import MAX_LINE_BYTES, DetectionParser, encode_boxes, encode_people


def test_boxes_lines_parse_to_obstacle_boxes_stamped_with_the_given_time() -> None:
    p = DetectionParser("boxes")
    out = p.feed(b'{"boxes": [[4.5, -1.25, 1.0, 0.5, 0.3], [10, 2, 3, 2, 0]]}\n', 7.5)
    assert out == [ObstacleBoxes(7.5, (ObstacleBox(4.5, -1.25, 1.0, 0.5, 0.3), ObstacleBox(10.0, 2.0, 3.0, 2.0, 0.0)))]
    msg = out[0]
    assert isinstance(msg, ObstacleBoxes)
    assert all(type(v) is float for b in msg.boxes for v in (b.x_m, b.y_m, b.length_m))  # ints become floats
    assert p.accepted == 1 and p.rejected_total == 0


def test_people_lines_parse_to_person_detections_stamped_with_the_given_time() -> None:
    p = DetectionParser("people")
    out = p.feed(b'{"people": [[6.0, 0.5], [-2, 3]]}\r\n{"people": [[1.5, 1.5]]}\n', 3.25)
    assert out == [
        PersonDetections(3.25, (PersonDetection(6.0, 0.5), PersonDetection(-2.0, 3.0))),
        PersonDetections(3.25, (PersonDetection(1.5, 1.5),)),
    ]
    assert p.accepted == 2


def test_an_empty_list_is_a_message() -> None:
    boxes, people = DetectionParser("boxes"), DetectionParser("people")
    assert boxes.feed(b'{"boxes": []}\n', 1.0) == [ObstacleBoxes(1.0, ())]
    assert people.feed(b'{"people": []}\n', 2.0) == [PersonDetections(2.0, ())]
    assert boxes.accepted == people.accepted == 1
    assert boxes.feed(b"\n   \n", 3.0) == [] and boxes.rejected_total == 0  # blank lines are neither


def test_no_time_stamps_zero_and_an_unknown_kind_is_refused() -> None:
    assert DetectionParser("people").feed(b'{"people": []}\n') == [PersonDetections(0.0, ())]
    with pytest.raises(ValueError, match="kind must be one of boxes, people"):
        DetectionParser("cones")


BAD_LINES = [
    (b"not json", "json"),
    (b'{"people": [[1, 2]', "json"),  # truncated
    (b"\xff\xfe{}", "json"),  # not UTF-8
    (b"[" * 50_000, "json"),  # nested past the interpreter's recursion limit
    (b'["people", [[1, 2]]]', "shape"),
    (b'{"boxes": [[1, 2, 1, 1, 0]]}', "shape"),  # the other kind
    (b'{"people": {"x": 1}}', "shape"),
    (b'{"people": [[1, 2, 3]]}', "numbers"),
    (b'{"people": [[1, "2"]]}', "numbers"),
    (b'{"people": [[true, 2]]}', "numbers"),
    (b'{"people": [[1, null]]}', "numbers"),
    (b'{"people": [[NaN, 2]]}', "numbers"),
    (b'{"people": [[Infinity, 2]]}', "numbers"),
    (b'{"people": [[1e400, 2]]}', "numbers"),  # inf after parsing
    (b'{"people": [[1' + b"0" * 400 + b", 2]]}", "numbers"),  # an integer too large for a float
    (b'{"people": [[1, 2], 5]}', "numbers"),  # one bad row rejects the message
]


@pytest.mark.parametrize(("line", "reason"), BAD_LINES)
def test_bad_people_lines_are_rejected_by_reason(line: bytes, reason: str) -> None:
    p = DetectionParser("people")
    assert p.feed(line + b"\n", 1.0) == []
    assert dict(p.rejected) == {reason: 1} and p.accepted == 0
    assert p.feed(b'{"people": [[1, 2]]}\n', 2.0) == [PersonDetections(2.0, (PersonDetection(1.0, 2.0),))]


@pytest.mark.parametrize(
    ("row", "reason"),
    [
        ("[1, 2, 0, 1, 0]", "box_size"),
        ("[1, 2, 1, -0.5, 0]", "box_size"),
        ("[1, 2, 1, 1]", "numbers"),
        ("[1, 2, 1, 1, -Infinity]", "numbers"),
    ],
)
def test_bad_boxes_are_rejected_by_reason(row: str, reason: str) -> None:
    p = DetectionParser("boxes")
    assert p.feed(f'{{"boxes": [[0, 0, 1, 1, 0], {row}]}}\n'.encode(), 1.0) == []
    assert dict(p.rejected) == {reason: 1} and p.accepted == 0


def test_an_over_long_line_is_rejected_once_and_the_next_line_parses() -> None:
    long_line = b'{"people": [[1, 2]' + b" " * MAX_LINE_BYTES + b"]}\n"
    good = b'{"people": [[3, 4]]}\n'
    whole = DetectionParser("people")
    assert whole.feed(long_line + good, 1.0) == [PersonDetections(1.0, (PersonDetection(3.0, 4.0),))]
    assert dict(whole.rejected) == {"too_long": 1}
    chunked = DetectionParser("people")
    out: list[Measurement] = []
    for i in range(0, len(long_line + good), 4096):
        out += chunked.feed((long_line + good)[i : i + 4096], 1.0)
    assert out == [PersonDetections(1.0, (PersonDetection(3.0, 4.0),))]
    assert dict(chunked.rejected) == {"too_long": 1}  # counted once, not once per buffer-full
    at_limit = b'{"people": []}'.ljust(MAX_LINE_BYTES) + b"\n"
    assert len(DetectionParser("people").feed(at_limit, 1.0)) == 1  # exactly the limit is allowed


def test_reset_stream_drops_a_partial_line() -> None:
    p = DetectionParser("people")
    assert p.feed(b'{"people": [[1,', 1.0) == []
    p.reset_stream()
    assert p.feed(b'{"people": [[5, 6]]}\n', 2.0) == [PersonDetections(2.0, (PersonDetection(5.0, 6.0),))]
    assert p.rejected_total == 0


finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)
sizes = st.floats(min_value=1e-3, max_value=100.0, allow_nan=False, allow_infinity=False)
boxes_msgs = st.lists(st.tuples(finite, finite, sizes, sizes, finite), max_size=6).map(
    lambda rows: ObstacleBoxes(0.0, tuple(ObstacleBox(*r) for r in rows)))
people_msgs = st.lists(st.tuples(finite, finite), max_size=6).map(
    lambda rows: PersonDetections(0.0, tuple(PersonDetection(*r) for r in rows)))
junk_lines = st.sampled_from([b"garbage\n", b'{"people": 1}\n', b"\n", b'{"boxes": [[1, 2, 0, 1, 0]]}\n',
                              b'{"people": [[NaN, 1]]}\n', b'{"boxes": [[1, 2, 3, 4, 5]]}\n'])


def feed_in_chunks(parser: DetectionParser, data: bytes, cuts: list[int]) -> list[Measurement]:
    out: list[Measurement] = []
    prev = 0
    for cut in [*sorted(set(cuts)), len(data)]:
        out += parser.feed(data[prev:cut], 0.0)
        prev = cut
    return out


@given(st.lists(st.one_of(boxes_msgs.map(encode_boxes), people_msgs.map(encode_people), junk_lines), max_size=12),
       st.lists(st.integers(min_value=0, max_value=4000), max_size=20), st.sampled_from(["boxes", "people"]))
def test_split_feeds_give_the_same_result_as_one_feed(lines: list[bytes], cuts: list[int], kind: str) -> None:
    data = b"".join(lines)
    whole = DetectionParser(kind)
    expected = whole.feed(data, 0.0)
    split = DetectionParser(kind)
    assert feed_in_chunks(split, data, [c for c in cuts if c <= len(data)]) == expected
    assert split.accepted == whole.accepted == len(expected)
    assert split.rejected == whole.rejected


LONG_STREAM = (b'{"people": [[1, 1]]}\n' + b'{"people": [[9, 9]' + b" " * (MAX_LINE_BYTES + 10) + b"]}\n"
               + b'{"people": [[2, 2]]}\n')


@given(st.lists(st.integers(min_value=0, max_value=len(LONG_STREAM)), max_size=8))
def test_an_over_long_line_gets_the_same_verdict_wherever_the_reads_split_it(cuts: list[int]) -> None:
    p = DetectionParser("people")
    out = feed_in_chunks(p, LONG_STREAM, cuts)
    assert out == [PersonDetections(0.0, (PersonDetection(1.0, 1.0),)),
                   PersonDetections(0.0, (PersonDetection(2.0, 2.0),))]
    assert dict(p.rejected) == {"too_long": 1}


@given(boxes_msgs, st.floats(min_value=0.0, max_value=1e5, allow_nan=False))
def test_encode_boxes_round_trips(msg: ObstacleBoxes, t_s: float) -> None:
    line = encode_boxes(msg)
    assert line.endswith(b"\n") and line.count(b"\n") == 1
    assert DetectionParser("boxes").feed(line, t_s) == [ObstacleBoxes(t_s, msg.boxes)]


@given(people_msgs, st.floats(min_value=0.0, max_value=1e5, allow_nan=False))
def test_encode_people_round_trips(msg: PersonDetections, t_s: float) -> None:
    line = encode_people(msg)
    assert json.loads(line) == {"people": [[p.x_m, p.y_m] for p in msg.people]}
    assert DetectionParser("people").feed(line, t_s) == [PersonDetections(t_s, msg.people)]


@given(st.binary(max_size=300))
def test_arbitrary_bytes_never_raise(data: bytes) -> None:
    for kind in ("boxes", "people"):
        p = DetectionParser(kind)
        out = p.feed(data + b"\n", 0.0)
        assert p.accepted == len(out)
        for m in out:
            rows = m.boxes if isinstance(m, ObstacleBoxes) else m.people  # type: ignore[union-attr]
            assert all(math.isfinite(v) for r in rows for v in (r.x_m, r.y_m))
