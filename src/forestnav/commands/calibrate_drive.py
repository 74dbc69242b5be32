"""`forestnav calibrate-drive`: find the minimum and maximum track levels by ramping commands.

Two forms, exactly one per run:

- `calibrate-drive SCENARIO`: the scenario's simulated machine (its `tractor` section);
- `calibrate-drive --port URL --gnss URL --yes-the-area-is-clear`: the real machine, levels
  through the microcontroller's serial link, motion from the RTK receiver's stream.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from forestnav.core.inputs import check_out_file, count_arg, seed_arg, write_out_file

if TYPE_CHECKING:
    from forestnav.actuation.calibrate_drive import DriveBackend, DriveCalibrationResult, RampConfig

NAME = "calibrate-drive"
HELP = ("find the drive's minimum and maximum levels (thesis Table 4) by ramping commands on the simulator"
        " or, with --port and --gnss, on the machine")
CLEAR_FLAG = "--yes-the-area-is-clear"
MACHINE_ONLY = ("gnss", "gnss_format", "imu", "datum", "antenna", "imu_axes")
MAX_STEP = (130 - 40) // 3  # RampConfig ramps levels 40..130; a line through them needs at least 3 of them


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", nargs="?", help="scenario whose simulated machine to calibrate (its `tractor` section)")
    p.add_argument("--seed", type=seed_arg, default=None, help="simulator seed (default 1; simulator only)")
    p.add_argument("--step", type=count_arg(1, MAX_STEP), default=1,
                   help=f"level step of the ramps, 1..{MAX_STEP} (default 1)")
    p.add_argument("--json", action="store_true", help="print the table as one JSON line at the end")
    p.add_argument("--out", type=Path, help="write the table as a scenario `drive:` section (YAML)")
    m = p.add_argument_group("machine (instead of SCENARIO)")
    m.add_argument("--port", help="microcontroller serial port or pyserial URL (/dev/ttyACM0, socket://h:p)")
    m.add_argument("--gnss", help="RTK receiver stream: tcp://host:port, serial:///dev/X?baud=N or a device path")
    m.add_argument("--gnss-format", choices=("sbp", "nmea"), default=None, help="receiver protocol (default sbp)")
    m.add_argument("--imu", help="separate SBP stream with the IMU (needed when --gnss is NMEA, which has no gyro)")
    m.add_argument("--datum", help="LAT,LON origin of the local frame in degrees (default: the first fix)")
    m.add_argument("--antenna",
                   help="FWD,LEFT antenna lever arm in metres, body frame (default 0,0; write --antenna=-0.6,0.8)")
    m.add_argument("--imu-axes", choices=("flu", "frd"), default=None,
                   help="IMU axes as mounted: flu (x fwd, y left, z up; default) or frd (a Duro lying flat)")
    m.add_argument(CLEAR_FLAG, dest="area_clear", action="store_true",
                   help="confirm that nobody is near the machine: it drives and spins by itself")


def _pair(text: str, name: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        a, b = float(parts[0]), float(parts[1])
    except ValueError:
        from forestnav.core.errors import ConfigError

        raise ConfigError(f"{name} must be two numbers A,B, got {text!r}") from None
    return a, b


def _check_form(args: argparse.Namespace) -> None:
    from forestnav.core.errors import ConfigError

    if args.scenario is not None and args.port is not None:
        raise ConfigError("give either SCENARIO (simulator) or --port (machine), not both")
    if args.scenario is None and args.port is None:
        raise ConfigError("give SCENARIO to calibrate the simulator, or --port and --gnss for the machine")
    if args.scenario is not None:
        given = [f"--{k.replace('_', '-')}" for k in MACHINE_ONLY if getattr(args, k) is not None]
        if args.area_clear:
            given.append(CLEAR_FLAG)
        if given:
            raise ConfigError(f"{', '.join(given)} only apply to the machine form (--port); not with SCENARIO")
        return
    if args.seed is not None:
        raise ConfigError("--seed only applies to the simulator form (SCENARIO)")
    if args.gnss is None:
        raise ConfigError("--port needs --gnss URL: the motion is measured by the RTK receiver")
    if args.datum is not None:
        lat, lon = _pair(args.datum, "--datum")
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            raise ConfigError(f"--datum {args.datum!r} is not a latitude,longitude in degrees")
    if args.antenna is not None:
        _pair(args.antenna, "--antenna")
    if not args.area_clear:
        raise ConfigError(f"the machine will drive and spin by itself: clear the area, then pass {CLEAR_FLAG}")


def run(args: argparse.Namespace) -> int:
    from forestnav.actuation.calibrate_drive import RampConfig, ramp_steps
    from forestnav.core.progress import Progress, wanted

    _check_form(args)
    if args.out is not None:  # before minutes of ramping, not after them
        check_out_file(args.out)
    cfg = RampConfig(step_level=args.step)
    if args.scenario is not None:
        from forestnav.actuation.calibrate_drive import calibrate_drive
        from forestnav.sim.drive_backend import SimDriveBackend
        from forestnav.sim.scenario import load_scenario

        backend = SimDriveBackend(load_scenario(args.scenario), 1 if args.seed is None else args.seed)
        with Progress(ramp_steps(cfg), "calibrate-drive", enabled=wanted(args.json), unit="level") as bar:
            result = calibrate_drive(backend, cfg, on_level=bar.update)
    else:
        result = run_machine(args, cfg, time.monotonic, time.sleep, show_progress=wanted(args.json))
    _report(result, args)
    return 0


def ramp_duration_s(cfg: RampConfig) -> float:
    from forestnav.actuation.calibrate_drive import ramp_levels

    return 2 * (len(ramp_levels(cfg)) * cfg.hold_s + 2 * 3.0)  # two ramps, each between two 3 s rests


def run_machine(
    args: argparse.Namespace,
    cfg: RampConfig,
    clock: Callable[[], float],
    sleep: Callable[[float], None],
    show_progress: bool = False,
) -> DriveCalibrationResult:
    """Open the link and the receiver stream(s), ramp, and zero the levels on every way out."""
    from forestnav.actuation.calibrate_drive import ramp_steps
    from forestnav.actuation.link import SerialLink
    from forestnav.actuation.machine_backend import MachineBackendConfig, MachineDriveBackend
    from forestnav.core.progress import Progress
    from forestnav.drivers.nmea import NmeaParser
    from forestnav.drivers.sbp import FRD_TO_FLU, IDENTITY_AXES, SbpParser
    from forestnav.drivers.streams import StreamReader, open_source
    from forestnav.geo.frames import LocalFrame

    axes = FRD_TO_FLU if args.imu_axes == "frd" else IDENTITY_AXES
    fwd, left = _pair(args.antenna, "--antenna") if args.antenna is not None else (0.0, 0.0)
    frame = LocalFrame(*_pair(args.datum, "--datum")) if args.datum is not None else None
    with contextlib.ExitStack() as stack:
        link = stack.enter_context(SerialLink.open(args.port, clock()))
        # short read timeouts: a poll that finds nothing must not eat the control period
        gnss_parser = NmeaParser() if args.gnss_format == "nmea" else SbpParser(sensor_to_body=axes)
        streams = [StreamReader(open_source(args.gnss, timeout_s=0.002), gnss_parser)]
        stack.callback(streams[0].close)
        if args.imu is not None:
            streams.append(StreamReader(open_source(args.imu, timeout_s=0.002), SbpParser(sensor_to_body=axes)))
            stack.callback(streams[1].close)
        backend = MachineDriveBackend(link, streams, clock, sleep, frame,
                                      MachineBackendConfig(antenna_fwd_m=fwd, antenna_left_m=left))
        sys.stderr.write(f"forestnav: calibrate-drive: the machine moves by itself for about "
                         f"{ramp_duration_s(cfg):.0f} s (straight, then spinning); Ctrl-C stops it\n")
        # the bar starts after the warning line, so the two do not share a terminal line
        bar = stack.enter_context(Progress(ramp_steps(cfg), "calibrate-drive", enabled=show_progress, unit="level"))
        return calibrate_on(backend, cfg, bar.update)
    raise AssertionError("unreachable")  # ExitStack does not swallow exceptions


def calibrate_on(
    backend: DriveBackend, cfg: RampConfig, on_level: Callable[[], None] | None = None
) -> DriveCalibrationResult:
    """calibrate_drive, with the levels zeroed however it ends (done, error, Ctrl-C)."""
    from forestnav.actuation.calibrate_drive import calibrate_drive

    try:
        return calibrate_drive(backend, cfg, on_level)
    finally:
        stop = getattr(backend, "stop", None)
        if stop is not None:
            stop()


def _report(result: DriveCalibrationResult, args: argparse.Namespace) -> None:
    import yaml

    table = result.table()
    print(
        f"straight: moves from level {table['linear_min_level']} (dead band {table['linear_dead_band']}),"
        f" saturates at {table['linear_max_level']}\n"
        f"turning:  moves from level {table['angular_min_level']} (dead band {table['angular_dead_band']}),"
        f" saturates at {table['angular_max_level']}"
    )
    if args.out is not None:
        keys = ("linear_min_level", "linear_max_level", "angular_min_level", "angular_max_level")
        write_out_file(args.out, yaml.safe_dump({"drive": {k: table[k] for k in keys}}, sort_keys=False))
    if args.json:
        sys.stdout.write(json.dumps(table, sort_keys=True) + "\n")
