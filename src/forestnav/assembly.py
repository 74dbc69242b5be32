"""The one assembly: a Navigator built from a machine profile and a mission.

The simulator, `forestnav drive`, `forestnav replay` and the ROS node all call `assemble`, so there
is never a second wiring to drift from the first.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from forestnav.config.mission import MissionPlan
from forestnav.config.profile import MachineProfile
from forestnav.control.base import CONTROLLERS, Controller
from forestnav.estimation.base import ESTIMATORS, Estimator, EstimatorSetup
from forestnav.navigator import Geometry, Navigator
from forestnav.planning.base import PLANNERS, Planner
from forestnav.plugins import load_plugins

if TYPE_CHECKING:
    from forestnav.perception.stage import Perception

MAP_FREE_PLANNERS = ("straight",)


def build_controller(profile: MachineProfile, name: str | None = None) -> Controller:
    name = name or profile.controller
    return CONTROLLERS.create(name, profile.motion, profile.controllers.get(name))


def build_planner(profile: MachineProfile, name: str | None = None) -> Planner:
    name = name or profile.planner
    factory = PLANNERS.factory(name)
    cfg = profile.planners.get(name)
    return factory(cfg) if getattr(factory, "config_type", None) is not None else factory()


def build_estimator(profile: MachineProfile, mission: MissionPlan, name: str | None = None) -> Estimator:
    name = name or profile.estimator
    m = profile.mounts
    setup = EstimatorSetup(
        frame=mission.frame,
        lever_fwd_m=m.antenna_fwd_m,
        lever_left_m=m.antenna_left_m,
        mag_calibration=profile.magnetometer,
        declination_rad=mission.declination_rad if mission.declination_rad is not None else 0.0,
        gnss_heading_offset_rad=m.gnss_heading_offset_rad,
    )
    cfg = profile.estimators.get(name)
    return ESTIMATORS.create(name, setup) if cfg is None else ESTIMATORS.create(name, setup, cfg)


def build_world_map(profile: MachineProfile, center_xy: tuple[float, float], planner: str | None = None) -> Any:
    """The occupancy grid a map-based planner plans on (None for the straight planner)."""
    if (planner or profile.planner) in MAP_FREE_PLANNERS:
        return None
    from forestnav.mapping.grid import OccupancyGrid
    from forestnav.planning.base import warm_up

    warm_up()  # compile or load the planners' kernels now, never inside a control tick
    return OccupancyGrid(profile.grid_config(), center_xy_m=center_xy)


def geometry(profile: MachineProfile) -> Geometry:
    g, m = profile.geometry, profile.mounts
    return Geometry(
        length_m=g.length_m,
        width_m=g.width_m,
        lidar_fwd_m=m.lidar.fwd_m,
        lidar_left_m=m.lidar.left_m,
        lidar_yaw_rad=m.lidar.yaw_rad,
        camera_fwd_m=m.camera.fwd_m,
        camera_left_m=m.camera.left_m,
        camera_yaw_rad=m.camera.yaw_rad,
    )


def assemble(
    profile: MachineProfile,
    mission: MissionPlan,
    *,
    start_xy: tuple[float, float] | None = None,
) -> Navigator:
    """The navigator for this machine and mission.

    `start_xy`: where the first line starts (the simulator knows where its machine stands); None
    starts it at the estimate when the mission starts.
    """
    load_plugins()
    center = start_xy if start_xy is not None else mission.waypoints[0]
    if not all(math.isfinite(v) for v in center):
        raise ValueError(f"start {center} is not finite")
    return Navigator(
        start_xy=start_xy,
        waypoints=list(mission.waypoints),
        estimator=build_estimator(profile, mission),
        controller=build_controller(profile),
        planner=build_planner(profile),
        mission=profile.mission,
        motion=profile.motion,
        safety=profile.safety,
        drive=profile.drive,
        geometry=geometry(profile),
        control_rate_hz=profile.control_rate_hz,
        geofence=mission.geofence,
        world_map=build_world_map(profile, center),
    )


def build_perception(profile: MachineProfile) -> Perception:
    """The loop's perception stage for this machine: its pipelines' settings and the sensors' mounts."""
    from forestnav.perception.stage import Perception, PerceptionSettings

    p, m, g = profile.perception, profile.mounts, profile.geometry
    return Perception(PerceptionSettings(p.lidar, p.people, p.camera, m.lidar, m.camera, g.length_m, g.width_m))
