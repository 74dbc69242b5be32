"""The ROS message conversions on plain objects shaped like the messages: no ROS needed."""

from __future__ import annotations

import math
from types import SimpleNamespace as NS

import pytest

from forestnav.core.types import FixMode, GnssFix, ObstacleBoxes
from forestnav.ros import convert as C


def header(frame: str = "gps", secs: int = 12, nsecs: int = 500_000_000) -> NS:
    return NS(frame_id=frame, stamp=NS(secs=secs, nsecs=nsecs))


def fix(lat: float = 40.2, lon: float = -8.41, status: int = 2, cov: float = 0.0001, cov_type: int = 2,
        frame: str = "gps") -> NS:  # fmt: skip
    return NS(header=header(frame), latitude=lat, longitude=lon, altitude=50.0, status=NS(status=status),
              position_covariance=[cov, 0, 0, 0, cov, 0, 0, 0, cov], position_covariance_type=cov_type)


def test_a_gbas_fix_is_rtk_fixed_or_float_by_its_covariance() -> None:
    f = C.navsatfix(fix(cov=0.0001), 3.0)
    assert isinstance(f, GnssFix) and f.mode is FixMode.RTK_FIXED and f.h_sigma_m == pytest.approx(0.01)
    g = C.navsatfix(fix(cov=0.09), 3.0)
    assert isinstance(g, GnssFix) and g.mode is FixMode.RTK_FLOAT and g.h_sigma_m == pytest.approx(0.3)
    s = C.navsatfix(fix(status=0, cov_type=0), 3.0)
    assert isinstance(s, GnssFix) and s.mode is FixMode.SINGLE and s.h_sigma_m == C.NOMINAL_SIGMA_M[FixMode.SINGLE]
    assert C.navsat_status(FixMode.RTK_FIXED) == 2 and C.navsat_status(FixMode.DGPS) == 1


@pytest.mark.parametrize(
    ("msg", "frames", "reason"),
    [
        (fix(lat=math.nan), (), "bad_position"),
        (fix(lon=200.0), (), "bad_position"),
        (fix(status=-1), (), "no_fix"),
        (fix(status=7), (), "bad_status"),
        (fix(cov=math.nan), (), "bad_covariance"),
        (fix(cov=-1.0), (), "bad_covariance"),
        (fix(frame="base_link"), ("gps",), "wrong_frame"),
    ],
)
def test_an_untrustworthy_fix_is_rejected_with_its_reason(msg: NS, frames: tuple[str, ...], reason: str) -> None:
    assert C.navsatfix(msg, 1.0, frames) == C.Rejected(reason)


def vec(x: float, y: float, z: float) -> NS:
    return NS(x=x, y=y, z=z)


def test_imu_and_magnetometer_in_si_and_microtesla() -> None:
    imu = C.imu(NS(header=header("imu_link"), angular_velocity=vec(0, 0, 0.1), linear_acceleration=vec(0, 0, 9.81)),
                2.0, ("imu_link",))  # fmt: skip
    assert not isinstance(imu, C.Rejected) and imu.gyro_radps == (0.0, 0.0, 0.1) and imu.accel_mps2[2] == 9.81
    mag = C.magnetic_field(NS(header=header("imu_link"), magnetic_field=vec(2.5e-5, 0, -4e-5)), 2.0)
    assert not isinstance(mag, C.Rejected) and mag.field_ut == pytest.approx((25.0, 0.0, -40.0))
    bad = C.imu(NS(header=header("imu_link"), angular_velocity=vec(math.nan, 0, 0), linear_acceleration=vec(0, 0, 1)),
                2.0)  # fmt: skip
    assert bad == C.Rejected("not_finite")


def marker(x: float, y: float, sx: float, sy: float, frame: str = "velodyne", yaw: float = 0.0, type_: int = 1,
           action: int = 0) -> NS:  # fmt: skip
    _, _, qz, qw = C.quaternion_z(yaw)
    return NS(header=header(frame), action=action, type=type_, scale=vec(sx, sy, 1.0),
              pose=NS(position=vec(x, y, 0.5), orientation=NS(x=0.0, y=0.0, z=qz, w=qw)))


def test_cube_markers_become_boxes_in_the_lidar_frame_and_bad_ones_are_counted() -> None:
    msg = NS(markers=[
        marker(0, 0, 0, 0, action=C.MARKER_DELETEALL),
        marker(5.0, 1.0, 2.0, 1.0, yaw=0.3),
        marker(6.0, 0.0, 1.0, 1.0, frame="base_link"),  # 0.5 m ahead of the LiDAR's mount below
        marker(4.0, 0.0, 0.0, 1.0),
        marker(4.0, 0.0, 1.0, 1.0, frame="map"),
        marker(4.0, 0.0, 1.0, 1.0, type_=2),
        marker(4.0, math.nan, 1.0, 1.0),
    ])  # fmt: skip
    boxes, skipped = C.markers(msg, 7.0, ("velodyne",), ("base_link",), lidar_fwd_m=0.5)
    assert isinstance(boxes, ObstacleBoxes) and boxes.t_s == 7.0 and len(boxes.boxes) == 2
    assert boxes.boxes[0].yaw_rad == pytest.approx(0.3) and boxes.boxes[1].x_m == pytest.approx(5.5)
    assert skipped == {"zero_size": 1, "wrong_frame": 1, "not_cube": 1, "not_finite": 1}
    empty, _ = C.markers(NS(markers=[marker(0, 0, 0, 0, action=C.MARKER_DELETEALL)]), 8.0, ("velodyne",), (), 0.0)
    assert empty is not None and empty.boxes == ()  # a clear scan: nothing around, which is news too


def test_people_from_a_pose_array_in_the_camera_frame() -> None:
    msg = NS(header=header("camera_link"), poses=[NS(position=vec(4.0, -1.0, 0.0))])
    p = C.people(msg, 1.0, ("camera_link",), ("base_link",), camera_fwd_m=0.8)
    assert not isinstance(p, C.Rejected) and p.people[0].x_m == 4.0 and p.people[0].range_m == pytest.approx(17**0.5)
    assert C.people(NS(header=header("map"), poses=[]), 1.0, ("camera_link",), (), 0.0) == C.Rejected("wrong_frame")


def test_stamps_of_ros1_and_ros2_headers() -> None:
    assert C.stamp_s(header(secs=3, nsecs=250_000_000)) == 3.25
    assert C.stamp_s(NS(stamp=NS(sec=3, nanosec=500_000_000))) == 3.5
