"""Box tracking: M-of-N confirmation keeps one-scan ghosts out, confirmed tracks coast through misses, tracking
runs in the world frame while the machine drives, and the tracker is deterministic."""

from __future__ import annotations

import math

import numpy as np
import pytest

from forestnav.core.types import Pose2D
from forestnav.perception.tracking import BoxTracker, TrackerConfig

DT = 0.1


def box(x: float, y: float, length: float = 0.6, width: float = 0.3, yaw: float = 0.0) -> list[float]:
    return [x, y, length, width, yaw]


def step(tr: BoxTracker, i: int, boxes: list[list[float]], pose: Pose2D | None = None) -> np.ndarray:
    arr = np.array(boxes, dtype=float).reshape(-1, 5)
    out, hts = tr.update(i * DT, arr, np.full(len(arr), 1.5), pose)
    assert hts.shape == (len(out),)
    return out


def in_sensor(pose: Pose2D, x: float, y: float) -> list[float]:
    c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
    dx, dy = x - pose.x_m, y - pose.y_m
    return [c * dx + s * dy, -s * dx + c * dy]


def test_a_one_scan_ghost_is_never_reported_and_is_counted() -> None:
    tr = BoxTracker()
    assert len(step(tr, 0, [box(5.0, 1.0), box(2.0, -1.0)])) == 0
    for i in range(1, 6):
        out = step(tr, i, [box(5.0, 1.0)])
        assert len(out) == 1 and out[0, 0] == pytest.approx(5.0)
    assert tr.ghosts_dropped == 1
    assert len(tr.tracks) == 1


def test_a_detection_flagged_instant_is_reported_on_its_first_scan() -> None:
    tr = BoxTracker()
    arr = np.array([box(9.0, 2.0), box(3.0, -1.0)])
    out, _ = tr.update(0.0, arr, np.array([2.9, 0.8]), None, instant=np.array([True, False]))
    assert out.shape == (1, 5) and out[0, :2] == pytest.approx((9.0, 2.0))
    with pytest.raises(ValueError, match="instant flags"):
        tr.update(0.1, arr, np.ones(2), None, instant=np.array([True]))


def test_two_of_three_confirms_across_a_missed_scan() -> None:
    tr = BoxTracker(TrackerConfig(confirm_hits=2, confirm_window=3))
    assert len(step(tr, 0, [box(4.0, 0.0)])) == 0
    assert len(step(tr, 1, [])) == 0
    out = step(tr, 2, [box(4.1, 0.0)])
    assert len(out) == 1
    tr3 = BoxTracker(TrackerConfig(confirm_hits=3, confirm_window=3))
    for i in range(2):
        assert len(step(tr3, i, [box(4.0, 0.0)])) == 0
    assert len(step(tr3, 2, [box(4.0, 0.0)])) == 1


def test_a_confirmed_box_coasts_two_missed_scans_then_goes_without_a_pose() -> None:
    tr = BoxTracker(TrackerConfig(max_coast_scans=2))
    for i in range(3):
        step(tr, i, [box(6.0, -2.0)])
    assert len(step(tr, 3, [])) == 1
    assert len(step(tr, 4, [])) == 1
    assert len(step(tr, 5, [])) == 0
    assert tr.confirmed_lost == 1 and not tr.tracks


def test_while_driving_a_static_obstacle_stays_put_in_the_world_and_coasts_to_the_right_place() -> None:
    tr = BoxTracker()
    tree = (12.0, 3.0)
    out = np.zeros((0, 5))
    for i in range(12):
        pose = Pose2D(0.1 * i, 0.02 * i, 0.05 + 0.01 * i)  # 1 m/s forward, turning slowly
        seen = i not in (7, 8)  # missed twice: coasted
        det = box(*in_sensor(pose, *tree), 0.6, 0.3, 0.3 - pose.yaw_rad)  # the box's own yaw is 0.3 in the world
        out = step(tr, i, [det] if seen else [], pose)
        if i >= 1:
            assert len(out) == 1
            assert out[0, :2] == pytest.approx(in_sensor(pose, *tree), abs=0.05)
    assert len(tr.tracks) == 1 and tr.tracks[0].x_m == pytest.approx(12.0, abs=0.05)
    assert out[0, 4] == pytest.approx(0.3 - (0.05 + 0.11), abs=1e-6)  # its yaw turns against the sensor's


def test_an_obstacle_seen_again_after_a_while_out_of_sight_is_reported_at_once() -> None:
    tr = BoxTracker(TrackerConfig(max_coast_scans=2, forget_scans=30))
    pose = Pose2D(0.0, 0.0, 0.0)
    for i in range(3):
        step(tr, i, [box(8.0, 4.0)], pose)
    for i in range(3, 13):
        out = step(tr, i, [], pose)
    assert len(out) == 0  # hidden behind a trunk: not reported
    out = step(tr, 13, [box(8.3, 4.0)], pose)
    assert len(out) == 1 and out[0, 0] == pytest.approx(8.0 + 0.7 * 0.3, abs=1e-6)
    for i in range(14, 14 + 40):
        step(tr, i, [], pose)
    assert not tr.tracks and tr.confirmed_lost == 1


