"""`forestnav calibrate-mag`: output contract, params.yaml, and one-line errors with exit 2."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from forestnav.cli import main
from forestnav.commands.calibrate_mag import load_mag_calibration

SOFT = np.array([[1.06, 0.03, -0.02], [0.03, 0.96, 0.01], [-0.02, 0.01, 1.01]])
HARD = np.array([10.0, -5.0, 15.0])
F_UT = 45.0


def write_csv(path: Path, rng: np.random.Generator, n: int = 1500, tilt_deg: float = 15.0) -> None:
    angles = np.column_stack([rng.uniform(-np.pi, np.pi, n), np.radians(rng.uniform(-tilt_deg, tilt_deg, (n, 2)))])
    rot = Rotation.from_euler("ZYX", angles)
    h = rot.inv().apply(F_UT * np.array([0.0, math.cos(1.0), -math.sin(1.0)]))
    m = h @ SOFT.T + HARD + rng.normal(0, 0.1, (n, 3))
    a = rot.inv().apply([0.0, 0.0, 9.81])
    lines = ["t,mx,my,mz,ax,ay,az"] + [
        f"{0.05 * k:.2f},{m[k, 0]:.4f},{m[k, 1]:.4f},{m[k, 2]:.4f},{a[k, 0]:.4f},{a[k, 1]:.4f},{a[k, 2]:.4f}"
        for k in range(n)
    ]
    path.write_text("\n".join(lines) + "\n")


def test_json_output_has_the_contract_keys_and_recovers_the_distortion(tmp_path: Path, capsys) -> None:
    csv = tmp_path / "mag.csv"
    write_csv(csv, np.random.default_rng(1))
    out = tmp_path / "params.yaml"
    assert main(["calibrate-mag", str(csv), "--json", "--field-ut", str(F_UT), "--out", str(out)]) == 0
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert len(doc["hard_iron"]) == 3
    assert len(doc["soft_iron"]) == 3 and all(len(r) == 3 for r in doc["soft_iron"])
    assert doc["residual_rms"] < 0.2
    assert 0.0 < doc["coverage"] < 0.5  # field-like rotations cover a band only
    assert np.linalg.norm(np.array(doc["hard_iron"]) - HARD) / F_UT < 0.01
    w_true = np.linalg.inv(SOFT)
    assert np.linalg.norm(np.array(doc["soft_iron"]) - w_true) / np.linalg.norm(w_true) < 0.02
    cal = load_mag_calibration(out)
    np.testing.assert_allclose(cal.offset, doc["hard_iron"])


def test_text_output_and_the_ellipsoid_method(tmp_path: Path, capsys) -> None:
    csv = tmp_path / "mag.csv"
    write_csv(csv, np.random.default_rng(2), tilt_deg=90.0)
    assert main(["calibrate-mag", str(csv), "--method", "ellipsoid"]) == 0
    text = capsys.readouterr().out
    assert "method ellipsoid" in text
    assert "hard iron (uT):" in text


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "file not found"),
        ("mx,my\n1,2\n", "missing column 'mz'"),
        ("mx,my,mz\n1,2,3\n4,nan,6\n", "line 3: column my: NaN"),
        ("mx,my,mz\n1,2,3\n4,abc,6\n", "line 3: column my: not a number"),
        ("mx,my,mz\n" + "1,2,3\n" * 5, "too few points: 5"),
        ("mx,my,mz\n" + "".join(f"{math.cos(k)},{math.sin(k)},0.5\n" for k in range(40)), "coplanar"),
    ],
)
def test_bad_input_prints_one_line_and_exits_2(tmp_path: Path, capsys, content: str | None, message: str) -> None:
    csv = tmp_path / "bad.csv"
    if content is not None:
        csv.write_text(content)
    assert main(["calibrate-mag", str(csv)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert message in err[0]
    assert "bad.csv" in err[0]


@pytest.mark.parametrize(("scale", "unit"), [(0.01, "gauss"), (10.0, "milligauss")])
def test_a_field_norm_the_earth_cannot_have_is_one_warning_line_and_exit_0(
    tmp_path: Path, capsys, scale: float, unit: str
) -> None:
    rng = np.random.default_rng(3)
    csv = tmp_path / "mag.csv"
    write_csv(csv, rng, tilt_deg=90.0)
    rows = [line.split(",") for line in csv.read_text().splitlines()]
    csv.write_text(
        "\n".join(
            [",".join(rows[0])]
            + [",".join([r[0], *(repr(float(v) * scale) for v in r[1:4]), *r[4:]]) for r in rows[1:]]
        )
        + "\n"
    )
    assert main(["calibrate-mag", str(csv), "--json"]) == 0
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"forestnav: warning: {csv}: "), err
    # the volume-preserving norm of SOFT-distorted 45 uT samples is 45 det(SOFT)^(1/3) = 45.4 uT
    norm_ut = F_UT * float(np.linalg.det(SOFT)) ** (1 / 3)
    assert norm_ut == pytest.approx(45.4, abs=0.05)
    assert lines[0].endswith(
        f"the samples' field norm {norm_ut * scale:.3g} uT is implausible for the Earth's field (~22-67 uT):"
        f" were the samples in {unit}? (1 {unit} = {1 / scale:g} uT would give {norm_ut:.3g} uT)"
    )
    assert json.loads(out)["field_norm_ut"] == pytest.approx(norm_ut * scale, rel=1e-3)


def test_earth_like_samples_get_no_warning_and_a_wrong_field_ut_does(tmp_path: Path, capsys) -> None:
    csv = tmp_path / "mag.csv"
    write_csv(csv, np.random.default_rng(4), tilt_deg=90.0)
    assert main(["calibrate-mag", str(csv)]) == 0
    assert capsys.readouterr().err == ""
    assert main(["calibrate-mag", str(csv), "--field-ut", "450", "--json"]) == 0
    out, err = capsys.readouterr()
    assert err.strip().splitlines() == [
        f"forestnav: warning: {csv}: --field-ut 450 uT is implausible for the Earth's field (~22-67 uT):"
        " was it given in milligauss? (1 milligauss = 0.1 uT would give 45 uT)"
    ]
    assert json.loads(out)["field_norm_ut"] == pytest.approx(450.0)


def test_line_numbers_count_comments_and_blank_lines(tmp_path: Path, capsys) -> None:
    csv = tmp_path / "bad.csv"
    csv.write_text("# logged on the tractor\nmx,my,mz\n\n1,2,3\n# a pause\n4,5,x\n")
    assert main(["calibrate-mag", str(csv)]) == 2
    assert capsys.readouterr().err.strip() == f"forestnav: error: {csv}: line 6: column mz: not a number: 'x'"
