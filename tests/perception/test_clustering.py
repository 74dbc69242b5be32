"""Range-adaptive clustering: far trunks hold together ring by ring, near objects stay apart, labels are
deterministic, and the size limits drop noise and oversized clusters."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pytest

from forestnav.perception.clustering import cluster_points

RING_STEP_RAD = math.radians(2.0)
COLUMN_STEP_RAD = math.radians(0.2)


def trunk_returns(x_m: float, y_m: float, radius_m: float, z0_m: float = -1.0, z1_m: float = 2.0,
                  ring_drop: tuple[int, ...] = ()) -> npt.NDArray[np.float64]:
    """The returns of a VLP-16 at the origin on the visible face of a vertical cylinder: one point per column and
    ring (columns 0.2 deg, rings 2 deg apart), between heights z0 and z1; rings in `ring_drop` are lost."""
    d = math.hypot(x_m, y_m)
    half = math.asin(radius_m / d)
    az0 = math.atan2(y_m, x_m)
    pts = []
    for az in np.arange(az0 - half, az0 + half, COLUMN_STEP_RAD):
        # the first crossing of the ray with the circle
        ux, uy = math.cos(az), math.sin(az)
        b = ux * x_m + uy * y_m
        disc = b * b - (d * d - radius_m * radius_m)
        if disc < 0:
            continue
        t = b - math.sqrt(disc)
        for ring in range(16):
            if ring in ring_drop:
                continue
            z = t * math.tan(math.radians(-15.0) + ring * RING_STEP_RAD)
            if z0_m <= z <= z1_m:
                pts.append((t * ux, t * uy, z))
    return np.array(pts).reshape(-1, 3)


def labels_of_groups(labels: npt.NDArray[np.int32], groups: list[int]) -> list[set[int]]:
    out, start = [], 0
    for n in groups:
        out.append(set(labels[start : start + n].tolist()))
        start += n
    return out


def test_trunk_at_15_m_holds_together_across_its_rings() -> None:
    pts = trunk_returns(15.0, 0.0, 0.3)
    gaps = np.diff(np.sort(pts[:, 2]))
    assert gaps.max() > 0.48  # rings ~0.52 m apart at 15 m: wider than a fixed 0.5 m radius joins after noise
    cl = cluster_points(pts)
    assert cl.n_clusters == 1
    assert (cl.labels == 0).all()


def test_trunk_at_25_m_holds_together_with_two_lost_rings() -> None:
    pts = trunk_returns(25.0, 5.0, 0.4, z0_m=-3.0, z1_m=4.0, ring_drop=(8, 9))
    cl = cluster_points(pts)
    assert cl.n_clusters == 1 and (cl.labels == 0).all()


def test_near_trunks_one_metre_apart_stay_apart() -> None:
    a = trunk_returns(4.0, 0.0, 0.25)
    b = trunk_returns(4.0, 1.5, 0.25)  # surfaces ~1 m apart
    c = trunk_returns(-3.0, -2.0, 0.15)
    cl = cluster_points(np.vstack([a, b, c]))
    groups = labels_of_groups(cl.labels, [len(a), len(b), len(c)])
    assert cl.n_clusters == 3
    assert [len(g) for g in groups] == [1, 1, 1]
    assert groups[0] != groups[1] != groups[2] != groups[0]


def test_labels_number_clusters_in_order_of_first_point_and_do_not_depend_on_the_run() -> None:
    a = trunk_returns(6.0, 3.0, 0.3)
    b = trunk_returns(9.0, -4.0, 0.2)
    pts = np.vstack([b, a])
    first = cluster_points(pts)
    again = cluster_points(pts.copy())
    assert np.array_equal(first.labels, again.labels)
    assert first.labels[0] == 0 and first.labels[len(b)] == 1
    swapped = cluster_points(np.vstack([a, b]))
    assert swapped.labels[0] == 0 and swapped.labels[len(a)] == 1


def test_a_dust_puff_near_the_sensor_is_dropped_but_a_sliver_of_a_near_trunk_is_kept() -> None:
    rng = np.random.default_rng(5)
    puff = np.array([1.2, -1.6, 0.2]) + rng.uniform(-0.1, 0.1, (6, 3))  # six early returns 2 m off, in 0.2 m
    sliver = trunk_returns(3.0, 0.0, 0.3)
    sliver = sliver[np.abs(np.arctan2(sliver[:, 1], sliver[:, 0])) < math.radians(0.3)]  # ~3 columns of rings
    pts = np.vstack([puff, sliver])
    plain = cluster_points(pts, near_points_m=0.0)
    assert plain.n_clusters == 2  # a fixed minimum size keeps the puff
    cl = cluster_points(pts, near_points_m=24.0)  # at 2 m a cluster needs 12 points, at 3 m 8
    assert cl.n_clusters == 1 and cl.n_too_small == 1
    assert (cl.labels[: len(puff)] == -1).all()
    assert (cl.labels[len(puff) :] == 0).all()
    assert 8 <= len(sliver) < 60


def test_size_limits_drop_small_and_large_clusters_and_count_them() -> None:
    big = trunk_returns(3.0, 0.0, 0.5)  # ~2000 returns
    small = np.array([[10.0, 10.0, 0.0], [10.05, 10.0, 0.1]])
    mid = trunk_returns(12.0, -6.0, 0.3)
    cl = cluster_points(np.vstack([big, small, mid]), min_points=3, max_points=1000)
    assert len(big) > 1000
    assert cl.n_clusters == 1 and cl.n_too_small == 1 and cl.n_too_large == 1
    assert (cl.labels[: len(big) + 2] == -1).all()
    assert (cl.labels[len(big) + 2 :] == 0).all()


def test_empty_input_and_a_bad_shape() -> None:
    cl = cluster_points(np.zeros((0, 3)))
    assert cl.n_clusters == 0 and cl.labels.shape == (0,)
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        cluster_points(np.zeros((5, 2)))