def test_a_walking_person_is_followed() -> None:
    tr = BoxTracker()
    pose = Pose2D(0.0, 0.0, 0.0)
    for i in range(30):
        truth = (3.0 + 1.2 * i * DT, 5.0 - 0.5 * i * DT)
        out = step(tr, i, [box(*truth, 0.5, 0.4)], pose)
        if i >= 10:
            assert len(out) == 1
            assert out[0, :2] == pytest.approx(truth, abs=0.05)
    assert math.hypot(tr.tracks[0].vx_mps, tr.tracks[0].vy_mps) == pytest.approx(1.3, abs=0.05)


def test_a_box_reported_turned_by_a_quarter_turn_with_its_sides_swapped_is_the_same_box() -> None:
    tr = BoxTracker()
    pose = Pose2D(0.0, 0.0, 0.0)
    for i in range(8):
        det = box(5.0, 0.0, 1.0, 0.8, 0.2) if i % 2 == 0 else box(5.0, 0.0, 0.8, 1.0, 0.2 + math.pi / 2)
        out = step(tr, i, [det], pose)
    assert out[0, 2:4] == pytest.approx((1.0, 0.8), abs=1e-6)
    assert out[0, 4] == pytest.approx(0.2, abs=1e-6)


def test_a_pose_appearing_or_a_gap_in_time_drops_every_track() -> None:
    tr = BoxTracker()
    for i in range(3):
        step(tr, i, [box(5.0, 0.0)])
    assert len(step(tr, 3, [box(5.0, 0.0)], Pose2D(1.0, 1.0, 0.0))) == 0  # new frame: start again
    assert tr.resets == 1
    for i in range(4, 6):
        step(tr, i, [box(5.0, 0.0)], Pose2D(1.0, 1.0, 0.0))
    assert len(step(tr, 30, [box(5.0, 0.0)], Pose2D(1.0, 1.0, 0.0))) == 0  # 2.4 s later
    assert tr.resets == 2


def test_the_tracker_is_deterministic() -> None:
    rng = np.random.default_rng(4)
    runs = []
    for _ in range(2):
        tr = BoxTracker()
        outs = []
        for i in range(20):
            dets = rng.uniform(-10, 10, (int(rng.integers(0, 6)), 5)) if i % 2 else np.zeros((0, 5))
            dets = np.vstack([dets, [[4.0, 1.0, 0.5, 0.3, 0.0], [4.3, 1.0, 0.5, 0.3, 0.0]]])
            outs.append(tr.update(i * DT, dets, np.ones(len(dets)), Pose2D(0.1 * i, 0.0, 0.0))[0])
        runs.append(outs)
        rng = np.random.default_rng(4)
    for a, b in zip(*runs, strict=True):
        assert np.array_equal(a, b)


def test_association_on_plain_floats_and_in_numpy_gives_the_same_tracks(monkeypatch: pytest.MonkeyPatch) -> None:
    import forestnav.perception.tracking as tracking

    def run(small: int) -> tuple[list[np.ndarray], int, int]:
        monkeypatch.setattr(tracking, "SMALL_ASSOCIATION", small)
        rng = np.random.default_rng(8)  # a crowd: up to 40 boxes a scan, many near each other
        tr = BoxTracker()
        outs = []
        for i in range(30):
            centres = rng.uniform(-8, 8, (int(rng.integers(0, 40)), 2))
            dets = np.column_stack([centres, rng.uniform(0.2, 2.0, (len(centres), 2)),
                                    rng.uniform(-1.5, 1.5, len(centres))])
            outs.append(tr.update(i * DT, dets, np.ones(len(dets)), Pose2D(0.05 * i, 0.0, 0.01 * i))[0])
        return outs, tr.ghosts_dropped, tr.confirmed_lost

    small, big = run(10**9), run(0)
    assert small[1:] == big[1:] and small[1] > 0
    assert sum(len(o) for o in small[0]) > 100
    for a, b in zip(small[0], big[0], strict=True):
        assert np.array_equal(a, b)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"confirm_hits": 4, "confirm_window": 3}, "confirm_hits"),
    ({"max_coast_scans": 5, "forget_scans": 3}, "forget_scans"),
    ({"gate_min_m": 0.0}, "gate_min_m"),
    ({"position_gain": 1.5}, "position_gain"),
    ({"max_gap_s": math.nan}, "max_gap_s"),
])
def test_bad_tracker_settings_are_value_errors(kwargs: dict[str, float], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        TrackerConfig(**kwargs)  # type: ignore[arg-type]


def test_boxes_and_heights_of_different_lengths_are_a_value_error() -> None:
    with pytest.raises(ValueError, match="2 boxes but 1 heights"):
        BoxTracker().update(0.0, np.zeros((2, 5)), np.zeros(1), None)
