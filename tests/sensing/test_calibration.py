"""Magnetometer calibration: recovery of known distortions, quality figures, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from forestnav.core.errors import CalibrationError
from forestnav.sensing.calibration import (
    calibrate,
    field_norm_warning,
    load_mag_calibration,
    mirror_points,
    sample_field_norm_ut,
    save_mag_calibration,
    sphere_coverage,
)

FIELD_UT = 48.0
INCLINATION_RAD = math.radians(60.0)
SOFT = np.array([[1.08, 0.04, -0.03], [0.04, 0.95, 0.02], [-0.03, 0.02, 1.02]])  # symmetric distortion
HARD_UT = np.array([12.0, -7.0, 20.0])
W_TRUE = np.linalg.inv(SOFT)


def field_like(rng: np.random.Generator, n: int = 2000, tilt_deg: float = 15.0, noise_ut: float = 0.1):
    """Full turns in yaw, roll and pitch within +-tilt: what a tractor can do. Returns (mag, accel)."""
    angles = np.column_stack([rng.uniform(-np.pi, np.pi, n), np.radians(rng.uniform(-tilt_deg, tilt_deg, (n, 2)))])
    rot = Rotation.from_euler("ZYX", angles)  # body -> ENU
    h_enu = FIELD_UT * np.array([0.0, math.cos(INCLINATION_RAD), -math.sin(INCLINATION_RAD)])
    h_body = rot.inv().apply(h_enu)
    accel = rot.inv().apply([0.0, 0.0, 9.81]) + rng.normal(0.0, 0.05, (n, 3))
    return h_body @ SOFT.T + HARD_UT + rng.normal(0.0, noise_ut, (n, 3)), accel


def full_sphere(rng: np.random.Generator, n: int = 2000, noise_ut: float = 0.3) -> np.ndarray:
    rot = Rotation.random(n, random_state=int(rng.integers(1 << 31)))
    h_body = rot.apply(FIELD_UT * np.array([0.0, math.cos(INCLINATION_RAD), -math.sin(INCLINATION_RAD)]))
    return h_body @ SOFT.T + HARD_UT + rng.normal(0.0, noise_ut, (n, 3))


def errors(cal) -> tuple[float, float]:
    hard = float(np.linalg.norm(cal.offset - HARD_UT) / FIELD_UT)
    soft = float(np.linalg.norm(cal.matrix - W_TRUE) / np.linalg.norm(W_TRUE))
    return hard, soft


def test_lsq_recovers_distortions_from_field_like_rotations_within_1_and_2_percent() -> None:
    mag, accel = field_like(np.random.default_rng(1))
    cal = calibrate(mag, "lsq", field_norm_ut=FIELD_UT, accel=accel)
    hard, soft = errors(cal)
    print(f"lsq field-like: hard {100 * hard:.3f} % of F, soft {100 * soft:.3f} % (Frobenius)")
    assert hard <= 0.01
    assert soft <= 0.02
    assert cal.residual_rms_ut == pytest.approx(0.1, rel=0.3)  # the simulated sensor noise
    assert cal.extras["dip_deg"] == pytest.approx(-60.0, abs=0.5)


def test_ellipsoid_method_is_worse_than_lsq_on_field_like_rotations() -> None:
    # the thesis's finding (Figure 49): least squares did better
    mag, accel = field_like(np.random.default_rng(1))
    lsq = errors(calibrate(mag, "lsq", field_norm_ut=FIELD_UT, accel=accel))
    for mirror in (False, True):
        ell = errors(calibrate(mag, "ellipsoid", field_norm_ut=FIELD_UT, mirror=mirror))
        print(f"ellipsoid field-like (mirror={mirror}): hard {100 * ell[0]:.3f} %, soft {100 * ell[1]:.3f} %")
        assert ell[0] > 3 * lsq[0]
        assert ell[0] > 0.02


def test_both_methods_recover_a_full_sphere_within_a_tenth_of_a_percent() -> None:
    mag = full_sphere(np.random.default_rng(2))
    for method in ("lsq", "ellipsoid"):
        cal = calibrate(mag, method, field_norm_ut=FIELD_UT, mirror=False)
        hard, soft = errors(cal)
        print(f"{method} full sphere: hard {100 * hard:.3f} %, soft {100 * soft:.3f} %")
        assert hard < 0.001
        assert soft < 0.002
        assert cal.coverage == 1.0


def test_without_field_norm_the_scale_preserves_volume() -> None:
    mag = full_sphere(np.random.default_rng(3))
    cal = calibrate(mag, "lsq")
    assert np.linalg.det(cal.matrix) == pytest.approx(1.0, abs=1e-9)
    # the shape is still right: W is the true correction up to scale
    w = cal.matrix * (np.linalg.det(W_TRUE) ** (1 / 3))
    assert np.linalg.norm(w - W_TRUE) / np.linalg.norm(W_TRUE) < 0.003


def test_magnitude_only_lsq_on_a_band_refuses_instead_of_returning_nonsense() -> None:
    mag, _ = field_like(np.random.default_rng(4), n=600)
    with pytest.raises(CalibrationError, match="do not determine"):
        calibrate(mag, "lsq", field_norm_ut=FIELD_UT, mirror=False)


def test_mirroring_reflects_through_the_centre() -> None:
    pts = np.array([[1.0, 2.0, 3.0], [0.0, 0.0, 0.0]])
    out = mirror_points(pts, [1.0, 1.0, 1.0])
    np.testing.assert_allclose(out[2:], [[1.0, 0.0, -1.0], [2.0, 2.0, 2.0]])


def test_sphere_coverage_of_a_band_and_a_sphere() -> None:
    rng = np.random.default_rng(5)
    assert sphere_coverage(rng.normal(size=(5000, 3))) == 1.0
    band = rng.normal(size=(5000, 3))
    band[:, 2] = 0.0
    assert 0.05 < sphere_coverage(band) < 0.25
    assert sphere_coverage(np.array([[0.0, 0.0, 1.0]])) == pytest.approx(0.01)


def test_calibration_maps_samples_onto_the_field_sphere() -> None:
    mag = full_sphere(np.random.default_rng(6), noise_ut=0.0)
    cal = calibrate(mag, "lsq", field_norm_ut=FIELD_UT, mirror=False)
    assert np.linalg.norm(cal.apply(mag), axis=1) == pytest.approx(np.full(len(mag), FIELD_UT), abs=1e-4)
    assert cal.residual_rms_ut < 1e-5


@pytest.mark.parametrize(
    ("points", "message"),
    [
        (np.ones((5, 3)), "too few points: 5"),
        (np.column_stack([np.cos(np.arange(50.0)), np.sin(np.arange(50.0)), np.full(50, 0.3)]), "coplanar"),
        (np.vstack([np.random.default_rng(0).normal(size=(30, 3)), [[1.0, math.nan, 0.0]]]), "row 30: NaN"),
        (np.ones((20, 2)), "N x 3"),
    ],
)
def test_bad_samples_raise_calibration_error_naming_the_problem(points: np.ndarray, message: str) -> None:
    with pytest.raises(CalibrationError, match=message):
        calibrate(points)


def test_unknown_method_is_refused() -> None:
    with pytest.raises(CalibrationError, match="unknown calibration method 'magic'"):
        calibrate(full_sphere(np.random.default_rng(7)), "magic")


def test_params_yaml_round_trip(tmp_path) -> None:
    cal = calibrate(full_sphere(np.random.default_rng(8)), "lsq", field_norm_ut=FIELD_UT)
    path = tmp_path / "params.yaml"
    save_mag_calibration(cal, path)
    back = load_mag_calibration(path)
    np.testing.assert_allclose(back.matrix, cal.matrix)
    np.testing.assert_allclose(back.offset, cal.offset)
    assert back.field_norm_ut == pytest.approx(FIELD_UT)
    assert back.method == "lsq"


def test_loading_a_broken_params_file_names_the_file(tmp_path) -> None:
    path = tmp_path / "params.yaml"
    path.write_text("magnetometer: {hard_iron: [1, 2]}\n")
    with pytest.raises(CalibrationError, match=r"params.yaml: missing key magnetometer.soft_iron"):
        load_mag_calibration(path)
    with pytest.raises(CalibrationError, match=r"absent\.yaml: file not found"):
        load_mag_calibration(tmp_path / "absent.yaml")


# ---------------------------------------------------------------------------- implausible input, numerical failure


def test_samples_far_beyond_any_magnetometer_are_refused_naming_the_row() -> None:
    pts = full_sphere(np.random.default_rng(9), n=200)
    pts[17] = [1e201, -2e201, 3e200]
    with pytest.raises(CalibrationError, match=r"log.csv: row 17: a component of 2e\+201 uT is not a magnetometer"):
        calibrate(pts, source="log.csv")
    with pytest.raises(CalibrationError, match="nanotesla"):
        calibrate(full_sphere(np.random.default_rng(9), n=200) * 1000.0)  # 48 uT read as 48000 nT


@pytest.mark.parametrize("field_ut", [-5.0, 0.0, math.nan, math.inf, 1e5])
def test_a_field_norm_that_is_not_a_finite_positive_microtesla_value_is_refused(field_ut: float) -> None:
    with pytest.raises(CalibrationError, match=r"log.csv: the field norm must be a finite number in \(0, 10000\] uT"):
        calibrate(full_sphere(np.random.default_rng(10), n=200), field_norm_ut=field_ut, source="log.csv")


def test_a_scipy_failure_in_the_fit_is_a_calibration_error_naming_the_source(monkeypatch: pytest.MonkeyPatch) -> None:
    import scipy.optimize

    def fail(*_: object, **__: object) -> None:
        raise ValueError("`x0` is infeasible.\nsecond line")

    monkeypatch.setattr(scipy.optimize, "least_squares", fail)
    with pytest.raises(CalibrationError) as exc:
        calibrate(full_sphere(np.random.default_rng(11), n=200), "lsq", source="log.csv")
    assert str(exc.value) == (
        "log.csv: the fit failed numerically (ValueError: `x0` is infeasible.); check the samples"
    )


def test_a_linalg_failure_in_the_ellipsoid_fit_is_a_calibration_error(monkeypatch: pytest.MonkeyPatch) -> None:
    import forestnav.sensing.calibration as calibration

    def singular(_: np.ndarray) -> np.ndarray:
        raise np.linalg.LinAlgError("Eigenvalues did not converge")

    monkeypatch.setattr(calibration, "_sym_sqrt", singular)
    with pytest.raises(CalibrationError, match=r"log.csv: the fit failed numerically \(LinAlgError: Eigenvalues"):
        calibrate(full_sphere(np.random.default_rng(12), n=200), "ellipsoid", source="log.csv")


def test_a_non_finite_fit_result_is_refused_not_returned(monkeypatch: pytest.MonkeyPatch) -> None:
    import forestnav.sensing.calibration as calibration

    def nan_fit(pts: np.ndarray, norm: float, b0: np.ndarray, w0: np.ndarray, *_: object) -> tuple:
        return np.array([math.nan, 0.0, 0.0]), w0, math.nan, math.nan

    monkeypatch.setattr(calibration, "fit_magnitude_lsq", nan_fit)
    with pytest.raises(CalibrationError, match=r"log\.csv: the fit gave a non-finite or zero result"):
        calibrate(full_sphere(np.random.default_rng(13), n=200), "lsq", source="log.csv")


@pytest.mark.parametrize("scale", [1e-160, 1e-300])
def test_vanishing_samples_are_refused_without_a_numpy_warning(scale: float) -> None:
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a RuntimeWarning would be extra lines on stderr
        with pytest.raises(CalibrationError, match=r"tiny\.csv: "):
            calibrate(full_sphere(np.random.default_rng(14), n=200) * scale, "lsq", source="tiny.csv")


# ---------------------------------------------------------------------------- plausibility of the field norm


@pytest.mark.parametrize(
    ("norm_ut", "fragment"),
    [
        (0.45, "were the samples in gauss? (1 gauss = 100 uT would give 45 uT)"),
        (480.0, "were the samples in milligauss? (1 milligauss = 0.1 uT would give 48 uT)"),
        (48000.0, "were the samples in nanotesla? (1 nanotesla = 0.001 uT would give 48 uT)"),
        (5.0, "check the units of mx,my,mz"),
        (140.0, "check the units of mx,my,mz"),
    ],
)
def test_an_implausible_field_norm_names_the_likely_unit(norm_ut: float, fragment: str) -> None:
    line = field_norm_warning(norm_ut)
    assert line is not None and fragment in line
    assert "implausible for the Earth's field (~22-67 uT)" in line


@pytest.mark.parametrize("norm_ut", [15.0, 22.0, 48.0, 67.0, 100.0])
def test_the_earths_field_gets_no_warning(norm_ut: float) -> None:
    assert field_norm_warning(norm_ut) is None


def test_the_samples_field_norm_does_not_depend_on_the_given_field() -> None:
    mag = full_sphere(np.random.default_rng(15), n=600, noise_ut=0.05)
    own = [sample_field_norm_ut(calibrate(mag, "lsq", field_norm_ut=f)) for f in (48.0, 96.0)]
    free = calibrate(mag, "lsq")
    # raw = S h + b: the volume-preserving norm is F det(S)^(1/3)
    expected = FIELD_UT * float(np.linalg.det(SOFT)) ** (1.0 / 3.0)
    assert own == pytest.approx([expected, expected], rel=2e-3)
    assert free.field_norm_ut == pytest.approx(expected, rel=2e-3)


@pytest.mark.timeout(10)
def test_a_fifo_as_params_yaml_is_refused_not_read(tmp_path) -> None:
    import os

    os.mkfifo(tmp_path / "params.yaml")
    with pytest.raises(CalibrationError, match=r"params\.yaml: not a regular file"):
        load_mag_calibration(tmp_path / "params.yaml")


def test_a_params_file_that_is_not_yaml_is_one_line(tmp_path) -> None:
    (tmp_path / "params.yaml").write_text("magnetometer: [unclosed\n")
    with pytest.raises(CalibrationError) as exc:
        load_mag_calibration(tmp_path / "params.yaml")
    assert "\n" not in str(exc.value) and "params.yaml: not YAML at line 2, column 1" in str(exc.value)
