"""The coverage map's colours per cell, and the pose trail the report sweeps the tool along."""

from __future__ import annotations

import math

import numpy as np
import pytest

from forestnav.config.mission import WorkArea
from forestnav.coverage.measure import area_rings, measure_coverage
from forestnav.report.coverage_map import COLORS, coverage_image
from forestnav.report.digest import TRAIL_STEP_M, PoseTrail


def test_each_cell_gets_the_colour_of_its_class() -> None:
    # there along y = 0 and back along y = 1 over a 20 m x 2.2 m area with a hole, and a stretch outside it
    x = np.arange(0.0, 24.0 + 1e-9, 0.05)
    xs, ys = np.r_[x, x[::-1]], np.r_[np.zeros_like(x), np.ones_like(x)]
    yaw = np.r_[np.zeros_like(x), np.full_like(x, math.pi)]
    area = WorkArea(((0.0, -0.6), (20.0, -0.6), (20.0, 2.4), (0.0, 2.4)), (((8.0, 2.0), (9.0, 2.0), (9.0, 2.2)),))
    cov = measure_coverage(xs, ys, yaw, [area_rings(area)], tool_width_m=1.2)
    img = coverage_image(cov.map)
    m = cov.map

    def at(x_m: float, y_m: float) -> tuple[int, ...]:
        return tuple(int(v) for v in img[m.cell_of(x_m, y_m)])

    assert at(5.0, -0.3) == COLORS["worked"]
    assert at(5.0, 0.5) == COLORS["overlap"]  # both passes: y 0.4..0.6
    assert at(5.0, 2.0) == COLORS["missed"]  # the area reaches 2.4, the second pass 1.6
    assert at(22.0, 0.0) == COLORS["outside"]
    assert at(8.7, 2.05) == (0, 0, 0, 0)  # in the hole: not target
    counts = {k: int(np.all(img == np.array(v, dtype=np.uint8), axis=-1).sum()) for k, v in COLORS.items()}
    assert counts["overlap"] * m.cell_m**2 == pytest.approx(cov.overlap_m2)
    assert counts["missed"] * m.cell_m**2 == pytest.approx(cov.uncovered_m2)


def test_the_pose_trail_keeps_a_pose_per_5_cm_and_none_while_standing() -> None:
    trail = PoseTrail()
    x = np.arange(0.0, 10.0, 0.01)  # 1 cm a tick, in two chunks
    trail.add(x[:500], np.zeros(500), np.zeros(500))
    trail.add(np.full(300, x[499]), np.zeros(300), np.zeros(300))  # standing 15 s
    trail.add(x[500:], np.zeros(500), np.zeros(500))
    p = trail.poses()
    assert p.shape[0] == pytest.approx(10.0 / TRAIL_STEP_M, abs=2)
    assert np.diff(p[:, 0]).max() == pytest.approx(TRAIL_STEP_M, abs=0.011)
    assert p[-1, 0] == pytest.approx(x[-1])  # the last pose is always there


def test_the_pose_trail_counts_a_pivot_and_halves_itself_past_its_bound() -> None:
    trail = PoseTrail(max_poses=100)
    yaw = np.linspace(0.0, 2 * math.pi, 2000)  # a pivot in place: the tool's far end moves 1.5 m x 2 pi
    trail.add(np.zeros_like(yaw), np.zeros_like(yaw), yaw)
    assert trail.travel_m == pytest.approx(1.5 * 2 * math.pi, rel=1e-6)
    assert trail.poses().shape[0] <= 101 and trail.step_m == pytest.approx(2 * TRAIL_STEP_M)
