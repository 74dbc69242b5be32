"""`forestnav drive`: the real machine, from a machine profile and a mission, on a monotonic clock.

BOOT opens every device (a missing device or a wrong URL ends the run here, nothing moved);
WAITING steps the loop with zero levels until every input is fresh and the fix is the one the
profile requires (or `startup.wait_timeout_s` passes: an error naming what was missing, nothing
moved); READY waits for START (the dashboard's button, or `--autostart`); RUNNING drives the
mission, PAUSED holds it; DONE, Ctrl-C, SIGTERM or a device gone for good (FAULT) end it. However
it ends, the levels are zeroed and sent, the link is closed, the record is finished and a summary
is printed.
"""

from __future__ import annotations

import math
import signal
import sys
import threading
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any, TextIO

from forestnav.assembly import assemble, build_perception
from forestnav.config.mission import MissionPlan
from forestnav.config.profile import MachineProfile
from forestnav.core.errors import ConfigError, ForestnavError
from forestnav.core.types import FixMode, Measurement
from forestnav.loop import ControlLoop, MonotonicClock, RunState, run_realtime
from forestnav.metrics import StopCounter, holds_forward
from forestnav.navigator import Navigator, Tick
from forestnav.runtime.actuators import DryRunActuator, LinkActuator
from forestnav.runtime.sources import DeviceSource, counters_dict
from forestnav.safety.supervisor import Action

MAX_EVENTS = 200  # stop and state events kept for the summary


class StartupError(ForestnavError):
    """The machine cannot start: a device, the profile or the inputs are not as needed. Nothing moved."""


@dataclass(frozen=True)
class DriveOptions:
    dry_run: bool = False  # no link to the microcontroller: the levels are printed and recorded
    autostart: bool = False  # start once READY, without waiting for the dashboard's START
    record: Path | None = None
    dashboard: bool = False
    host: str = "127.0.0.1"
    port: int = 8765


def check_devices(profile: MachineProfile, dry_run: bool) -> None:
    d = profile.devices
    missing = ["devices.gnss (--gnss)"] if not d.gnss else []
    if not (d.obstacles or d.lidar):
        missing.append("devices.obstacles or devices.lidar (--obstacles, --lidar)")
    if not (d.people or d.camera):
        missing.append("devices.people or devices.camera (--people, --camera)")
    for key, a, b in (("obstacles", d.obstacles, d.lidar), ("people", d.people, d.camera)):
        if a and b:
            other = "lidar" if key == "obstacles" else "camera"
            raise StartupError(f"{profile.source}: devices.{key} and devices.{other} both set: give one source"
                               f" of {key}")
    if d.lidar:
        lidar_endpoint(d.lidar)  # a mistyped URL is refused before any other device opens
    if d.camera:
        camera_endpoint(d.camera)
    if not dry_run and not d.port:
        missing.append("devices.port (--port)")
    if missing:
        raise StartupError(
            f"{profile.source}: {', '.join(missing)} not set: the machine may not move without its receiver, "
            "obstacle and person sources and, unless --dry-run, the microcontroller's port"
        )


def readiness(nav: Navigator, tick: Tick | None, now_s: float, profile: MachineProfile, link_ok: bool) -> list[str]:
    """What keeps the machine from READY (empty when every input is fresh and the fix is good enough)."""
    if tick is None:
        return ["no tick yet"]
    s, cfg = tick.state, profile.safety
    out = []
    required = FixMode.from_name(profile.startup.required_fix)
    if s.last_fix_t_s is None:
        out.append("no GNSS fix yet")
    elif now_s - s.last_fix_t_s > cfg.gnss_timeout_s:
        out.append(f"no GNSS fix for {now_s - s.last_fix_t_s:.1f} s")
    elif s.fix_mode < required:
        out.append(f"GNSS fix is {s.fix_mode.label}, the machine starts on {required.label}")
    if s.last_heading_t_s is None:
        out.append("no heading yet (magnetometer or dual-antenna receiver)")
    elif now_s - s.last_heading_t_s > cfg.heading_timeout_s:
        out.append(f"no heading for {now_s - s.last_heading_t_s:.1f} s")
    for name, last, limit in (("obstacle", nav.last_obstacles_t_s, cfg.obstacles_timeout_s),
                              ("person-detector", nav.last_people_t_s, cfg.people_timeout_s)):
        if last is None:
            out.append(f"no {name} message yet")
        elif now_s - last > limit:
            out.append(f"no {name} message for {now_s - last:.1f} s")
    if not s.valid and not out:
        out.append("the estimate is not valid yet")
    if not link_ok:
        out.append("the microcontroller does not answer")
    return out


