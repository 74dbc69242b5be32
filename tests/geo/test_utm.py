"""forestnav's UTM series against pyproj (PROJ's own extended transverse Mercator)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pyproj import CRS, Proj, Transformer

from forestnav.geo import utm
from forestnav.geo.frames import LocalFrame, utm_epsg


def _points(rng: np.random.Generator, n: int) -> list[tuple[float, float]]:
    lat = rng.uniform(-80.0, 84.0, n)
    lon = rng.uniform(-180.0, 180.0, n)
    return list(zip(lat.tolist(), lon.tolist(), strict=True))


def test_forward_matches_pyproj_to_a_micrometre_across_all_zones() -> None:
    rng = np.random.default_rng(7)
    worst = 0.0
    for lat, lon in _points(rng, 400):
        zone, south = utm.utm_zone(lon), lat < 0.0
        fwd = Transformer.from_crs(4326, utm_epsg(lat, lon), always_xy=True)
        e_ref, n_ref = fwd.transform(lon, lat)
        e, n = utm.to_utm(lat, lon, zone, south)
        worst = max(worst, math.hypot(e - e_ref, n - n_ref))
    assert worst < 1e-6


def test_inverse_matches_pyproj_to_1e_11_degrees_within_a_zone_and_a_half() -> None:
    rng = np.random.default_rng(8)
    worst = 0.0
    for lat, lon in _points(rng, 300):
        zone, south = utm.utm_zone(lon), lat < 0.0
        epsg = utm_epsg(lat, lon)
        # up to 4.5 degrees off the central meridian: a datum near a zone edge, a mission beyond it
        lon_off = utm.central_meridian_deg(zone) + rng.uniform(-4.5, 4.5)
        e, n = Transformer.from_crs(4326, epsg, always_xy=True).transform(lon_off, lat)
        lon_ref, lat_ref = Transformer.from_crs(epsg, 4326, always_xy=True).transform(e, n)
        lat_got, lon_got = utm.from_utm(e, n, zone, south)
        worst = max(worst, abs(lat_got - lat_ref), abs(lon_got - lon_ref))
    assert worst < 1e-11


def test_meridian_convergence_matches_pyproj_factors() -> None:
    rng = np.random.default_rng(9)
    worst = 0.0
    for lat, lon in _points(rng, 200):
        factors = Proj(CRS.from_epsg(utm_epsg(lat, lon))).get_factors(lon, lat)
        gamma = utm.convergence_rad(lat, lon, utm.utm_zone(lon))
        worst = max(worst, abs(gamma - math.radians(factors.meridian_convergence)))
    assert worst < 1e-9


@pytest.mark.parametrize("lat0, lon0", [(38.7, -9.1), (-33.9, 18.4), (64.1, -21.9), (0.01, 2.99)])
def test_local_frame_round_trips_to_ten_nanometres_over_five_kilometres(lat0: float, lon0: float) -> None:
    frame = LocalFrame(lat0, lon0)
    assert frame.to_local(lat0, lon0) == (0.0, 0.0)
    for x, y in [(5000.0, 0.0), (0.0, -5000.0), (-3535.5, 3535.5), (12.345, 6.789)]:
        lat, lon = frame.to_wgs84(x, y)
        xb, yb = frame.to_local(lat, lon)
        assert math.hypot(xb - x, yb - y) < 1e-8  # a few ulps of a 4e6 m northing


def test_one_degree_of_latitude_at_the_equator_is_the_known_meridian_arc() -> None:
    # WGS84 meridian arc 0 -> 1 deg N is 110574.389 m; UTM scales it by k0 on the central meridian
    e, n = utm.to_utm(1.0, 3.0, 31, False)
    assert n == pytest.approx(0.9996 * 110574.3886, abs=1e-3)
    assert e == 500000.0
    assert utm.convergence_rad(1.0, 3.0, 31) == 0.0
