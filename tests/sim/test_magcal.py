"""The compass calibration chain of the simulated box: mag-samples -> calibrate-mag -> a profile's magnetometer."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from forestnav.cli import main
from forestnav.core.angles import angle_diff
from forestnav.sensing.calibration import MagCalibration, load_mag_calibration
from forestnav.sensing.heading import mag_yaw_rad
from forestnav.sim.runner import installed_mag_calibration, inverse_mag_calibration, simulate
from forestnav.sim.scenario import load_scenario
from forestnav.sim.sensors import MagConfig, MagModel

ROOT = Path(__file__).resolve().parents[2]
SQUARE = ROOT / "scenarios" / "square.yaml"
PACKAGED = ROOT / "src" / "forestnav" / "sim" / "data" / "lv600_magnetometer.yaml"


def fit(seed: int, out: Path, capsys: pytest.CaptureFixture[str]) -> Path:
    """`forestnav mag-samples SQUARE --seed N --out s.csv`, then `forestnav calibrate-mag s.csv --field-ut 44 --out`."""
    out.parent.mkdir(parents=True, exist_ok=True)
    samples = out.with_suffix(".csv")
    assert main(["mag-samples", str(SQUARE), "--seed", str(seed), "--out", str(samples)]) == 0
    assert main(["calibrate-mag", str(samples), "--field-ut", "44", "--out", str(out)]) == 0
    capsys.readouterr()
    return out


def test_the_two_commands_reproduce_the_packaged_calibration(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["mag-samples", str(SQUARE), "--seed", "0", "--out", "s.csv"]) == 0
    assert main(["calibrate-mag", "s.csv", "--field-ut", "44", "--out", "mag.yaml"]) == 0
    assert "800 samples written to s.csv" in capsys.readouterr().err
    made = yaml.safe_load((tmp_path / "mag.yaml").read_text())["magnetometer"]
    packaged = yaml.safe_load(PACKAGED.read_text())["magnetometer"]
    # to 1e-5 uT (and 1e-6 in the matrix): the fit reads back up to 2e-6 uT apart between
    # NumPy/LAPACK builds (numpy 2.4.6 with scipy 1.17.1: 1.6e-6 uT on the hard iron); the noise is 0.4 uT
    np.testing.assert_allclose(made["hard_iron"], packaged["hard_iron"], rtol=0, atol=1e-5)
    np.testing.assert_allclose(made["soft_iron"], packaged["soft_iron"], rtol=0, atol=1e-6)
    assert (made["field_norm_ut"], made["n_points"], made["method"]) == (44.0, 800, "lsq")


def test_the_simulator_installs_the_packaged_calibration_when_a_profile_names_none() -> None:
    sc = load_scenario(SQUARE)
    assert sc.profile.magnetometer is None
    installed = installed_mag_calibration(sc)
    assert installed == load_mag_calibration(PACKAGED)
    assert simulate(sc, seed=1).profile.magnetometer == installed  # type: ignore[union-attr]


def test_a_profiles_magnetometer_file_from_another_seed_drives_the_square(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The profile's own calibration (seed 1's dance, not the packaged seed 0) is the one the run uses,
    and the square is driven as well as with the packaged one.

    Bound: measured cte_mean_m 0.78 cm on seed 1 (packaged calibration: 0.77 cm; the exact inverse of
    the distortion, which no field fit reaches: 0.79 cm). The EKF's heading leads with RTK positions,
    the gyro and a compass weighted at 20 deg, so the ~1 deg error of a field fit does not show in the
    cross-track error; 1.2 cm leaves room for another fit's noise and still fails if the calibration
    were missing or wrong by tens of degrees (the line is then driven crabwise until GNSS corrects it).
    """
    fit(1, tmp_path / "cal" / "mag.yaml", capsys)
    (tmp_path / "box.yaml").write_text("name: box\nmagnetometer: cal/mag.yaml\n")
    world = yaml.safe_load(SQUARE.read_text())
    world.pop("description")
    world["machine"] = "box.yaml"
    (tmp_path / "square.yaml").write_text(yaml.safe_dump(world, sort_keys=False))
    sc = load_scenario(tmp_path / "square.yaml")
    own = load_mag_calibration(tmp_path / "cal" / "mag.yaml")
    assert sc.profile.magnetometer == own
    assert own.hard_iron_ut != load_mag_calibration(PACKAGED).hard_iron_ut
    result = simulate(sc, seed=1)
    assert result.profile is not None and result.profile.magnetometer == own
    s = result.summary
    assert (s["completed"], s["goals_reached"], s["unsafe_events"]) == (True, 4, 0)
    assert s["cte_mean_m"] < 0.012


