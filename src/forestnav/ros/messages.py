"""The ROS 1 message classes forestnav uses, and builders for the messages it publishes.

Imported only inside a ROS environment (Debian's `python3-*-msgs` packages, or a catkin
workspace): `forestnav ros` and `forestnav ros-sim` import it, the core never does.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import rospy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, Pose, PoseArray, PoseStamped, Quaternion, TransformStamped, Twist, Vector3
from nav_msgs.msg import MapMetaData, OccupancyGrid, Odometry, Path
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, MagneticField, NavSatFix, NavSatStatus
from std_msgs.msg import Bool, Header, Int16MultiArray, String
from std_srvs.srv import Trigger, TriggerResponse
from visualization_msgs.msg import Marker, MarkerArray

from forestnav.core.types import Pose2D
from forestnav.ros.convert import quaternion_z

__all__ = [
    "Bool", "Clock", "DiagnosticArray", "Imu", "Int16MultiArray", "MagneticField", "MarkerArray", "NavSatFix",
    "NavSatStatus", "OccupancyGrid", "Odometry", "Path", "PoseArray", "PoseStamped", "String", "Trigger",
    "TriggerResponse", "Twist",
]  # fmt: skip


def tf_broadcaster() -> Any:
    import tf2_ros

    return tf2_ros.TransformBroadcaster()


def header(stamp: Any, frame: str) -> Header:
    return Header(stamp=stamp, frame_id=frame)


def quat(yaw_rad: float) -> Quaternion:
    x, y, z, w = quaternion_z(yaw_rad)
    return Quaternion(x=x, y=y, z=z, w=w)


def twist(v_mps: float, w_radps: float) -> Twist:
    t = Twist()
    t.linear.x = v_mps
    t.angular.z = w_radps
    return t


def odometry(stamp: Any, frame: str, child: str, pose: Pose2D, v_mps: float, w_radps: float) -> Odometry:
    o = Odometry(header=header(stamp, frame), child_frame_id=child)
    o.pose.pose = Pose(position=Point(x=pose.x_m, y=pose.y_m, z=0.0), orientation=quat(pose.yaw_rad))
    o.twist.twist = twist(v_mps if math.isfinite(v_mps) else 0.0, w_radps if math.isfinite(w_radps) else 0.0)
    return o


def transform(stamp: Any, parent: str, child: str, x_m: float, y_m: float, yaw_rad: float) -> TransformStamped:
    t = TransformStamped(header=header(stamp, parent), child_frame_id=child)
    t.transform.translation = Vector3(x=x_m, y=y_m, z=0.0)
    t.transform.rotation = quat(yaw_rad)
    return t


def path(stamp: Any, frame: str, points: Sequence[tuple[float, float]]) -> Path:
    p = Path(header=header(stamp, frame))
    p.poses = [PoseStamped(header=header(stamp, frame), pose=Pose(position=Point(x=x, y=y, z=0.0),
                                                                  orientation=quat(0.0))) for x, y in points]
    return p


def occupancy_grid(stamp: Any, frame: str, grid: Any) -> OccupancyGrid:
    """The navigator's grid: rows along y (north), columns along x (east), from its origin corner."""
    values = np.asarray(grid.values)
    rows, cols = values.shape
    info = MapMetaData(resolution=float(grid.resolution_m), width=cols, height=rows)
    info.origin = Pose(position=Point(x=float(grid.origin_x_m), y=float(grid.origin_y_m), z=0.0), orientation=quat(0))
    return OccupancyGrid(header=header(stamp, frame), info=info, data=np.minimum(values, 100).astype(np.int8).ravel()
                         .tolist())


def diagnostics(stamp: Any, values: Mapping[str, str]) -> DiagnosticArray:
    state = values.get("state", "")
    level = DiagnosticStatus.OK if state in ("running", "done", "ready") else DiagnosticStatus.WARN
    if state == "fault":
        level = DiagnosticStatus.ERROR
    status = DiagnosticStatus(level=level, name="forestnav: navigator", message=state, hardware_id="forestnav")
    status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
    return DiagnosticArray(header=header(stamp, ""), status=[status])


def mission_markers(frame: str, waypoints: Iterable[tuple[float, float]]) -> MarkerArray:
    """The waypoints as spheres and the reference line through them, for rviz."""
    pts = [Point(x=x, y=y, z=0.0) for x, y in waypoints]
    stamp = rospy.Time(0)
    line = Marker(header=header(stamp, frame), ns="forestnav/line", id=0, type=Marker.LINE_STRIP, action=Marker.ADD)
    line.points, line.scale.x = pts, 0.05
    line.color.r, line.color.g, line.color.a = 1.0, 0.6, 1.0
    line.pose.orientation.w = 1.0
    spheres = Marker(header=header(stamp, frame), ns="forestnav/waypoints", id=1, type=Marker.SPHERE_LIST,
                     action=Marker.ADD)  # fmt: skip
    spheres.points = pts
    spheres.scale.x = spheres.scale.y = spheres.scale.z = 0.4
    spheres.color.g, spheres.color.a = 1.0, 1.0
    spheres.pose.orientation.w = 1.0
    return MarkerArray(markers=[line, spheres])
