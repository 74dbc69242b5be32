"""`forestnav drive --machine M.yaml --mission MI.yaml ... --yes-the-area-is-clear`: drive the real machine."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

from forestnav.core.inputs import count_arg

NAME = "drive"
HELP = "drive a mission on the machine: its receiver, detection sources and microcontroller, from a machine profile"
CLEAR_FLAG = "--yes-the-area-is-clear"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--machine", required=True, metavar="M.yaml", help="machine profile")
    p.add_argument("--mission", required=True, metavar="MI.yaml", help="mission file")
    p.add_argument("--gnss", help="receiver stream: tcp://host:port, serial:///dev/X?baud=N or a device path")
    p.add_argument("--gnss-format", choices=("nmea", "sbp"), help="receiver protocol (overrides the profile's)")
    p.add_argument("--imu", help="a separate SBP stream with the IMU and magnetometer (an NMEA receiver has none)")
    p.add_argument("--port", help="the microcontroller's serial port (or a pyserial URL)")
    p.add_argument("--obstacles", help="LiDAR boxes source, tcp://host:port (JSON lines, docs/detections.md)")
    p.add_argument("--people", help="person detections source, tcp://host:port (JSON lines)")
    p.add_argument("--lidar", help="a VLP-16 instead of --obstacles: udp://HOST:PORT (udp://0.0.0.0:2368) or a .pcap"
                   " capture to replay; its point clouds become boxes in forestnav's perception")
    p.add_argument("--camera", help="a depth camera instead of --people: realsense:// (the first), realsense://SERIAL"
                   " (the realsense extra), or a folder of .npz frames to replay")
    p.add_argument("--person-model", metavar="FILE.onnx", type=Path,
                   help="a YOLOv5/v8 person model for the camera (ONNX Runtime) instead of OpenCV's HOG detector")
    p.add_argument("--record", type=Path, metavar="FILE.mcap", help="record the run to an MCAP file")
    p.add_argument("--dashboard", action="store_true", help="serve the live view with E-STOP, START and PAUSE")
    p.add_argument("--host", default="127.0.0.1", help="with --dashboard: address to bind (default 127.0.0.1)")
    p.add_argument(
        "--dashboard-port", type=count_arg(0, 65535), default=8765, help="with --dashboard: port (8765; 0 = any)"
    )
    p.add_argument("--autostart", action="store_true", help="start as soon as every input is ready (no START press)")
    p.add_argument("--dry-run", action="store_true", help="open no link to the microcontroller: print the levels")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON line at the end")
    p.add_argument(CLEAR_FLAG, dest="area_clear", action="store_true",
                   help="confirm that nobody is near the machine: it drives by itself")


def run(args: argparse.Namespace) -> int:
    from forestnav.config.mission import load_mission
    from forestnav.config.profile import load_profile
    from forestnav.runtime.drive import DriveOptions, DriveSession, format_summary, require_clear

    require_clear(args.area_clear, args.dry_run)
    profile = load_profile(args.machine)
    mission = load_mission(args.mission)
    if args.record is not None:
        from forestnav.core.inputs import check_out_file

        check_out_file(args.record, "--record")  # before the machine moves, not when the record opens
    keys = ("gnss", "gnss_format", "imu", "port", "obstacles", "people", "lidar", "camera")
    overrides = {k: getattr(args, k) for k in keys}
    devices = dataclasses.replace(profile.devices, **{k: v for k, v in overrides.items() if v is not None})
    profile = dataclasses.replace(profile, devices=devices)
    if args.person_model is not None:
        from forestnav.core.inputs import check_input_file

        check_input_file(args.person_model, "--person-model")
        people = dataclasses.replace(profile.perception.people, detector="onnx_yolo",
                                     model_path=str(args.person_model))
        profile = dataclasses.replace(profile, perception=dataclasses.replace(profile.perception, people=people))
        from forestnav.perception.people import DETECTORS

        DETECTORS.create("onnx_yolo", people)  # loaded and run once now: a bad model is refused before any device
    options = DriveOptions(
        dry_run=args.dry_run, autostart=args.autostart, record=args.record, dashboard=args.dashboard,
        host=args.host, port=args.dashboard_port,
    )  # fmt: skip
    session = DriveSession(profile, mission, options)
    summary = session.run()
    print(format_summary(summary))
    if args.json:
        sys.stdout.write(json.dumps(summary, sort_keys=True) + "\n")
    return 1 if summary["result"] == "fault" else 0
