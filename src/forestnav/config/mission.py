"""The mission document (`mission.yaml`): where the work is and what to drive.

    name: north_stand
    datum: {lat: 40.2033, lon: -8.4103}     # origin of the local ENU frame
    declination_deg: -0.9                   # magnetic declination at the site (east positive)
    waypoints:                              # local metres [x, y] or {lat, lon}
      - [30, 0]
      - {lat: 40.20357, lon: -8.41030}
    geofence: [[-5, -5], [40, -5], [40, 40], [-5, 40]]   # work-area polygon, local metres

The first line starts where the machine is when the mission starts (the simulator's start pose,
or the estimate at START on the machine).

Local coordinates are metres east and north of the datum, and every point of a mission or a
scenario must lie within `LOCAL_EXTENT_M` (50 km) of it: a forestry work area is a few hundred
metres across, the local frame is a tangent plane, and a point farther out is nearly always a
mistake (UTM eastings and northings written as local metres, or a missing datum).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from forestnav.config.documents import load_mapping, parse_mapping
from forestnav.core.config import check_keys, expect_list, expect_mapping, join, to_float, to_point, to_str
from forestnav.core.errors import ScenarioError
from forestnav.geo.frames import LocalFrame
from forestnav.safety.supervisor import point_in_polygon

DEFAULT_DATUM = (40.2033, -8.4103)  # Coimbra, where the thesis's field tests ran
LOCAL_EXTENT_M = 50_000.0  # the farthest a local point may lie from the datum (see the module's docstring)


def check_extent(x_m: float, y_m: float, path: str, src: str) -> tuple[float, float]:
    """(x, y) once it lies within LOCAL_EXTENT_M of the datum; ScenarioError naming the likely mistake otherwise."""
    r = math.hypot(x_m, y_m)
    if r <= LOCAL_EXTENT_M:
        return x_m, y_m
    utm_like = 100_000.0 <= abs(x_m) <= 900_000.0 and 1_000.0 <= abs(y_m) <= 10_000_000.0
    hint = (
        "it looks like a UTM easting and northing: local coordinates are metres from the datum, so subtract"
        " the datum's UTM coordinates or give the point as {lat, lon}"
        if utm_like
        else "local coordinates are metres east and north of the datum; check the units and the datum"
    )
    raise ScenarioError(
        src, path, f"({x_m:.6g}, {y_m:.6g}) lies {r / 1000:.6g} km from the datum, beyond the"
        f" {LOCAL_EXTENT_M / 1000:g} km a mission may span: {hint}"
    )


def to_local_point(value: Any, path: str, src: str) -> tuple[float, float]:
    """A point [x, y] in local metres, within LOCAL_EXTENT_M of the datum."""
    return check_extent(*to_point(value, path, src), path, src)
MISSION_KEYS = [
    "name", "description", "datum", "declination_deg", "declination_rad", "waypoints", "geofence", "area",
]  # fmt: skip


@dataclass(frozen=True)
class WorkArea:
    """The area to work (mulch), local metres: an outer ring and holes, each an open ring of (x, y).

    Set by an area mission (`area:` in a scenario, or the `area:` a `plan-area` mission carries); coverage is
    measured against it. `polygon()` gives the shapely polygon (holes cut out)."""

    boundary: tuple[tuple[float, float], ...]
    holes: tuple[tuple[tuple[float, float], ...], ...] = ()

    def polygon(self) -> Any:
        from shapely.geometry import Polygon

        return Polygon(self.boundary, self.holes)


@dataclass(frozen=True)
class MissionPlan:
    """A validated mission: the local frame, the waypoints in it and the work area."""

    name: str
    waypoints: tuple[tuple[float, float], ...]
    datum: tuple[float, float] = DEFAULT_DATUM
    geofence: tuple[tuple[float, float], ...] | None = None
    declination_rad: float | None = None  # None: not given (the compass then uses 0)
    description: str = ""
    source: str = "<mission>"
    has_datum: bool = False  # the datum was given, not defaulted
    area: WorkArea | None = None  # an area mission's work area (its waypoints are the planned passes)

    @property
    def frame(self) -> LocalFrame:
        return LocalFrame(*self.datum)


def load_mission(path: str | Path) -> MissionPlan:
    data = load_mapping(path, "mission", "waypoints")
    return mission_from_mapping(data, str(path))


def parse_mission(text: str, source: str = "<mission>") -> MissionPlan:
    return mission_from_mapping(parse_mapping(text, source, "mission", "waypoints"), source)


def mission_from_mapping(
    data: Mapping[str, Any], src: str, *, name: str | None = None, waypoints_required: bool = True
) -> MissionPlan:
    """A mission from its keys (MISSION_KEYS; a scenario passes its own subset of them).

    `waypoints_required=False` (a scenario's area mission, whose passes are planned after loading) gives a
    mission with no waypoints when none are given."""
    check_keys(data, MISSION_KEYS, "", src)
    if "waypoints" not in data and waypoints_required:
        raise ScenarioError(src, "waypoints", "required key is missing")
    kw: dict[str, Any] = {"source": src}
    kw["name"] = to_str(data["name"], "name", src) if "name" in data else (name or Path(src).stem)
    if "description" in data:
        kw["description"] = to_str(data["description"], "description", src)
    datum = DEFAULT_DATUM
    if "datum" in data:
        datum = latlon(data["datum"], "datum", src)
        kw["datum"], kw["has_datum"] = datum, True
    if "declination_deg" in data:
        dec = to_float(data["declination_deg"], "declination_deg", src)
        if not -90.0 <= dec <= 90.0:
            raise ScenarioError(src, "declination_deg", f"expected a declination within [-90, 90] degrees, got {dec}")
        kw["declination_rad"] = math.radians(dec)
    if "declination_rad" in data:  # what mission_to_dict writes: radians -> degrees -> radians can move an ulp
        if "declination_deg" in data:
            raise ScenarioError(src, "declination_rad", "give declination_deg or declination_rad, not both")
        rad = to_float(data["declination_rad"], "declination_rad", src)
        if not -0.5 * math.pi <= rad <= 0.5 * math.pi:
            raise ScenarioError(src, "declination_rad", f"expected a declination within [-pi/2, pi/2], got {rad}")
        kw["declination_rad"] = rad
    kw["waypoints"] = (
        waypoints(data["waypoints"], LocalFrame(*datum), "datum" in data, src) if "waypoints" in data else ()
    )
    if "area" in data:
        kw["area"] = work_area(data["area"], src)
    if "geofence" in data:
        kw["geofence"] = fence = geofence(data["geofence"], src)
        for i, (x, y) in enumerate(kw["waypoints"]):
            if not point_in_polygon(x, y, fence):
                raise ScenarioError(
                    src, join("waypoints", i), f"({x:.2f}, {y:.2f}) m lies outside the geofence: the machine could"
                    " never reach it; move the waypoint or widen the geofence"
                )
    return MissionPlan(**kw)


def mission_to_dict(m: MissionPlan) -> dict[str, Any]:
    """The mapping `mission_from_mapping` reads back as the same mission (waypoints in local metres)."""
    out: dict[str, Any] = {"name": m.name}
    if m.description:
        out["description"] = m.description
    out["datum"] = {"lat": m.datum[0], "lon": m.datum[1]}
    if m.declination_rad is not None:
        out["declination_rad"] = m.declination_rad
    out["waypoints"] = [[x, y] for x, y in m.waypoints]
    if m.geofence is not None:
        out["geofence"] = [[x, y] for x, y in m.geofence]
    if m.area is not None:
        out["area"] = {"boundary": [[x, y] for x, y in m.area.boundary],
                       "holes": [[[x, y] for x, y in h] for h in m.area.holes]}  # fmt: skip
    return out


def work_area(value: Any, src: str, path: str = "area") -> WorkArea:
    """`area: {boundary: [[x, y], ...], holes: [[[x, y], ...], ...]}` in local metres, validated: a simple
    boundary, each hole a simple polygon inside it and apart from the others."""
    from forestnav.coverage.area import area_from_mapping  # shapely, imported only for an area mission

    return area_from_mapping(expect_mapping(value, path, src), src, path=path, keys=("boundary", "holes")).area


def latlon(value: Any, path: str, src: str) -> tuple[float, float]:
    m = expect_mapping(value, path, src)
    check_keys(m, ["lat", "lon"], path, src)
    for k in ("lat", "lon"):
        if k not in m:
            raise ScenarioError(src, join(path, k), "required key is missing (expected {lat: deg, lon: deg})")
    lat, lon = to_float(m["lat"], join(path, "lat"), src), to_float(m["lon"], join(path, "lon"), src)
    if not -90.0 <= lat <= 90.0:
        raise ScenarioError(src, join(path, "lat"), f"latitude must be within [-90, 90] degrees, got {lat}")
    if not -180.0 <= lon <= 180.0:
        raise ScenarioError(src, join(path, "lon"), f"longitude must be within [-180, 180] degrees, got {lon}")
    return lat, lon


def waypoints(value: Any, frame: LocalFrame, has_datum: bool, src: str) -> tuple[tuple[float, float], ...]:
    items = expect_list(value, "waypoints", src)
    if not items:
        raise ScenarioError(src, "waypoints", "needs at least one waypoint")
    out = []
    for i, w in enumerate(items):
        path = join("waypoints", i)
        if isinstance(w, Mapping):
            if not has_datum:
                raise ScenarioError(src, path, "a {lat, lon} waypoint needs a 'datum' for the local frame")
            out.append(check_extent(*frame.to_local(*latlon(w, path, src)), path, src))
        elif isinstance(w, list):
            out.append(to_local_point(w, path, src))
        else:
            raise ScenarioError(src, path, "expected [x, y] in local metres or {lat: deg, lon: deg}")
    return tuple(out)


def geofence(value: Any, src: str) -> tuple[tuple[float, float], ...]:
    pts = expect_list(value, "geofence", src)
    if len(pts) < 3:
        raise ScenarioError(src, "geofence", f"a work-area polygon needs at least 3 points [x, y], got {len(pts)}")
    poly = tuple(to_local_point(p, join("geofence", i), src) for i, p in enumerate(pts))
    area2 = sum(x0 * y1 - x1 * y0 for (x0, y0), (x1, y1) in zip(poly, poly[1:] + poly[:1], strict=True))
    if abs(area2) < 1e-9:
        raise ScenarioError(src, "geofence", "the polygon has no area")
    return poly
