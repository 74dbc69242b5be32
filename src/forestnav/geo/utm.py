"""WGS84 <-> UTM by the 6th-order Krueger series, with the meridian convergence.

Source: C. F. F. Karney (2011), "Transverse Mercator with an accuracy of a few nanometers",
J. Geodesy 85:475-485, eqs. (7)-(11), (35) and (36); inverse of the conformal latitude by
Newton's method, eqs. (19)-(21). Within a UTM zone the series is good to well under a
micrometre; `tests/geo/test_utm.py` checks it against pyproj.

Written here rather than called through pyproj because importing pyproj costs ~0.09 s, a
seventh of the whole start-up budget of a simulated run, for a dozen lines of arithmetic.
"""

from __future__ import annotations

import cmath
import math
import sys

# WGS84
A_M = 6378137.0
F = 1.0 / 298.257223563
K0 = 0.9996
FALSE_EASTING_M = 500000.0
FALSE_NORTHING_SOUTH_M = 10000000.0

_N = F / (2.0 - F)
_E2 = F * (2.0 - F)
_E = math.sqrt(_E2)
_n2, _n3, _n4, _n5, _n6 = _N**2, _N**3, _N**4, _N**5, _N**6
# rectifying radius (eq. 14)
_A_RECT = A_M / (1.0 + _N) * (1.0 + _n2 / 4.0 + _n4 / 64.0 + _n6 / 256.0)
# conformal -> rectifying (eq. 35)
_ALPHA = (
    _N / 2 - 2 * _n2 / 3 + 5 * _n3 / 16 + 41 * _n4 / 180 - 127 * _n5 / 288 + 7891 * _n6 / 37800,
    13 * _n2 / 48 - 3 * _n3 / 5 + 557 * _n4 / 1440 + 281 * _n5 / 630 - 1983433 * _n6 / 1935360,
    61 * _n3 / 240 - 103 * _n4 / 140 + 15061 * _n5 / 26880 + 167603 * _n6 / 181440,
    49561 * _n4 / 161280 - 179 * _n5 / 168 + 6601661 * _n6 / 7257600,
    34729 * _n5 / 80640 - 3418889 * _n6 / 1995840,
    212378941 * _n6 / 319334400,
)
# rectifying -> conformal (eq. 36)
_BETA = (
    _N / 2 - 2 * _n2 / 3 + 37 * _n3 / 96 - _n4 / 360 - 81 * _n5 / 512 + 96199 * _n6 / 604800,
    _n2 / 48 + _n3 / 15 - 437 * _n4 / 1440 + 46 * _n5 / 105 - 1118711 * _n6 / 3870720,
    17 * _n3 / 480 - 37 * _n4 / 840 - 209 * _n5 / 4480 + 5569 * _n6 / 90720,
    4397 * _n4 / 161280 - 11 * _n5 / 504 - 830251 * _n6 / 7257600,
    4583 * _n5 / 161280 - 108847 * _n6 / 3991680,
    20648693 * _n6 / 638668800,
)


