"""The simulated world: obstacles (circle, box, polygon), people walking polylines, and contact tests
between the tractor's rectangular footprint and obstacles."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from forestnav.safety.supervisor import footprint_corners

if TYPE_CHECKING:
    from shapely.geometry import Polygon


@dataclass(frozen=True)
class Obstacle:
    """A static obstacle. (cx, cy, length, width, yaw) is its oriented bounding box, which is
    what a LiDAR clustering node would report; `geometry` is the exact shape."""

    kind: str
    geometry: Any  # a shapely geometry; shapely is imported only when a scenario has obstacles
    cx_m: float
    cy_m: float
    length_m: float
    width_m: float
    yaw_rad: float
    bound_radius_m: float  # radius about (cx, cy) that contains the whole shape
    height_m: float = 1.5  # above the ground, for the simulated LiDAR and camera (a tree's trunk: TREE_HEIGHT_M)

    def distance_to_point(self, x_m: float, y_m: float) -> float:
        """Cheap lower bound of the distance from a point to the shape."""
        return max(0.0, math.hypot(x_m - self.cx_m, y_m - self.cy_m) - self.bound_radius_m)


TREE_HEIGHT_M = 8.0  # a circle is a tree trunk unless the scenario gives its height
PRISM_HEIGHT_M = 1.5  # a box or polygon (a rock, a stack of logs, a parked machine) unless given


def circle(x_m: float, y_m: float, radius_m: float, height_m: float = TREE_HEIGHT_M) -> Obstacle:
    from shapely.geometry import Point

    return Obstacle("circle", Point(x_m, y_m).buffer(radius_m, 32), x_m, y_m, 2 * radius_m, 2 * radius_m, 0.0, radius_m,
                    height_m)


def box(x_m: float, y_m: float, length_m: float, width_m: float, yaw_rad: float,
        height_m: float = PRISM_HEIGHT_M) -> Obstacle:
    return Obstacle(
        "box",
        rectangle(x_m, y_m, yaw_rad, length_m, width_m),
        x_m,
        y_m,
        length_m,
        width_m,
        yaw_rad,
        0.5 * math.hypot(length_m, width_m),
        height_m,
    )


def polygon(points: list[tuple[float, float]], height_m: float = PRISM_HEIGHT_M) -> Obstacle:
    from shapely.geometry import Polygon

    poly = Polygon(points)
    if not poly.is_valid or poly.area <= 0.0:
        raise ValueError("polygon must be simple with a non-zero area")
    rect = poly.minimum_rotated_rectangle
    corners = list(rect.exterior.coords)[:4]
    e1 = (corners[1][0] - corners[0][0], corners[1][1] - corners[0][1])
    e2 = (corners[2][0] - corners[1][0], corners[2][1] - corners[1][1])
    c = rect.centroid
    bound = max(math.hypot(px - c.x, py - c.y) for px, py in poly.exterior.coords)
    return Obstacle("polygon", poly, c.x, c.y, math.hypot(*e1), math.hypot(*e2), math.atan2(e1[1], e1[0]), bound,
                    height_m)


def rectangle(cx_m: float, cy_m: float, yaw_rad: float, length_m: float, width_m: float) -> Polygon:
    from shapely.geometry import Polygon

    return Polygon(footprint_corners(cx_m, cy_m, yaw_rad, 0.5 * length_m, 0.5 * width_m))


@dataclass(frozen=True)
class TerrainConfig:
    """Uneven ground as two crossing undulations: the machine rolls and pitches as it drives over them."""

    roll_amplitude_rad: float = 0.0  # flat ground by default
    pitch_amplitude_rad: float = 0.0
    wavelength_m: float = 7.0

    def __post_init__(self) -> None:
        if self.wavelength_m <= 0.0:
            raise ValueError("wavelength_m must be positive")
        if abs(self.roll_amplitude_rad) > 0.6 or abs(self.pitch_amplitude_rad) > 0.6:
            raise ValueError("roll and pitch amplitudes above 0.6 rad (34 deg) would roll the machine over")

    @property
    def flat(self) -> bool:
        return self.roll_amplitude_rad == 0.0 and self.pitch_amplitude_rad == 0.0

    def attitude(self, x_m: float, y_m: float, yaw_rad: float) -> tuple[float, float]:
        """(roll_rad, pitch_rad) of a machine at (x, y) facing yaw: the ground's slopes in its own axes."""
        k = 2.0 * math.pi / self.wavelength_m
        # ground tilt about the east and north axes, then seen along and across the machine's heading
        tilt_e = self.roll_amplitude_rad * math.sin(k * (x_m + 0.7 * y_m))
        tilt_n = self.pitch_amplitude_rad * math.sin(k * (0.6 * x_m - y_m) + 1.0)
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        pitch = c * tilt_n - s * tilt_e
        roll = s * tilt_n + c * tilt_e
        return roll, pitch


@dataclass(frozen=True)
class Person:
    """A person walking a polyline at constant speed from `start_s`; with `loop` they walk it back and forth."""

    path: tuple[tuple[float, float], ...]
    speed_mps: float
    loop: bool
    start_s: float

    def position(self, t_s: float) -> tuple[float, float]:
        pts = self.path
        if len(pts) == 1 or self.speed_mps <= 0.0:
            return pts[0]
        lengths = [math.dist(a, b) for a, b in itertools.pairwise(pts)]
        total = sum(lengths)
        s = max(0.0, t_s - self.start_s) * self.speed_mps
        if self.loop and total > 0.0:
            s %= 2.0 * total
            if s > total:
                s = 2.0 * total - s
        else:
            s = min(s, total)
        for (a, b), seg in zip(itertools.pairwise(pts), lengths, strict=True):
            if s <= seg and seg > 0.0:
                f = s / seg
                return a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])
            s -= seg
        return pts[-1]


class World:
    def __init__(self, obstacles: list[Obstacle], people: list[Person]) -> None:
        self.obstacles = obstacles
        self.people = people
        self._geoms = [o.geometry for o in obstacles]
        if obstacles:
            import shapely

            for g in self._geoms:
                shapely.prepare(g)

    def people_positions(self, t_s: float) -> list[tuple[float, float]]:
        return [p.position(t_s) for p in self.people]

    def clearance(
        self, cx_m: float, cy_m: float, yaw_rad: float, length_m: float, width_m: float, upto_m: float
    ) -> float:
        """Distance from the rectangular footprint to the nearest obstacle (`upto_m` if none nearer; 0 on contact)."""
        best = upto_m
        radius = 0.5 * math.hypot(length_m, width_m)
        footprint: Polygon | None = None
        for ob, geom in zip(self.obstacles, self._geoms, strict=True):
            if ob.distance_to_point(cx_m, cy_m) - radius >= best:
                continue  # cannot be nearer than what we have: skip the exact test
            if footprint is None:
                footprint = rectangle(cx_m, cy_m, yaw_rad, length_m, width_m)
            best = min(best, float(footprint.distance(geom)))
        return best
