"""`forestnav gnss`: the summary of every real recording agrees with the drivers' tests and with gpsd."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from collections import Counter
from pathlib import Path
from typing import Any

import pytest

from forestnav.cli import main
from forestnav.core.types import FixMode, GnssFix, GnssHeading
from forestnav.sim import receiver as rx

HEADING_LOGS = Path(__file__).resolve().parents[1] / "data" / "gnss" / "nmea"
GPSD_STATUS = {1: "single", 2: "dgps", 3: "rtk_fixed", 4: "rtk_float"}  # TPV status; absent means 1
SBP_FLAGS = {1: "single", 2: "dgps", 3: "rtk_float", 4: "rtk_fixed", 6: "dgps"}


def gnss_json(capsys: pytest.CaptureFixture[str], path: Path, fmt: str) -> tuple[dict[str, Any], list[str]]:
    assert main(["gnss", str(path), "--format", fmt, "--json"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    return json.loads(lines[-1]), lines[:-1]


def bad_input(capsys: pytest.CaptureFixture[str], *argv: str) -> str:
    assert main(["gnss", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


def gpsd_by_mode(chk: Path) -> dict[str, int]:
    """gpsd's fixes per epoch (one TPV per reported time), counted by status."""
    status: dict[str, int] = {}
    for line in chk.read_text().splitlines():
        if line.startswith("{") and '"class":"TPV"' in line:
            tpv = json.loads(line)
            if "lat" in tpv and "time" in tpv:
                status[tpv["time"]] = tpv.get("status", 1)
    return dict(Counter(GPSD_STATUS[s] for s in status.values()))


def gpsd_heading_epochs(chk: Path) -> int:
    """Echoed HDT/THS sentences that gpsd followed with an ATT heading report (repeats of one epoch count once)."""
    n, open_group = 0, False
    for line in chk.read_text().splitlines():
        if line.startswith("$") and line[3:6] in ("HDT", "THS"):
            open_group = True
        elif open_group and line.startswith("{") and '"class":"ATT"' in line and '"heading"' in line:
            n, open_group = n + 1, False
    return n


@pytest.mark.parametrize(
    ("name", "fixes", "rate_hz", "gaps"),
    [
        ("nmea-rtk", 122, 10.0, [(48509.9, 49139.8)]),  # the log skips ten minutes between DGPS and RTK fixed
        ("ublox-f9p-hpnmea", 9, 1.0, []),
        ("mt3339", 30, 1.0, []),
    ],
)
def test_nmea_logs_summarise_as_the_driver_tests_and_gpsd_count(
    capsys: pytest.CaptureFixture[str],
    data_dir: Path,
    name: str,
    fixes: int,
    rate_hz: float,
    gaps: list[tuple[float, float]],
) -> None:
    log = data_dir / "nmea" / f"{name}.log"
    s, text = gnss_json(capsys, log, "nmea")
    assert s["fixes"] == fixes == len(s["positions"])
    assert s["by_mode"] == gpsd_by_mode(log.with_suffix(".log.chk"))
    assert sum(s["by_mode"].values()) == fixes
    assert s["rate_hz"] == rate_hz
    assert [g["from_s"] for g in s["gaps"]] == pytest.approx([a for a, _ in gaps])
    assert [g["to_s"] for g in s["gaps"]] == pytest.approx([b for _, b in gaps])
    assert all(g["duration_s"] == pytest.approx(g["to_s"] - g["from_s"]) for g in s["gaps"])
    assert (s["headings"], s["rejected"]) == (0, {})
    assert text[0].startswith(f"{log} (nmea, {fixes} fixes)")


def test_rtk_log_positions_are_the_drivers_fixes_in_receiver_time(
    capsys: pytest.CaptureFixture[str], data_dir: Path
) -> None:
    s, _ = gnss_json(capsys, data_dir / "nmea" / "nmea-rtk.log", "nmea")
    assert s["by_mode"] == {"rtk_fixed": 18, "dgps": 104}
    t0, lat0, lon0, mode0 = s["positions"][0]
    assert t0 == pytest.approx(13 * 3600 + 28 * 60 + 19.6)  # $GNGGA,132819.60
    assert (lat0, lon0, mode0) == pytest.approx((41 + 34.49795459 / 60, -(93 + 45.03431408 / 60), "dgps"))
    assert s["positions"][-1][3] == "rtk_fixed"


def test_sbp_recordings_summarise_as_the_driver_tests_count(capsys: pytest.CaptureFixture[str], data_dir: Path) -> None:
    s, text = gnss_json(capsys, data_dir / "sbp" / "roundtrip.sbp", "sbp")
    ref = [json.loads(line) for line in (data_dir / "sbp" / "roundtrip.json").read_text().splitlines()]
    pos = [r for r in ref if r["msg_type"] == 0x020A]
    assert s["fixes"] == len(pos) == 466
    assert s["by_mode"] == dict(Counter(SBP_FLAGS[r["flags"] & 7] for r in pos))
    assert [p[0] for p in s["positions"]] == pytest.approx([r["tow"] / 1000.0 for r in pos])  # GPS time of week
    assert (s["imu"], s["mag"], s["rejected"], s["garbage_bytes"], s["headings"]) == (0, 0, {}, 0, 0)
    assert s["rate_hz"] == 10.0 and s["gaps"] == []

    s, text = gnss_json(capsys, data_dir / "sbp" / "filter.bin", "sbp")
    assert (s["fixes"], s["imu"], s["mag"]) == (160, 1622 - 54, 203)
    assert s["by_mode"] == {"dgps": 160}  # SBAS
    assert s["rejected"] == {"no_imu_ranges": 54}  # IMU_RAW before the first IMU_AUX
    assert s["rate_hz"] == 10.0 and s["gaps"] == []
    assert "  imu samples: 1568, magnetometer samples: 203" in text


