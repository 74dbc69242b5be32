"""WGS84 <-> UTM <-> local frame.

The local frame is the UTM grid shifted so that the datum is the origin: x along grid
east, y along grid north, as the thesis did with utm_odometry_node. Grid north differs
from true north by the meridian convergence (under 3 degrees inside a zone); the heading
layer corrects for it with `convergence_rad`. The projection is `forestnav.geo.utm`
(Karney's series, checked against pyproj in the tests).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

from forestnav.geo import utm


def utm_epsg(lat_deg: float, lon_deg: float) -> int:
    """EPSG code of the WGS84 UTM zone that contains (lat, lon)."""
    return (32600 if lat_deg >= 0.0 else 32700) + utm.utm_zone(lon_deg)


@dataclass(frozen=True)
class LocalFrame:
    """A local planar frame about a WGS84 datum, in the datum's UTM zone."""

    lat0_deg: float
    lon0_deg: float

    @cached_property
    def epsg(self) -> int:
        return utm_epsg(self.lat0_deg, self.lon0_deg)

    @cached_property
    def _zone(self) -> tuple[int, bool]:
        return utm.utm_zone(self.lon0_deg), self.lat0_deg < 0.0

    @cached_property
    def origin_utm(self) -> tuple[float, float]:
        return utm.to_utm(self.lat0_deg, self.lon0_deg, *self._zone)

    @cached_property
    def convergence_rad(self) -> float:
        """Meridian convergence at the datum: angle from true north to grid north (positive east)."""
        return utm.convergence_rad(self.lat0_deg, self.lon0_deg, self._zone[0])

    def to_utm(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        return utm.to_utm(lat_deg, lon_deg, *self._zone)

    def to_local(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        e, n = utm.to_utm(lat_deg, lon_deg, *self._zone)
        e0, n0 = self.origin_utm
        return e - e0, n - n0

    def to_wgs84(self, x_m: float, y_m: float) -> tuple[float, float]:
        """Local (x, y) back to (lat_deg, lon_deg)."""
        e0, n0 = self.origin_utm
        return utm.from_utm(x_m + e0, y_m + n0, *self._zone)


def antenna_to_reference(
    x_ant_m: float, y_ant_m: float, yaw_rad: float, lever_fwd_m: float, lever_left_m: float
) -> tuple[float, float]:
    """Position of the tractor's reference point from the antenna's, given yaw and the body-frame lever arm."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return x_ant_m - (c * lever_fwd_m - s * lever_left_m), y_ant_m - (s * lever_fwd_m + c * lever_left_m)


def reference_to_antenna(
    x_m: float, y_m: float, yaw_rad: float, lever_fwd_m: float, lever_left_m: float
) -> tuple[float, float]:
    """Antenna position from the reference point's (inverse of `antenna_to_reference`)."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return x_m + (c * lever_fwd_m - s * lever_left_m), y_m + (s * lever_fwd_m + c * lever_left_m)


def magnetic_north_yaw_rad(declination_rad: float, convergence_rad: float) -> float:
    """ENU yaw, in the local (UTM grid) frame, of the horizontal Earth field.

    True north lies convergence_rad counter-clockwise of grid north; magnetic north lies
    declination_rad clockwise (east) of true north.
    """
    return math.pi / 2.0 + convergence_rad - declination_rad
