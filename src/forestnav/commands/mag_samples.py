"""`forestnav mag-samples`: record the magnetometer samples `calibrate-mag` fits, from the box or the simulator.

Two forms, one per run:

- `mag-samples --imu URL [--duration S] --out samples.csv`: the receiver's SBP stream (MAG_RAW with
  IMU_RAW, e.g. a Duro's); drive the machine slowly round on the spot, over uneven ground if there
  is some, for the duration. Each magnetometer sample is written with the mean accelerometer of
  the IMU samples received since the previous one (calibrate-mag's dip invariance uses it).
- `mag-samples SCENARIO [--seed N] --out samples.csv`: the scenario's simulated magnetometer during
  the simulated calibration dance (forestnav.sim.magcal).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from forestnav.core.inputs import number_arg, seed_arg

NAME = "mag-samples"
DEFAULT_DURATION_S = 120.0
MAX_DURATION_S = 3600.0  # a calibration dance takes minutes; an hour is a typo, and would hold the receiver
HELP = "record magnetometer samples for calibrate-mag: from the receiver (--imu URL) or a scenario's simulated box"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", nargs="?", help="scenario whose simulated magnetometer to sample")
    p.add_argument("--seed", type=seed_arg, help="simulator seed (default 0; simulator only)")
    p.add_argument("--imu", help="SBP stream with MAG_RAW and IMU_RAW: tcp://host:port or a serial device")
    p.add_argument(
        "--duration",
        type=number_arg(maximum=MAX_DURATION_S, positive=True),
        default=None,
        help=f"seconds to record from --imu (default {DEFAULT_DURATION_S:g}, at most {MAX_DURATION_S:g})",
    )
    p.add_argument("--imu-axes", choices=("flu", "frd"), default="flu", help="the IMU as mounted (default flu)")
    p.add_argument("--out", type=Path, required=True, help="CSV to write (t,mx,my,mz,ax,ay,az)")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from forestnav.core.errors import ConfigError
    from forestnav.core.inputs import check_out_file
    from forestnav.sim.magcal import write_samples_csv

    if args.scenario is not None and args.imu is not None:
        raise ConfigError("give either SCENARIO (the simulated box) or --imu URL (the receiver), not both")
    if args.scenario is None and args.imu is None:
        raise ConfigError("give SCENARIO to sample the simulated box, or --imu URL to record the receiver")
    if args.scenario is not None and args.duration is not None:
        raise ConfigError("--duration only applies to recording from --imu; not with SCENARIO")
    if args.imu is not None and args.seed is not None:
        raise ConfigError("--seed only applies to the simulator form (SCENARIO)")
    check_out_file(args.out)  # before minutes of recording, not after them
    if args.scenario is not None:
        from forestnav.sim.magcal import calibration_samples
        from forestnav.sim.scenario import load_scenario

        sc = load_scenario(args.scenario)
        mag_cfg = sc.world.sensors.mag
        mag, acc = calibration_samples(mag_cfg, sc.frame.convergence_rad, np.random.default_rng(args.seed or 0))
        rate = mag_cfg.rate_hz
    else:
        duration_s = DEFAULT_DURATION_S if args.duration is None else args.duration
        mag, acc, rate = _record(args.imu, duration_s, args.imu_axes)
    try:
        write_samples_csv(args.out, mag, acc, rate)
    except OSError as err:
        raise ConfigError(f"--out {args.out}: cannot write: {err.strerror or err}") from None
    sys.stderr.write(f"forestnav: mag-samples: {len(mag)} samples written to {args.out}\n")
    return 0


def _record(url: str, duration_s: float, axes_name: str) -> tuple[Any, Any, float]:
    import numpy as np

    from forestnav.core.errors import CalibrationError
    from forestnav.core.types import Imu, MagField
    from forestnav.drivers.sbp import FRD_TO_FLU, IDENTITY_AXES, SbpParser
    from forestnav.drivers.streams import StreamReader, open_source

    parser = SbpParser(sensor_to_body=FRD_TO_FLU if axes_name == "frd" else IDENTITY_AXES)
    reader = StreamReader(open_source(url, timeout_s=0.05), parser)
    mags: list[tuple[float, float, float]] = []
    accs: list[tuple[float, float, float]] = []
    pending: list[tuple[float, float, float]] = []
    t0 = time.monotonic()
    try:
        while time.monotonic() - t0 < duration_s:
            for m in reader.poll():
                if isinstance(m, Imu):
                    pending.append(m.accel_mps2)
                elif isinstance(m, MagField) and pending:
                    mags.append(m.field_ut)
                    mean = np.mean(pending, axis=0)
                    accs.append((float(mean[0]), float(mean[1]), float(mean[2])))
                    pending = []
    finally:
        reader.close()
    if len(mags) < 50:
        raise CalibrationError(
            f"{url}: only {len(mags)} magnetometer samples with accelerometer data in {duration_s:g} s"
            " (an SBP stream with MAG_RAW and IMU_RAW is needed)"
        )
    elapsed = time.monotonic() - t0
    return np.asarray(mags), np.asarray(accs), len(mags) / elapsed