@pytest.mark.parametrize(
    ("name", "fixes", "by_mode", "rejected"),
    [
        ("hemi", 6, {"single": 6}, {"no_heading": 211, "no_fix": 194, "no_satellites": 15}),
        ("skytraq-PX1172RH_DS", 9, {"rtk_float": 9}, {"garbage": 3}),
    ],
)
def test_heading_logs_count_the_headings_gpsd_reports(
    capsys: pytest.CaptureFixture[str], name: str, fixes: int, by_mode: dict[str, int], rejected: dict[str, int]
) -> None:
    log = HEADING_LOGS / f"{name}.log"
    s, _ = gnss_json(capsys, log, "nmea")
    chk = log.with_suffix(".log.chk")
    assert s["headings"] == gpsd_heading_epochs(chk) == {"hemi": 4, "skytraq-PX1172RH_DS": 9}[name]
    assert (s["fixes"], s["by_mode"], s["rejected"]) == (fixes, by_mode, rejected)
    assert s["by_mode"] == gpsd_by_mode(chk)


def test_gaps_are_intervals_over_one_and_a_half_median_periods(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    # 10 Hz for 20 s with epoch 50 missing (0.2 s: a gap) and epochs 100-104 missing (0.6 s), clock stepping back once
    fix = GnssFix(0.0, 40.2033, -8.4103, 100.0, FixMode.RTK_FIXED, 0.02)
    times = [36000.0 + 0.1 * k for k in range(200) if k != 50 and not 100 <= k < 105]
    data = b"".join(rx.gga(fix, t) for t in times) + rx.gga(fix, 36000.0)
    path = tmp_path / "gaps.nmea"
    path.write_bytes(data + rx.hdt(GnssHeading(0.0, 0.1, math.nan)))
    s, text = gnss_json(capsys, path, "nmea")
    assert s["fixes"] == 194 + 1 and s["rate_hz"] == 10.0
    assert [g["from_s"] for g in s["gaps"]] == pytest.approx([36004.9, 36009.9])
    assert [g["to_s"] for g in s["gaps"]] == pytest.approx([36005.1, 36010.5])
    assert [g["duration_s"] for g in s["gaps"]] == pytest.approx([0.2, 0.6])
    assert s["time_steps_back"] == 1 and s["headings"] == 1
    assert any(line.startswith("  gaps (> 1.5 median periods): 2: 36004.90 -> 36005.10 s (0.20 s)") for line in text)


def test_missing_directory_unknown_format_and_nothing_decoded_are_one_line_errors(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, data_dir: Path
) -> None:
    assert "nope.log: no such file" in bad_input(capsys, str(tmp_path / "nope.log"), "--format", "nmea")
    assert f"{tmp_path}: is a directory, not a regular file" in bad_input(capsys, str(tmp_path), "--format", "sbp")
    rtk = data_dir / "nmea" / "nmea-rtk.log"
    err = bad_input(capsys, str(rtk), "--format", "gpx")
    assert "nmea-rtk.log: unknown format 'gpx'; known: nmea, sbp" in err
    err = bad_input(capsys, str(rtk), "--format", "sbp")  # NMEA text holds no SBP frame
    assert "nmea-rtk.log: no SBP position, IMU or magnetometer message in 22367 bytes" in err
    err = bad_input(capsys, str(data_dir / "sbp" / "filter.bin"), "--format", "nmea")
    assert "filter.bin: no NMEA fix or heading in 388946 bytes (rejected: garbage" in err
    empty = tmp_path / "empty.sbp"
    empty.write_bytes(b"")
    assert "empty.sbp: no SBP position, IMU or magnetometer message in 0 bytes" in bad_input(
        capsys, str(empty), "--format", "sbp"
    )


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_a_fifo_and_a_device_are_refused_without_blocking(tmp_path: Path) -> None:
    fifo = tmp_path / "gnss.fifo"
    os.mkfifo(fifo)
    for path, what in (
        (fifo, "is a FIFO, not a regular file"),
        (Path("/dev/zero"), "is a character device, not a regular file"),
    ):
        proc = subprocess.run(
            [sys.executable, "-m", "forestnav.cli", "gnss", str(path), "--format", "nmea", "--json"],
            capture_output=True,
            text=True,
            timeout=60,  # a blocking open or an endless read would hit this instead of returning
        )
        assert proc.returncode == 2
        assert proc.stdout == ""
        assert proc.stderr.strip() == f"forestnav: error: {path}: {what}; record the stream to a file first"