def level_heading_errors_deg(cal: MagCalibration, roll_rad: float = 0.0) -> np.ndarray:
    """|calibrated compass heading - true yaw| over a full turn (1 deg steps), noise-free magnetometer."""
    sc = load_scenario(SQUARE)
    conv = sc.frame.convergence_rad
    quiet = dataclasses.replace(MagConfig(), white_noise_ut=0.0, pink_noise_ut=0.0)
    model = MagModel(quiet, conv, np.random.default_rng(0))
    errs = []
    for yaw in np.radians(np.arange(-180.0, 180.0, 1.0)):
        raw = model.sample(0.0, 0.05, float(yaw), roll_rad, 0.0).field_ut
        est = mag_yaw_rad(cal.apply(raw), roll_rad, 0.0, quiet.declination_rad, conv)
        errs.append(abs(angle_diff(est, float(yaw))))
    return np.degrees(np.array(errs))


@pytest.mark.parametrize(("seed", "bound_deg"), [(0, 0.8), (1, 1.2)])
def test_the_fitted_calibration_gives_a_level_heading_within_about_a_degree(
    seed: int, bound_deg: float, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """On level ground the fitted compass is within about a degree of the true yaw.

    Measured, largest error over a turn: 0.64 deg for seed 0 (the packaged file), 0.96 deg for seed 1;
    over seeds 0-19 it ranges 0.6-2.1 deg (RMS 0.36-1.13 deg), the noise of 800 samples with pink noise.
    The exact inverse of the distortion gives 0 here, so the bound measures the fit, not the geometry.

    The hard iron's z component is poorly determined: the dance tilts only +-12 deg, so the vertical
    field component barely changes and the z offset trades off against the soft-iron z scale (seed 0
    fits 14.0 uT against a true 4.0 uT, yet with |B| right). On level ground that error hardly reaches
    the heading; tilted, it leaks into the horizontal components (3.5 deg at 10 deg roll, seed 0).
    x and y are well determined (within 1 uT).
    """
    cal = load_mag_calibration(fit(seed, tmp_path / "mag.yaml", capsys))
    errs = level_heading_errors_deg(cal)
    assert errs.max() < bound_deg
    assert np.sqrt(np.mean(errs**2)) < 0.75 * bound_deg
    true_hard = MagConfig().hard_iron_ut
    assert abs(cal.hard_iron_ut[0] - true_hard[0]) < 1.0 and abs(cal.hard_iron_ut[1] - true_hard[1]) < 1.0
    assert level_heading_errors_deg(inverse_mag_calibration(load_scenario(SQUARE))).max() < 1e-6


def test_the_poorly_determined_hard_iron_z_shows_once_the_machine_tilts() -> None:
    """The packaged fit's z offset (10 uT off, see above) leaks into the heading on a 10 deg roll."""
    cal = load_mag_calibration(PACKAGED)
    assert cal.hard_iron_ut[2] - MagConfig().hard_iron_ut[2] == pytest.approx(10.0, abs=0.1)
    level, tilted = level_heading_errors_deg(cal).max(), level_heading_errors_deg(cal, math.radians(10.0)).max()
    assert level < 0.8 < 2.0 < tilted  # measured 0.64 deg level, 3.47 deg at 10 deg roll