@dataclass
class StopLog:
    """Counts stops while RUNNING (as the simulator's summary does) and keeps the first events."""

    loop: ControlLoop | None = None
    counter: StopCounter = field(default_factory=StopCounter)
    events: list[dict[str, Any]] = field(default_factory=list)

    @property
    def stops(self) -> Counter[str]:
        return self.counter.stops

    def on_measurements(self, t_s: float, measurements: Sequence[Measurement]) -> None:
        pass

    def on_tick(self, tick: Tick) -> None:
        assert self.loop is not None
        stopping = tick.action is Action.STOP or holds_forward(tick.action, tick.cmd, tick.wanted)
        stopped = tick.reason if stopping and self.loop.state is RunState.RUNNING else None
        if not self.counter.update(stopped) or len(self.events) >= MAX_EVENTS:
            return
        assert stopped is not None
        nav, s, t = self.loop.navigator, tick.state, tick.t_s
        self.events.append({
            "t_s": round(t, 3), "stop": stopped.value,
            "gnss_age_s": _age(t, s.last_fix_t_s), "heading_age_s": _age(t, s.last_heading_t_s),
            "obstacles_age_s": _age(t, nav.last_obstacles_t_s), "people_age_s": _age(t, nav.last_people_t_s),
        })  # fmt: skip


class _RecordSink:
    """Every input and every decision to the MCAP record (replayable with `forestnav replay`)."""

    def __init__(self, recorder: Any) -> None:
        self.recorder = recorder

    def on_measurements(self, t_s: float, measurements: Sequence[Measurement]) -> None:
        self.recorder.measurements(t_s, measurements)

    def on_tick(self, tick: Tick) -> None:
        self.recorder.tick(tick)


class _DashboardSink:
    """Feeds the live view: the estimate (there is no truth on the machine) and the runtime state."""

    def __init__(self, dash: Any, session: DriveSession) -> None:
        self.dash = dash
        self.session = session

    def on_measurements(self, t_s: float, measurements: Sequence[Measurement]) -> None:
        self.dash.on_measurements(t_s, measurements)

    def on_tick(self, tick: Tick) -> None:
        loop = self.session.loop
        assert loop is not None
        self.dash.on_tick(tick, tick.state.pose, loop.state, loop.transitions[-1].reason)


def _age(now_s: float, t_s: float | None) -> float | None:
    return None if t_s is None else round(now_s - t_s, 4)


def lidar_endpoint(url: str) -> tuple[str, str, int] | Path:
    """`devices.lidar` read without opening anything: ("udp", host, port) or the .pcap file; StartupError if neither."""
    from forestnav.drivers.velodyne import PORT

    if url.startswith("udp://"):
        host, _, port = url[len("udp://"):].rpartition(":")
        if port and (not port.isdigit() or int(port) > 65535):
            raise StartupError(f"devices.lidar: {url!r}: the port must be a number in 0..65535 (udp://0.0.0.0:2368)")
        return "udp", host or "0.0.0.0", int(port) if port else PORT
    if url.endswith(".pcap") or Path(url).is_file():
        from forestnav.core.inputs import check_input_file

        check_input_file(Path(url), "devices.lidar")
        return Path(url)
    raise StartupError(f"devices.lidar: {url!r}: expected udp://HOST:PORT or a .pcap file")


def camera_endpoint(url: str) -> tuple[str, str | None] | Path:
    """`devices.camera` read without opening anything: ("realsense", serial or None) or a folder of .npz frames."""
    if url.startswith("realsense://"):
        return "realsense", url[len("realsense://"):] or None
    if Path(url).is_dir():
        return Path(url)
    raise StartupError(f"devices.camera: {url!r}: expected realsense://[SERIAL] or a folder of .npz frames")


def open_lidar(url: str, clock: Callable[[], float], d: Any) -> Any:
    """A VLP-16 source: `udp://HOST:PORT` (live) or a .pcap capture (replayed at its own pace)."""
    from forestnav.drivers.velodyne import PcapCloudSource, VelodyneUdpSource

    end = lidar_endpoint(url)
    if isinstance(end, Path):
        src: Any = PcapCloudSource(str(end), clock)
    else:
        src = VelodyneUdpSource(end[1], end[2], clock=clock, reopen_interval_s=d.reopen_interval_s,
                                lost_after_s=d.lost_after_s)
    src.open()
    return src


