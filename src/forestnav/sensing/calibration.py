"""Magnetometer calibration: hard-iron offset and soft-iron matrix from raw samples.

Model: a raw sample is m = S h + b, with h the true body-frame field (|h| = F everywhere
on a site), b the hard-iron offset and S the soft-iron (and scale/skew) distortion. The
calibration returns b and the correction W ~ S^-1, so that ``W (m - b)`` has norm F.

Two methods, as the thesis compares them (§4.1.3.2):

- ``lsq``: nonlinear least squares on the field magnitude, after Pang et al. (2013),
  "Calibration of three-axis fluxgate magnetometers with nonlinear least square method",
  Measurement 46(4). Minimises sum(|W (m_i - b)| - F)^2 with Levenberg-Marquardt.
- ``ellipsoid``: algebraic (linear) least-squares fit of the quadric that the raw samples
  lie on, with the ellipsoid-specific constraint of Li & Griffiths (2004), "Least squares
  ellipsoid specific fitting", GMAP; the thesis's second method follows Kuncar et al.
  (2016), whose fit is of this algebraic kind. b is the quadric's centre and W the
  symmetric square root of its (normalised) matrix.

A magnitude-only calibration cannot see a rotation of W (|R W x| = |W x|), so both return
the symmetric representative of W; physical soft iron is symmetric, so this is the one
to compare with a known distortion.

A tractor cannot roll over, so field data cover only a band of the ellipsoid (full turns
in yaw, a few degrees of roll and pitch). ``mirror_points`` reflects the samples through
the centre of a first fit, which is what the thesis does to "complete the dataset": an
ellipsoid is centrally symmetric, so the reflected points lie on it too. It adds no
information about the centre, but it keeps the algebraic fit an ellipsoid (instead of a
hyperboloid) on one-sided data.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import ArrayLike, NDArray

from forestnav.core.errors import CalibrationError, ConfigError
from forestnav.core.inputs import read_input_text

METHODS = ("lsq", "ellipsoid")
MIN_POINTS = 12  # 9 identifiable parameters, plus margin so the fit is overdetermined
COPLANAR_RATIO = 0.05  # smallest / largest spread of the samples below this -> "coplanar"
COVERAGE_CELLS = 100  # equal-area cells on the unit sphere for the coverage figure
MAX_SAMPLE_UT = 1e4  # 10 mT: past any magnetometer's range, so not a reading in microtesla (nanotesla, say)
EARTH_FIELD_UT = (15.0, 100.0)  # the Earth's field is ~22-67 uT; outside this band the units are likely wrong
UNIT_GUESSES = (("gauss", 100.0), ("milligauss", 0.1), ("nanotesla", 0.001))  # name, microtesla per unit

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class MagCalibration:
    """Result of a calibration: ``calibrated = soft_iron @ (raw - hard_iron)``, in microtesla."""

    hard_iron_ut: tuple[float, float, float]
    soft_iron: tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]
    field_norm_ut: float  # |calibrated| the fit aims at
    method: str = "lsq"
    residual_rms_ut: float = math.nan  # RMS of |calibrated| - field_norm over the (unmirrored) samples
    residual_rms_rel: float = math.nan  # the same, divided by field_norm
    coverage: float = math.nan  # fraction of COVERAGE_CELLS sphere cells hit by the unmirrored samples
    n_points: int = 0
    mirrored: bool = False
    extras: dict[str, float] = field(default_factory=dict)

    @property
    def offset(self) -> FloatArray:
        return np.asarray(self.hard_iron_ut, dtype=float)

    @property
    def matrix(self) -> FloatArray:
        return np.asarray(self.soft_iron, dtype=float)

    def apply(self, raw_ut: ArrayLike) -> FloatArray:
        """Calibrate one sample (3,) or many (N, 3)."""
        m = np.asarray(raw_ut, dtype=float)
        return (m - self.offset) @ self.matrix.T

    def apply_xyz(self, x: float, y: float, z: float) -> tuple[float, float, float]:
        """`apply` for one sample in plain floats: per-sample callers pay numpy's call overhead, not the math."""
        bx, by, bz = self.hard_iron_ut
        dx, dy, dz = x - bx, y - by, z - bz
        (w00, w01, w02), (w10, w11, w12), (w20, w21, w22) = self.soft_iron
        return (
            w00 * dx + w01 * dy + w02 * dz,
            w10 * dx + w11 * dy + w12 * dz,
            w20 * dx + w21 * dy + w22 * dz,
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "method": self.method,
            "hard_iron": [float(v) for v in self.hard_iron_ut],
            "soft_iron": [[float(v) for v in row] for row in self.soft_iron],
            "field_norm_ut": float(self.field_norm_ut),
            "residual_rms": float(self.residual_rms_ut),
            "residual_rms_rel": float(self.residual_rms_rel),
            "coverage": float(self.coverage),
            "n_points": int(self.n_points),
            "mirrored": bool(self.mirrored),
            **{k: float(v) for k, v in self.extras.items()},
        }


