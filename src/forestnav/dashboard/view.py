"""What the dashboard draws besides the live state: the mission, the known world and the machine's shape.

Two builders make one: `view_from_scenario` for the simulator (the world's obstacles and its
people, drawn where they truly are) and `view_from_documents` for the real machine (a machine
profile and a mission: no world, so the people drawn are the latest detections placed with the
estimate). The view is plain data; `mission_message` turns it into the page's `hello` payload.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from forestnav.core.types import Pose2D

if TYPE_CHECKING:
    from forestnav.config.mission import MissionPlan
    from forestnav.config.profile import MachineProfile
    from forestnav.sim.scenario import Scenario
    from forestnav.sim.world import Person

Points = tuple[tuple[float, float], ...]


@dataclass(frozen=True)
class DashboardView:
    """The still part of the page; every coordinate in the local ENU frame, metres."""

    mission_name: str
    start: Pose2D | None  # None on the machine: the first line starts at the estimate at START
    waypoints: Points
    length_m: float  # footprint drawn round the pose, along its heading
    width_m: float
    person_stop_radius_m: float  # a person this close turns the page's person indicator red
    obstacles: tuple[Points, ...] = ()  # outlines known beforehand (the simulator's world; none on the machine)
    people_paths: tuple[Points, ...] = ()  # where the simulated people walk
    world_people: tuple[Person, ...] | None = None  # the simulator's people (truth); None: draw the detections
    camera_fwd_m: float = 0.0  # where person detections are seen from, body frame (x forward, y left)
    camera_left_m: float = 0.0
    camera_yaw_rad: float = 0.0
    gnss_timeout_s: float | None = None  # input ages beyond these limits are shown as stale (None: no limit)
    heading_timeout_s: float | None = None
    obstacles_timeout_s: float | None = None
    people_timeout_s: float | None = None

    @property
    def simulated(self) -> bool:
        return self.world_people is not None


def _with_profile(
    profile: MachineProfile,
    *,
    mission_name: str,
    start: Pose2D | None,
    waypoints: Points,
    length_m: float,
    width_m: float,
    obstacles: tuple[Points, ...] = (),
    people_paths: tuple[Points, ...] = (),
    world_people: tuple[Person, ...] | None = None,
) -> DashboardView:
    """A view with what every run takes from its profile: the stop radius, the camera mount, the input limits."""
    safety, camera = profile.safety, profile.mounts.camera
    return DashboardView(
        mission_name=mission_name,
        start=start,
        waypoints=waypoints,
        length_m=length_m,
        width_m=width_m,
        person_stop_radius_m=safety.person_stop_radius_m,
        obstacles=obstacles,
        people_paths=people_paths,
        world_people=world_people,
        camera_fwd_m=camera.fwd_m,
        camera_left_m=camera.left_m,
        camera_yaw_rad=camera.yaw_rad,
        gnss_timeout_s=safety.gnss_timeout_s,
        heading_timeout_s=safety.heading_timeout_s,
        obstacles_timeout_s=safety.obstacles_timeout_s,
        people_timeout_s=safety.people_timeout_s,
    )


def view_from_scenario(scenario: Scenario) -> DashboardView:
    """The simulator's view: its start, its world's obstacles and people, the simulated machine's footprint."""
    world = scenario.world
    return _with_profile(
        scenario.profile,
        mission_name=scenario.name,
        start=scenario.start,
        waypoints=tuple(scenario.waypoints),
        length_m=world.tractor.length_m,
        width_m=world.tractor.width_m,
        obstacles=tuple(
            tuple((float(x), float(y)) for x, y in zip(*o.geometry.exterior.xy, strict=True)) for o in world.obstacles
        ),
        people_paths=tuple(tuple(p.path) for p in world.people),
        world_people=tuple(world.people),
    )


def view_from_documents(profile: MachineProfile, mission: MissionPlan) -> DashboardView:
    """The machine's view: the mission's waypoints, no world, the footprint and limits of the profile."""
    return _with_profile(
        profile,
        mission_name=mission.name,
        start=None,
        waypoints=tuple(mission.waypoints),
        length_m=profile.geometry.length_m,
        width_m=profile.geometry.width_m,
    )


def mission_message(view: DashboardView, *, controls: bool) -> dict[str, Any]:
    """The page's `hello` payload (the key `scenario` is the mission's name, as pages have always read it)."""
    s = view.start
    ends = ([(s.x_m, s.y_m)] if s is not None else []) + list(view.waypoints)
    return {
        "scenario": view.mission_name,
        "start": None if s is None else {"x_m": s.x_m, "y_m": s.y_m, "yaw_rad": s.yaw_rad},
        "waypoints": [list(w) for w in view.waypoints],
        "segments": [[*a, *b] for a, b in itertools.pairwise(ends)],
        "obstacles": [[list(p) for p in o] for o in view.obstacles],
        "people_paths": [[list(p) for p in path] for path in view.people_paths],
        "length_m": view.length_m,
        "width_m": view.width_m,
        "person_stop_radius_m": view.person_stop_radius_m,
        "simulated": view.simulated,
        "controls": controls,
        "age_limits_s": {
            "gnss": view.gnss_timeout_s,
            "heading": view.heading_timeout_s,
            "obstacles": view.obstacles_timeout_s,
            "people": view.people_timeout_s,
        },
    }