def open_camera(url: str, clock: Callable[[], float], d: Any) -> Any:
    """A depth camera: `realsense://[SERIAL]` (the realsense extra) or a folder of recorded .npz frames."""
    from forestnav.drivers.realsense import RealSenseSource, RecordedFramesSource

    end = camera_endpoint(url)
    if isinstance(end, Path):
        return RecordedFramesSource(str(end), clock)
    src: Any = RealSenseSource(clock, serial=end[1], reopen_interval_s=d.reopen_interval_s,
                               lost_after_s=d.lost_after_s)
    src.open()  # DriverError: no pyrealsense2 or no camera, before anything moves
    return src


class DriveSession:
    """One drive: `run()` returns the summary (and raises StartupError before anything moved)."""

    def __init__(
        self,
        profile: MachineProfile,
        mission: MissionPlan,
        options: DriveOptions,
        *,
        out: TextIO | None = None,
        log: TextIO | None = None,
        sinks: Sequence[Any] = (),
        estops: Sequence[Callable[[float], tuple[bool, bool]]] = (),
    ) -> None:
        check_devices(profile, options.dry_run)
        if not mission.has_datum:
            raise StartupError(f"{mission.source}: datum: required on the machine (the local frame's origin)")
        self.profile = profile
        self.mission = mission
        self.options = options
        self.out = out or sys.stdout
        self.log = log or sys.stderr
        self.clock = MonotonicClock()
        self.extra_sinks = list(sinks)
        self.extra_estops = list(estops)
        self.sources: list[Any] = []  # DeviceSources, and the LiDAR's and camera's own
        self.perception: Any = None
        self.actuator: LinkActuator | DryRunActuator | None = None
        self.loop: ControlLoop | None = None
        self.dashboard: Any = None
        self.recorder: Any = None
        self.result = "not started"
        self._stop = threading.Event()
        self._stop_reason = ""
        self._wait_from_s = 0.0
        self._not_ready: list[str] = []

    # ------------------------------------------------------------------ set-up

    def _open_devices(self) -> None:
        from forestnav.drivers.detections import DetectionParser
        from forestnav.drivers.nmea import NmeaParser
        from forestnav.drivers.sbp import FRD_TO_FLU, IDENTITY_AXES, SbpParser

        p, d = self.profile, self.profile.devices
        axes = FRD_TO_FLU if p.mounts.imu_axes == "frd" else IDENTITY_AXES
        now = self.clock.now
        common: dict[str, Any] = {
            "baudrate": d.baudrate, "reopen_interval_s": d.reopen_interval_s, "lost_after_s": d.lost_after_s,
        }  # fmt: skip
        assert d.gnss is not None
        gnss_parser = NmeaParser() if d.gnss_format == "nmea" else SbpParser(sensor_to_body=axes)
        specs: list[tuple[str, str, Any]] = [("gnss", d.gnss, gnss_parser)]
        if d.imu:
            specs.append(("imu", d.imu, SbpParser(sensor_to_body=axes)))
        if d.obstacles:
            specs.append(("obstacles", d.obstacles, DetectionParser("boxes")))
        if d.people:
            specs.append(("people", d.people, DetectionParser("people")))
        for name, url, parser in specs:
            src = DeviceSource(name, url, parser, now, **common)
            src.open()  # DriverError: a missing device or a wrong URL, before anything moves
            self.sources.append(src)
        if d.lidar:
            self.sources.append(open_lidar(d.lidar, now, d))
        if d.camera:
            self.sources.append(open_camera(d.camera, now, d))
        if self.options.dry_run:
            self.actuator = DryRunActuator(self.out)
        else:
            assert d.port is not None
            self.actuator = LinkActuator(d.port, now(), p.link, reopen_interval_s=d.reopen_interval_s)

    def stop(self, reason: str) -> None:
        """End the run at the next tick (signal handlers, the dashboard, tests)."""
        self._stop_reason = self._stop_reason or reason
        self._stop.set()

    # ------------------------------------------------------------------ the run

    def run(self) -> dict[str, Any]:
        handlers = self._install_signals()
        stop_log = StopLog()
        error: BaseException | None = None
        try:
            self._open_devices()
            nav = assemble(self.profile, self.mission)
            assert self.actuator is not None
            sinks: list[Any] = [stop_log, *self.extra_sinks]
            estops = list(self.extra_estops)
            if self.options.record is not None:
                sinks.append(self._start_recording(self.options.record))
            if self.options.dashboard:
                sinks.append(self._start_dashboard(estops))
            d = self.profile.devices
            perception = None
            if d.lidar or d.camera:
                perception = build_perception(self.profile)
                perception.warm_up(bool(d.lidar), bool(d.camera))  # compile, load the detector: before the first tick
            self.perception = perception
            self.loop = loop = ControlLoop(
                nav, sources=self.sources, actuator=self.actuator, sinks=sinks,
                estops=estops, state=RunState.WAITING, t0_s=self.clock.now(), perception=perception,
            )  # fmt: skip
            stop_log.loop = loop
            for src in self.sources:
                src.start()
            self._wait_from_s = self.clock.now()
            self.log.write(f"forestnav: drive: waiting for fresh inputs and a {self.profile.startup.required_fix}"
                           f" fix (up to {self.profile.startup.wait_timeout_s:g} s)\n")
            run_realtime(loop, self.clock, 1.0 / self.profile.control_rate_hz, self._should_stop, self._before_tick)
        except BaseException as err:
            self.result = "error" if not isinstance(err, StartupError | KeyboardInterrupt) else self.result
            error = err
            raise
        finally:
            self._finish()
            self._restore_signals(handlers)
            summary = self.summary(stop_log) if self.loop is not None else None
            if self.recorder is not None:
                try:
                    self.recorder.close(summary, error)  # a run that fails halfway still leaves its record
                except ForestnavError as err:
                    self.log.write(f"forestnav: drive: {err}\n")
            if self.dashboard is not None:
                self.dashboard.finish(summary, error)
                self.dashboard.stop()
        return self.summary(stop_log)

    def _start_recording(self, path: Path) -> Any:
        from forestnav.core.types import Pose2D
        from forestnav.record.writer import RunRecorder

        rec = self.recorder = RunRecorder(path, run_info={"scenario": self.mission.name, "source": "forestnav drive",
                                                          "machine": self.profile.name})
        rec.setup(profile=self.profile, mission=self.mission, start_xy=None)
        rec.mission(
            scenario=self.mission.name, datum=self.mission.datum, start=Pose2D(*self.mission.waypoints[0], 0.0),
            waypoints=self.mission.waypoints, person_stop_radius_m=self.profile.safety.person_stop_radius_m,
            lidar_fwd_m=self.profile.mounts.lidar.fwd_m,
        )  # fmt: skip
        return _RecordSink(rec)

    def _start_dashboard(self, estops: list[Callable[[float], tuple[bool, bool]]]) -> Any:
        from forestnav.dashboard.server import Dashboard
        from forestnav.dashboard.view import view_from_documents

        def command(kind: str) -> None:
            if self.loop is not None:
                self.loop.request(kind)

        o = self.options
        self.dashboard = dash = Dashboard(
            view_from_documents(self.profile, self.mission), host=o.host, port=o.port, speed=0.0, on_command=command
        )
        dash.start()
        self.log.write(f"forestnav: drive: dashboard {dash.url}\n")
        estops.append(dash.estop_source)
        return _DashboardSink(dash, self)

    def _before_tick(self, now_s: float) -> None:
        loop = self.loop
        assert loop is not None
        failed = [s for s in self.sources if s.failed]
        if failed:
            loop.set_state(now_s, RunState.FAULT, f"{failed[0].name} lost: {failed[0].last_error}")
            return
        if loop.state not in (RunState.WAITING, RunState.READY):
            return
        link_ok = self.options.dry_run or (loop.last_health is not None and loop.last_health.ok)
        self._not_ready = readiness(loop.navigator, loop.last_tick, now_s, self.profile, link_ok)
        if loop.state is RunState.WAITING:
            if not self._not_ready:
                loop.set_state(now_s, RunState.READY, "inputs fresh, fix " + self.profile.startup.required_fix)
                self.log.write("forestnav: drive: READY" + ("" if self.options.autostart else ": press START") + "\n")
                if self.options.autostart:
                    loop.set_state(now_s, RunState.RUNNING, "--autostart")
            elif now_s - self._wait_from_s > self.profile.startup.wait_timeout_s:
                raise StartupError(
                    f"not ready within {self.profile.startup.wait_timeout_s:g} s: {'; '.join(self._not_ready)}"
                    " (nothing moved)"
                )
        elif self._not_ready:  # READY, not started yet: an input went stale again
            loop.set_state(now_s, RunState.WAITING, "; ".join(self._not_ready))

    def _should_stop(self, tick: Tick) -> bool:
        assert self.loop is not None
        state = self.loop.state
        if state is RunState.FAULT:
            self.result = "fault"
            return True
        if state is RunState.DONE:
            self.result = "done"
            return True
        if self._stop.is_set():
            self.result = "interrupted"
            return True
        return False

    def _finish(self) -> None:
        now = self.clock.now()
        if self.actuator is not None:
            try:
                self.actuator.close(now)  # zero levels, sent, then the port closed
            except Exception as err:  # the run's own error matters more; the firmware's watchdog zeroes anyway
                self.log.write(f"forestnav: drive: closing the link: {type(err).__name__}: {err}\n")
        for src in self.sources:
            src.close()

    # ------------------------------------------------------------------ signals

    def _install_signals(self) -> dict[int, Any]:
        if threading.current_thread() is not threading.main_thread():
            return {}

        def handler(signum: int, frame: FrameType | None) -> None:
            self.stop(signal.Signals(signum).name)

        old: dict[int, Any] = {}
        for sig in (signal.SIGINT, signal.SIGTERM):
            old[sig] = signal.signal(sig, handler)
        return old

    @staticmethod
    def _restore_signals(old: dict[int, Any]) -> None:
        for sig, h in old.items():
            signal.signal(sig, h)

    # ------------------------------------------------------------------ summary

    def summary(self, stop_log: StopLog) -> dict[str, Any]:
        loop = self.loop
        assert loop is not None
        nav = loop.navigator
        timing = loop.timing.summary()
        out: dict[str, Any] = {
            "machine": self.profile.name,
            "mission": self.mission.name,
            "result": self.result,
            "goals_reached": nav.mission.goals_reached,
            "goals_total": nav.mission.goals_total,
            "completed": nav.done and not nav.cancelled,
            "stops": dict(sorted(stop_log.stops.items())),
            **timing,
            "period_s": 1.0 / self.profile.control_rate_hz,
            "dry_run": self.options.dry_run,
            "link": self.actuator.counters() if self.actuator is not None else None,
            "drivers": {s.name: counters_dict(s.counters()) for s in self.sources},
            "transitions": [
                {"t_s": round(tr.t_s, 3), "state": tr.state.value, "reason": tr.reason} for tr in loop.transitions
            ],
            "stop_events": stop_log.events,
            "notes": list(nav.notes),
        }
        if self.perception is not None:
            out["perception"] = self.perception.summary()
        if self._stop_reason:
            out["stopped_by"] = self._stop_reason
        if self._not_ready and loop.state in (RunState.WAITING, RunState.READY):
            out["not_ready"] = list(self._not_ready)  # ended before START: what was still missing
        return out