def utm_zone(lon_deg: float) -> int:
    return int((lon_deg + 180.0) // 6.0) % 60 + 1


def central_meridian_deg(zone: int) -> float:
    return zone * 6.0 - 183.0


def _conformal_tau(tau: float) -> float:
    """tan of the conformal latitude from tan of the geodetic latitude (eq. 7)."""
    sigma = math.sinh(_E * math.atanh(_E * tau / math.hypot(1.0, tau)))
    return tau * math.hypot(1.0, sigma) - sigma * math.hypot(1.0, tau)


_TAU_TOL = math.sqrt(sys.float_info.epsilon) / 10.0  # Newton is quadratic: after a step this small, the error is ~1e-18


def _geodetic_tau(tau_p: float) -> float:
    """Inverse of `_conformal_tau` by Newton's method (eqs. 19-21; tolerance as GeographicLib's Math::tauf)."""
    tau = tau_p / (1.0 - _E2)  # a start within ~1e-3 of the root for all latitudes
    for _ in range(5):
        tp = _conformal_tau(tau)
        d = (tau_p - tp) / math.hypot(1.0, tp) * (1.0 + (1.0 - _E2) * tau * tau) / ((1.0 - _E2) * math.hypot(1.0, tau))
        tau += d
        if abs(d) < _TAU_TOL * max(1.0, abs(tau)):
            break
    return tau


_JALPHA = tuple(j * a for j, a in enumerate(_ALPHA, start=1))


def _clenshaw_b(coeffs: tuple[float, ...], c: complex) -> tuple[complex, complex]:
    """(b1, b2) of Clenshaw's recurrence b_j = a_j + c b_(j+1) - b_(j+2), c = 2 cos(2z), 6 terms unrolled."""
    a1, a2, a3, a4, a5, a6 = coeffs
    b5 = a5 + c * a6
    b4 = a4 + c * b5 - a6
    b3 = a3 + c * b4 - b5
    b2 = a2 + c * b3 - b4
    return a1 + c * b2 - b3, b2


def _clenshaw(coeffs: tuple[float, ...], two_zeta: complex) -> complex:
    """sum_j a_j sin(j * 2z) for complex 2z (Karney 2011, sec. 6)."""
    b1, _ = _clenshaw_b(coeffs, 2.0 * cmath.cos(two_zeta))
    return b1 * cmath.sin(two_zeta)


def _clenshaw_cos(coeffs: tuple[float, ...], two_zeta: complex) -> complex:
    """sum_j a_j cos(j * 2z), the same recurrence."""
    c = 2.0 * cmath.cos(two_zeta)
    b1, b2 = _clenshaw_b(coeffs, c)
    return b1 * 0.5 * c - b2


def _forward(lat_deg: float, lon_deg: float, zone: int) -> tuple[complex, float, float, float]:
    """zeta' = xi' + i eta' (eqs. 7-8), with tau' and cos, sin of the longitude from the central meridian."""
    lam = math.remainder(math.radians(lon_deg - central_meridian_deg(zone)), 2.0 * math.pi)
    phi = math.radians(lat_deg)
    tau_p = _conformal_tau(math.tan(phi)) if abs(lat_deg) < 90.0 else math.copysign(math.inf, phi)
    cl, sl = math.cos(lam), math.sin(lam)
    return complex(math.atan2(tau_p, cl), math.asinh(sl / math.hypot(tau_p, cl))), tau_p, cl, sl


def to_utm(lat_deg: float, lon_deg: float, zone: int, south: bool) -> tuple[float, float]:
    """(easting_m, northing_m) of a point in `zone`."""
    zeta_p, _, _, _ = _forward(lat_deg, lon_deg, zone)
    zeta = zeta_p + _clenshaw(_ALPHA, 2.0 * zeta_p)  # eq. (11)
    northing = K0 * _A_RECT * zeta.real + (FALSE_NORTHING_SOUTH_M if south else 0.0)
    return FALSE_EASTING_M + K0 * _A_RECT * zeta.imag, northing


def convergence_rad(lat_deg: float, lon_deg: float, zone: int) -> float:
    """Meridian convergence: grid north's angle east of true north (eqs. 9-10 and the series' derivative)."""
    zeta_p, tau_p, cl, sl = _forward(lat_deg, lon_deg, zone)
    deriv = 1.0 + 2.0 * _clenshaw_cos(_JALPHA, 2.0 * zeta_p)  # d zeta / d zeta' = p' - i q'
    return math.atan2(tau_p * sl, math.hypot(1.0, tau_p) * cl) - math.atan2(deriv.imag, deriv.real)


def from_utm(easting_m: float, northing_m: float, zone: int, south: bool) -> tuple[float, float]:
    """(lat_deg, lon_deg) of a point in `zone`."""
    zeta = complex(
        (northing_m - (FALSE_NORTHING_SOUTH_M if south else 0.0)) / (K0 * _A_RECT),
        (easting_m - FALSE_EASTING_M) / (K0 * _A_RECT),
    )
    zeta_p = zeta - _clenshaw(_BETA, 2.0 * zeta)
    she = math.sinh(zeta_p.imag)
    cxi = math.cos(zeta_p.real)
    tau_p = math.sin(zeta_p.real) / math.hypot(she, cxi)
    lam = math.atan2(she, cxi)
    lat = math.degrees(math.atan(_geodetic_tau(tau_p)))
    lon = math.remainder(central_meridian_deg(zone) + math.degrees(lam), 360.0)  # into [-180, 180]
    return lat, lon
