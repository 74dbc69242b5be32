"""Oriented boxes: the minimum-area rectangle against shapely's, a rotated outline recovered, the box conventions,
degenerate clusters, and the per-cluster kernel (boxes and heights)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import MultiPoint

from forestnav.core.types import ObstacleBox
from forestnav.perception.boxes import cluster_boxes, min_area_rect, to_obstacle_boxes


def rect_corners(cx: float, cy: float, length: float, width: float, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([[0.5, 0.5], [-0.5, 0.5], [-0.5, -0.5], [0.5, -0.5]]) * [length, width]
    return local @ np.array([[c, s], [-s, c]]) + [cx, cy]


def inside(pts: np.ndarray, rect: tuple[float, float, float, float, float], tol: float) -> bool:
    cx, cy, length, width, yaw = rect
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = pts[:, 0] - cx, pts[:, 1] - cy
    u, v = c * dx + s * dy, -s * dx + c * dy
    return bool((np.abs(u) <= 0.5 * length + tol).all() and (np.abs(v) <= 0.5 * width + tol).all())


def test_min_area_rect_matches_shapely_on_random_point_sets() -> None:
    rng = np.random.default_rng(11)
    for _ in range(300):
        n = int(rng.integers(3, 80))
        a = rng.uniform(-math.pi, math.pi)
        scale = rng.uniform(0.05, 3.0, 2)
        pts = rng.normal(size=(n, 2)) * scale @ np.array([[math.cos(a), math.sin(a)], [-math.sin(a), math.cos(a)]])
        pts += rng.uniform(-20, 20, 2)
        rect = min_area_rect(pts)
        oracle = MultiPoint([tuple(p) for p in pts]).minimum_rotated_rectangle
        assert rect[2] * rect[3] == pytest.approx(oracle.area, rel=1e-7, abs=1e-12)
        assert inside(pts, rect, 1e-9)
        assert rect[2] >= rect[3] and -math.pi / 2 < rect[4] <= math.pi / 2


@pytest.mark.parametrize("yaw", [0.0, 0.6, -1.2, math.pi / 2, 3.0])
def test_a_rotated_rectangle_outline_is_recovered(yaw: float) -> None:
    corners = rect_corners(5.0, -3.0, 2.0, 0.8, yaw)
    t = np.linspace(0.0, 1.0, 25, endpoint=False)[:, None]
    pts = np.vstack([corners[i] + t * (corners[(i + 1) % 4] - corners[i]) for i in range(4)])
    cx, cy, length, width, got = min_area_rect(pts)
    assert (cx, cy) == pytest.approx((5.0, -3.0), abs=1e-9)
    assert (length, width) == pytest.approx((2.0, 0.8), abs=1e-9)
    assert math.remainder(got - yaw, math.pi) == pytest.approx(0.0, abs=1e-9)
    assert -math.pi / 2 < got <= math.pi / 2


def test_degenerate_clusters_get_the_minimum_size() -> None:
    one = min_area_rect(np.array([[1.0, 2.0], [1.0, 2.0]]), min_size_m=0.1)
    assert one == pytest.approx((1.0, 2.0, 0.1, 0.1, 0.0))
    line = min_area_rect(np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [0.5, 0.5]]), min_size_m=0.1)
    assert line[:4] == pytest.approx((1.0, 1.0, math.sqrt(8.0), 0.1))
    assert line[4] == pytest.approx(math.pi / 4)
    with pytest.raises(ValueError, match=r"\(N, 2\)"):
        min_area_rect(np.zeros((0, 2)))


def test_cluster_boxes_fit_each_cluster_and_measure_its_height_above_the_ground() -> None:
    rng = np.random.default_rng(2)
    c, s = math.cos(0.3), math.sin(0.3)
    corners = [[0.6, 0.25], [-0.6, 0.25], [-0.6, -0.25], [0.6, -0.25]]
    uv = np.vstack([corners, rng.uniform(-1, 1, (25, 2)) * [0.6, 0.25]])
    a = np.column_stack([uv @ np.array([[c, s], [-s, c]]) + [8.0, 1.0], rng.uniform(0.2, 1.4, len(uv))])
    a[3, 2] = 1.4  # its top
    b = np.column_stack([rng.uniform(-4.1, -3.9, 30), rng.uniform(5.9, 6.1, 30), rng.uniform(-0.5, 1.25, 30)])
    noise = np.array([[20.0, 20.0, 5.0]])
    xyz = np.vstack([a, noise, b])
    labels = np.array([0] * len(a) + [-1] + [1] * len(b), dtype=np.int32)
    ground = np.concatenate([np.full(len(a), -0.1), [9.0], np.full(len(b), -1.0)])
    boxes, heights, extents = cluster_boxes(xyz, ground, labels, 2, min_size_m=0.1)
    assert boxes.shape == (2, 5) and heights.shape == (2,)
    assert heights == pytest.approx([1.4 + 0.1, b[:, 2].max() + 1.0])
    assert extents == pytest.approx([1.4 - a[:, 2].min(), b[:, 2].max() - b[:, 2].min()])
    for k, pts in enumerate((a, b)):
        ref = min_area_rect(pts[:, :2], min_size_m=0.1)
        assert boxes[k, :4] == pytest.approx(ref[:4], abs=2e-3)  # the kernel rounds to the millimetre
        assert math.remainder(boxes[k, 4] - ref[4], math.pi) == pytest.approx(0.0, abs=5e-3)
    assert boxes[0, :4] == pytest.approx((8.0, 1.0, 1.2, 0.5), abs=2e-3)
    assert isinstance(to_obstacle_boxes(boxes)[1], ObstacleBox)


def test_cluster_boxes_rejects_labels_beyond_the_cluster_count_and_handles_no_cluster() -> None:
    xyz = np.zeros((3, 3))
    with pytest.raises(ValueError, match="n_clusters is 1"):
        cluster_boxes(xyz, np.zeros(3), np.array([0, 1, 1], dtype=np.int32), 1)
    boxes, heights, extents = cluster_boxes(xyz, np.zeros(3), np.full(3, -1, dtype=np.int32), 0)
    assert boxes.shape == (0, 5) and heights.shape == (0,) and extents.shape == (0,)