IDENTITY_CALIBRATION = MagCalibration(
    hard_iron_ut=(0.0, 0.0, 0.0),
    soft_iron=((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
    field_norm_ut=math.nan,
    method="identity",
)


# ---------------------------------------------------------------------------- input checks


def check_points(points_ut: ArrayLike, source: str = "samples") -> FloatArray:
    """Validate an (N, 3) array of raw samples; raise CalibrationError naming the bad row."""
    try:
        pts = np.asarray(points_ut, dtype=float)
    except (TypeError, ValueError) as err:
        raise CalibrationError(f"{source}: not numeric: {err}") from None
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise CalibrationError(f"{source}: expected N x 3 samples, got shape {pts.shape}")
    bad = np.flatnonzero(~np.isfinite(pts).all(axis=1))
    if bad.size:
        raise CalibrationError(f"{source}: row {int(bad[0])}: NaN or infinite value ({bad.size} such rows)")
    big = np.flatnonzero(np.abs(pts).max(axis=1) > MAX_SAMPLE_UT)  # max |component|: squaring 1e201 overflows
    if big.size:
        i = int(big[0])
        raise CalibrationError(f"{source}: row {i}: {implausible_sample(float(np.abs(pts[i]).max()))}")
    if pts.shape[0] < MIN_POINTS:
        raise CalibrationError(f"{source}: too few points: {pts.shape[0]} (need at least {MIN_POINTS})")
    spread = np.linalg.svd(pts - pts.mean(axis=0), compute_uv=False)
    if spread[0] <= 0.0 or spread[2] / spread[0] < COPLANAR_RATIO:
        ratio = 0.0 if spread[0] <= 0.0 else spread[2] / spread[0]
        raise CalibrationError(
            f"{source}: points are coplanar (thickness {100 * ratio:.1f} % of extent, need "
            f"{100 * COPLANAR_RATIO:.0f} %): tilt the sensor while turning"
        )
    return pts


def implausible_sample(component_ut: float) -> str:
    """Why a sample with a component of `component_ut` is refused (one line, for the row's error)."""
    return (
        f"a component of {component_ut:.3g} uT is not a magnetometer reading in microtesla "
        f"(|m| > {MAX_SAMPLE_UT:g} uT; values in nanotesla? divide them by 1000)"
    )


def sample_field_norm_ut(cal: MagCalibration) -> float:
    """The field norm in the samples' own scale: the fitted norm with W's overall gain taken out (det W = 1)."""
    det = abs(float(np.linalg.det(cal.matrix)))
    return float(cal.field_norm_ut) / det ** (1.0 / 3.0) if det > 0.0 else math.nan


def field_norm_warning(norm_ut: float, what: str = "fitted field norm", was: str = "were the samples") -> str | None:
    """None for a norm the Earth can have; else one line naming the likely unit mistake.

    The geomagnetic field's intensity is ~22-67 uT over the Earth's surface (WMM2020 report,
    Chulliat et al. 2020); a norm well outside it is a unit slip or iron next to the sensor.
    """
    lo, hi = EARTH_FIELD_UT
    if lo <= norm_ut <= hi:
        return None
    line = f"{what} {norm_ut:.3g} uT is implausible for the Earth's field (~22-67 uT)"
    for unit, ut_per_unit in UNIT_GUESSES:
        if lo <= norm_ut * ut_per_unit <= hi:
            as_ut = norm_ut * ut_per_unit
            return f"{line}: {was} in {unit}? (1 {unit} = {ut_per_unit:g} uT would give {as_ut:.3g} uT)"
    return f"{line}: check the units of mx,my,mz (microtesla), or for iron near the sensor"


# ---------------------------------------------------------------------------- pure math


def _sym_sqrt(a: FloatArray) -> FloatArray:
    """Symmetric square root of a symmetric positive-definite matrix."""
    vals, vecs = np.linalg.eigh(a)
    return (vecs * np.sqrt(vals)) @ vecs.T


def fit_quadric_ellipsoid(points_ut: FloatArray, source: str = "samples") -> tuple[FloatArray, FloatArray]:
    """Algebraic ellipsoid fit (Li & Griffiths 2004): centre b and matrix A with (m-b)^T A (m-b) = 1.

    Solves the 10-coefficient quadric under the constraint 4ac - b^2 = 1 (k = 4), which
    guarantees an ellipsoid, as a generalised eigenproblem. Points are normalised first
    (centred and scaled) so the problem is well conditioned in microtesla.
    """
    mu = points_ut.mean(axis=0)
    scale = float(np.sqrt(((points_ut - mu) ** 2).sum(axis=1).mean()))
    p = (points_ut - mu) / scale
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    d = np.column_stack([x * x, y * y, z * z, 2 * y * z, 2 * x * z, 2 * x * y, 2 * x, 2 * y, 2 * z, np.ones_like(x)])
    s = d.T @ d
    k = 4.0  # Li & Griffiths' k; 4 makes the constraint exactly "is an ellipsoid" for most shapes
    c1 = np.full((3, 3), k / 2.0 - 1.0)
    c1[np.diag_indices(3)] = -1.0
    s11, s12, s22 = s[:6, :6], s[:6, 6:], s[6:, 6:]
    c = np.zeros((6, 6))
    c[:3, :3] = c1
    c[3:, 3:] = -k * np.eye(3)
    try:
        s22_inv_s21 = np.linalg.solve(s22, s12.T)
        m = np.linalg.solve(c, s11 - s12 @ s22_inv_s21)
    except np.linalg.LinAlgError:
        raise CalibrationError(f"{source}: the quadric fit is singular (degenerate samples)") from None
    vals, vecs = np.linalg.eig(m)
    vals, vecs = np.real(vals), np.real(vecs)
    pos = np.flatnonzero(vals > 0)
    if pos.size == 0:
        raise CalibrationError(f"{source}: no ellipsoid fits the samples")
    v1 = vecs[:, pos[np.argmax(vals[pos])]]
    v2 = -s22_inv_s21 @ v1
    a, b, cc, f, g, h = v1
    quad = np.array([[a, h, g], [h, b, f], [g, f, cc]])
    lin = v2[:3]
    const = v2[3]
    centre_n = -np.linalg.solve(quad, lin)
    rhs = float(centre_n @ quad @ centre_n - const)
    amat = quad / rhs
    if np.any(np.linalg.eigvalsh(amat) <= 0):
        raise CalibrationError(f"{source}: the fitted quadric is not an ellipsoid (too little rotation?)")
    # undo the normalisation: p = (m - mu) / scale
    return centre_n * scale + mu, amat / scale**2


def _ellipsoid_to_wb(
    centre: FloatArray, amat: FloatArray, field_norm_ut: float | None
) -> tuple[FloatArray, FloatArray, float]:
    """(m-b)^T A (m-b) = 1  ->  W = F sqrt(A); F from the volume (det W = 1) when not given."""
    w_unit = _sym_sqrt(amat)  # maps the ellipsoid onto the unit sphere
    norm = float(field_norm_ut) if field_norm_ut else float(np.linalg.det(w_unit) ** (-1.0 / 3.0))
    return centre, norm * w_unit, norm


def _pack(b: FloatArray, w: FloatArray) -> FloatArray:
    return np.concatenate([b, w[np.triu_indices(3)]])


def _unpack(theta: FloatArray) -> tuple[FloatArray, FloatArray]:
    w = np.zeros((3, 3))
    w[np.triu_indices(3)] = theta[3:]
    w = w + w.T - np.diag(np.diag(w))
    return theta[:3], w


def fit_sphere(points_ut: FloatArray, source: str = "samples") -> tuple[FloatArray, float]:
    """Linear least-squares sphere |m - c| = r (|m|^2 = 2 c.m + r^2 - |c|^2): the robust first guess."""
    a = np.column_stack([2.0 * points_ut, np.ones(points_ut.shape[0])])
    sol = np.linalg.lstsq(a, (points_ut * points_ut).sum(axis=1), rcond=None)[0]
    c = sol[:3]
    r2 = float(sol[3] + c @ c)
    if not r2 > 0.0:  # also NaN
        raise CalibrationError(f"{source}: no sphere fits the samples")
    return c, math.sqrt(r2)


def fit_magnitude_lsq(
    points_ut: FloatArray,
    field_norm_ut: float,
    b0: FloatArray,
    w0: FloatArray,
    accel: FloatArray | None = None,
    source: str = "samples",
) -> tuple[FloatArray, FloatArray, float, float]:
    """Nonlinear least squares on |W (m - b)| - F (Pang et al. 2013), W symmetric, from (b0, w0).

    With accelerometer samples (body frame, same axes), adds the dot-product invariance
    W(m - b) . g_hat = F sin(dip) with the dip a free parameter (the "constant intersection
    angle" of Liu et al. 2014, Sensors 14(5)): on one-sided data from field-like rotations
    the magnitude alone leaves the vertical offset and scale weakly determined.
    Bounds keep W within a factor 2 of the first guess, which rules out the degenerate
    far-away ellipsoids that fit a narrow band of samples as well; a fit that ends on a bound
    is refused. Returns (b, W, sin_dip, 1-sigma norm of b's uncertainty in uT).
    """
    s0 = float(np.mean(np.diag(w0)))
    g_hat = None
    sin_dip0 = 0.0
    if accel is not None:
        g_hat = accel / np.linalg.norm(accel, axis=1, keepdims=True)
        sin_dip0 = float(np.clip(np.mean(np.sum(((points_ut - b0) @ w0.T) * g_hat, axis=1)) / field_norm_ut, -1, 1))

    def residuals(theta: FloatArray) -> FloatArray:
        b, w = _unpack(theta[:9])
        h = (points_ut - b) @ w.T
        r = np.linalg.norm(h, axis=1) - field_norm_ut
        if g_hat is None:
            return r
        return np.concatenate([r, np.sum(h * g_hat, axis=1) - field_norm_ut * theta[9]])

    theta0 = np.concatenate([_pack(b0, w0), [sin_dip0]]) if g_hat is not None else _pack(b0, w0)
    diag = np.array([1.0, 0.0, 0.0, 1.0, 0.0, 1.0]) > 0  # W's packed upper triangle: xx xy xz yy yz zz
    lo_w = np.where(diag, 0.5 * s0, -0.5 * s0)
    hi_w = np.where(diag, 2.0 * s0, 0.5 * s0)
    lo = np.concatenate([b0 - field_norm_ut, lo_w])
    hi = np.concatenate([b0 + field_norm_ut, hi_w])
    if g_hat is not None:
        lo, hi = np.append(lo, -1.0), np.append(hi, 1.0)
    theta0 = np.clip(theta0, lo + 1e-9 * (hi - lo), hi - 1e-9 * (hi - lo))
    from scipy.optimize import least_squares  # imported here: scipy costs a second of start-up

    sol = least_squares(residuals, theta0, method="trf", bounds=(lo, hi), x_scale="jac")
    if np.any(sol.active_mask != 0):
        raise CalibrationError(
            f"{source}: the samples do not determine the calibration (the fit ran into its bounds): rotate the "
            "sensor over more of the sphere, or supply accelerometer columns ax,ay,az"
        )
    b, w = _unpack(sol.x[:9])
    dof = max(1, sol.fun.size - sol.x.size)
    try:
        cov = np.linalg.inv(sol.jac.T @ sol.jac) * (2.0 * sol.cost / dof)
        b_std = float(np.sqrt(np.trace(cov[:3, :3])))
    except np.linalg.LinAlgError:
        b_std = math.inf
    return b, w, (float(sol.x[9]) if g_hat is not None else math.nan), b_std


def mirror_points(points_ut: FloatArray, centre_ut: ArrayLike) -> FloatArray:
    """Samples plus their reflection through ``centre_ut`` (an ellipsoid maps onto itself)."""
    c = np.asarray(centre_ut, dtype=float)
    return np.vstack([points_ut, 2.0 * c - points_ut])


def sphere_coverage(unit_vectors: ArrayLike, cells: int = COVERAGE_CELLS) -> float:
    """Fraction of ``cells`` equal-area cells of the unit sphere that hold at least one vector.

    Cells are the Voronoi regions of a Fibonacci lattice (nearest lattice point), which are
    close to equal in area.
    """
    u = np.asarray(unit_vectors, dtype=float)
    u = u / np.linalg.norm(u, axis=1, keepdims=True)
    i = np.arange(cells) + 0.5
    zc = 1.0 - 2.0 * i / cells
    rc = np.sqrt(1.0 - zc * zc)
    phi = math.pi * (1.0 + math.sqrt(5.0)) * i
    lattice = np.column_stack([rc * np.cos(phi), rc * np.sin(phi), zc])
    hit = np.unique(np.argmax(u @ lattice.T, axis=1))
    return float(hit.size) / cells


def calibrate(
    points_ut: ArrayLike,
    method: str = "lsq",
    field_norm_ut: float | None = None,
    mirror: bool | None = None,
    accel: ArrayLike | None = None,
    source: str = "samples",
) -> MagCalibration:
    """Calibrate a magnetometer from raw samples (N, 3) in microtesla.

    ``field_norm_ut``: the site's field strength (e.g. from a WMM model); when None the
    scale is chosen so that W preserves volume (det W = 1). ``mirror``: reflect the
    samples through the first guess's centre before fitting (thesis §4.1.3.2); None means
    the method's default (on for ``ellipsoid``, which needs it to stay an ellipsoid; off
    for ``lsq``, which does not need it). ``accel``: optional (N, 3) accelerometer samples
    taken with the magnetometer ones, used by ``lsq`` (dip-angle invariance).
    Raises CalibrationError for too few, coplanar, non-finite or implausibly large samples,
    naming the row, and for any numerical failure of the fit, naming ``source``.
    """
    if method not in METHODS:
        raise CalibrationError(f"unknown calibration method {method!r}; known: {', '.join(METHODS)}")
    if field_norm_ut is not None and not (0.0 < field_norm_ut <= MAX_SAMPLE_UT):  # also refuses NaN
        raise CalibrationError(
            f"{source}: the field norm must be a finite number in (0, {MAX_SAMPLE_UT:g}] uT, got {field_norm_ut!r}"
        )
    pts = check_points(points_ut, source)
    acc = None
    if accel is not None:
        acc = np.asarray(accel, dtype=float)
        if acc.shape != pts.shape:
            raise CalibrationError(f"{source}: accelerometer samples {acc.shape} do not match {pts.shape}")
        bad = np.flatnonzero(~np.isfinite(acc).all(axis=1) | (np.abs(acc).max(axis=1) <= 0.0))
        if bad.size:
            raise CalibrationError(f"{source}: row {int(bad[0])}: accelerometer sample is NaN or zero")
    # numpy's overflow warnings would be lines on stderr, and a NaN result is caught below anyway
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            return _calibrate(pts, method, field_norm_ut, mirror, acc, source)
        except (ValueError, ArithmeticError, np.linalg.LinAlgError) as err:  # scipy's and numpy's own refusals
            detail = (str(err).strip().splitlines() or [""])[0][:160]
            raise CalibrationError(
                f"{source}: the fit failed numerically ({type(err).__name__}: {detail}); check the samples"
            ) from None


def _calibrate(
    pts: FloatArray,
    method: str,
    field_norm_ut: float | None,
    mirror: bool | None,
    acc: FloatArray | None,
    source: str,
) -> MagCalibration:
    """`calibrate` on checked samples; may raise numpy/scipy errors, which the caller turns into one line."""
    do_mirror = (method == "ellipsoid") if mirror is None else mirror
    c0, r0 = fit_sphere(pts, source)
    fit_pts = mirror_points(pts, c0) if do_mirror else pts
    fit_acc = None if acc is None else (np.vstack([acc, -acc]) if do_mirror else acc)
    sin_dip = math.nan
    b_std = math.nan
    if method == "ellipsoid":
        centre, amat = fit_quadric_ellipsoid(fit_pts, source)
        b, w, norm = _ellipsoid_to_wb(centre, amat, field_norm_ut)
    else:
        norm = float(field_norm_ut) if field_norm_ut else r0
        b, w, sin_dip, b_std = fit_magnitude_lsq(fit_pts, norm, c0, np.eye(3) * (norm / r0), fit_acc, source)
        if field_norm_ut is None:
            s = float(np.linalg.det(w) ** (-1.0 / 3.0))  # same volume convention as the algebraic fit
            w, norm = w * s, norm * s
    if not (np.isfinite(b).all() and np.isfinite(w).all() and math.isfinite(norm) and norm > 0.0):
        raise CalibrationError(f"{source}: the fit gave a non-finite or zero result; check the samples")
    cal_pts = (pts - b) @ w.T
    mags = np.linalg.norm(cal_pts, axis=1)
    rms = float(np.sqrt(np.mean((mags - norm) ** 2)))
    if not math.isfinite(rms) or not (mags > 0.0).all():
        raise CalibrationError(f"{source}: the fit maps samples to a non-finite or zero field; check the samples")
    extras = {"condition_number": float(np.linalg.cond(w))}
    if not math.isnan(b_std):
        extras["hard_iron_sigma_ut"] = b_std
    if not math.isnan(sin_dip):
        extras["dip_deg"] = math.degrees(math.asin(sin_dip))
    return MagCalibration(
        hard_iron_ut=(float(b[0]), float(b[1]), float(b[2])),
        soft_iron=(
            (float(w[0, 0]), float(w[0, 1]), float(w[0, 2])),
            (float(w[1, 0]), float(w[1, 1]), float(w[1, 2])),
            (float(w[2, 0]), float(w[2, 1]), float(w[2, 2])),
        ),
        field_norm_ut=norm,
        method=method,
        residual_rms_ut=rms,
        residual_rms_rel=rms / norm,
        coverage=sphere_coverage(cal_pts),
        n_points=int(pts.shape[0]),
        mirrored=do_mirror,
        extras=extras,
    )


# ---------------------------------------------------------------------------- params.yaml


def mag_calibration_yaml(cal: MagCalibration) -> str:
    """The ``{magnetometer: {...}}`` YAML text that `load_mag_calibration` reads back."""
    return yaml.safe_dump({"magnetometer": cal.to_dict()}, sort_keys=False)


def save_mag_calibration(cal: MagCalibration, path: str | Path) -> None:
    """Write `mag_calibration_yaml` to ``path``."""
    Path(path).write_text(mag_calibration_yaml(cal), encoding="utf-8")


def mag_calibration_from_dict(data: Mapping[str, Any], source: str = "calibration") -> MagCalibration:
    """Build a MagCalibration from the ``magnetometer`` mapping (hard_iron, soft_iron, ...)."""
    try:
        hi = [float(v) for v in data["hard_iron"]]
        si = [[float(v) for v in row] for row in data["soft_iron"]]
    except KeyError as err:
        raise CalibrationError(f"{source}: missing key magnetometer.{err.args[0]}") from None
    except (TypeError, ValueError) as err:
        raise CalibrationError(f"{source}: hard_iron/soft_iron must be numbers: {err}") from None
    if len(hi) != 3 or len(si) != 3 or any(len(r) != 3 for r in si):
        raise CalibrationError(f"{source}: hard_iron must have 3 values and soft_iron 3 rows of 3")
    if not (np.isfinite(hi).all() and np.isfinite(si).all()):
        raise CalibrationError(f"{source}: hard_iron/soft_iron contain NaN or infinity")
    if abs(np.linalg.det(np.asarray(si))) < 1e-12:
        raise CalibrationError(f"{source}: soft_iron is singular")
    return MagCalibration(
        hard_iron_ut=(hi[0], hi[1], hi[2]),
        soft_iron=(
            (si[0][0], si[0][1], si[0][2]),
            (si[1][0], si[1][1], si[1][2]),
            (si[2][0], si[2][1], si[2][2]),
        ),
        field_norm_ut=float(data.get("field_norm_ut", math.nan)),
        method=str(data.get("method", "lsq")),
        residual_rms_ut=float(data.get("residual_rms", math.nan)),
        residual_rms_rel=float(data.get("residual_rms_rel", math.nan)),
        coverage=float(data.get("coverage", math.nan)),
        n_points=int(data.get("n_points", 0)),
        mirrored=bool(data.get("mirrored", False)),
    )


def load_mag_calibration(path: str | Path) -> MagCalibration:
    """Read a params.yaml written by ``forestnav calibrate-mag --out``."""
    p = Path(path)
    try:
        text = read_input_text(p)  # a FIFO or a device as params.yaml would never end
    except ConfigError as err:
        raise CalibrationError(str(err)) from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as err:  # str(err) spans lines: keep the problem and where it is
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        raise CalibrationError(f"{p}: not YAML{where}: {getattr(err, 'problem', None) or err}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("magnetometer"), dict):
        raise CalibrationError(f"{p}: expected a 'magnetometer' mapping")
    return mag_calibration_from_dict(doc["magnetometer"], str(p))