def format_summary(s: dict[str, Any]) -> str:
    def ms(v: float | None) -> str:
        return "n/a" if v is None or not math.isfinite(v) else f"{v:.2f} ms"

    lines = [
        f"drive {s['mission']} with {s['machine']}: {s['result']}" + (" (dry run)" if s["dry_run"] else ""),
        f"  goals {s['goals_reached']}/{s['goals_total']}, completed {'yes' if s['completed'] else 'no'}",
        f"  ticks {s['ticks']}, overruns {s['overruns']}, tick p50 {ms(s['tick_p50_ms'])}, p99 {ms(s['tick_p99_ms'])},"
        f" max {ms(s['tick_max_ms'])}, period jitter p99 {ms(s['period_jitter_p99_ms'])}",
    ]
    if s.get("not_ready"):
        lines.append("  not ready: " + "; ".join(s["not_ready"]))
    if s["stops"]:
        lines.append("  stops: " + ", ".join(f"{k} {v}" for k, v in s["stops"].items()))
    for name, c in s["drivers"].items():
        rej = ", ".join(f"{k} {v}" for k, v in c["rejected"].items() if v) or "none"
        lines.append(f"  {name}: {c['accepted']} accepted, rejected {rej}, reopened {c['reopens']}x")
    return "\n".join(lines)


def require_clear(area_clear: bool, dry_run: bool) -> None:
    if not dry_run and not area_clear:
        raise ConfigError(
            "the machine will drive by itself: make sure nobody is near it, then pass --yes-the-area-is-clear"
        )
