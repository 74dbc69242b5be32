"""The one control loop: sources -> Navigator.step -> actuator -> sinks, on a clock it is given.

`ControlLoop.step(now_s)` is one tick. It drains every source, turns raw point clouds and camera
frames into boxes and people (the perception stage, when it has one), merges the e-stop inputs into one
`EStop`, hands the tick's measurements to the sinks (recorders), steps the navigator, sends the
levels to the actuator (zero unless the runtime is RUNNING), feeds the actuator's link health back
as an input of the next tick, and hands the Tick to the sinks. It holds no thread and reads no
clock: the simulator calls it on simulated time, `run_realtime` on a monotonic clock, a ROS timer
on ROS time.

Runtime states: BOOT -> WAITING -> READY -> RUNNING <-> PAUSED -> DONE, FAULT from any.
Only RUNNING sends non-zero levels; every other state still steps the navigator (estimation, map,
safety, records) and sends zeros, so the microcontroller's watchdog stays fed. Every transition
has a reason, kept in `transitions`.
"""

from __future__ import annotations

import enum
import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

from forestnav.core.types import Engage, EStop, GnssFix, LinkHealth, Measurement, MissionUpdate, State, TrackLevels
from forestnav.navigator import Navigator, Tick

ZERO_LEVELS = TrackLevels(0, 0)


class Source(Protocol):
    """Anything that delivers measurements: a driver, the simulated plant, ROS subscribers."""

    def poll(self, now_s: float) -> list[Measurement]:
        """Everything that arrived since the last poll (stamped on the loop's clock)."""
        ...


class Actuator(Protocol):
    def send(self, levels: TrackLevels, now_s: float) -> LinkHealth | None:
        """Apply the levels; the link's health after sending (None: no link to supervise)."""
        ...


class Perception(Protocol):
    """Raw sensor data to the navigator's inputs (forestnav.perception.stage.Perception)."""

    def process(self, now_s: float, measurements: list[Measurement], state: State | None) -> list[Measurement]: ...


class Sink(Protocol):
    def on_measurements(self, t_s: float, measurements: Sequence[Measurement]) -> None: ...

    def on_tick(self, tick: Tick) -> None: ...


EStopInput = Callable[[float], tuple[bool, bool]]  # t_s -> (pressed, reset requested)


def mission_waypoints(arg: Any) -> tuple[tuple[float, float], ...]:
    """A new mission's waypoints as finite (x, y) pairs; ValueError otherwise (an empty list too: that is cancel)."""
    try:
        points = tuple((float(x), float(y)) for x, y in arg)
    except (TypeError, ValueError):
        raise ValueError(f"a mission is a list of (x, y) waypoints, got {arg!r}") from None
    if not points:
        raise ValueError("a mission needs at least one waypoint (use cancel to end the mission)")
    if not all(math.isfinite(v) for p in points for v in p):
        raise ValueError(f"waypoints must be finite, got {points}")
    return points


class RunState(enum.Enum):
    BOOT = "boot"
    WAITING = "waiting"  # devices open; waiting for fresh inputs and the required fix
    READY = "ready"  # all good; waiting for START
    RUNNING = "running"
    PAUSED = "paused"
    DONE = "done"
    FAULT = "fault"


@dataclass(frozen=True)
class Transition:
    t_s: float
    state: RunState
    reason: str


@dataclass
class TickTiming:
    """How long each tick took and how far each started from its schedule, in seconds."""

    durations_s: list[float] = field(default_factory=list)
    jitter_s: list[float] = field(default_factory=list)  # |actual start - scheduled start|
    overruns: int = 0  # ticks that ended after the next one was due
    fix_to_command_s: list[float] = field(default_factory=list)  # a GNSS fix's arrival to its tick's command sent

    def summary(self) -> dict[str, Any]:
        def pct(values: list[float], q: float) -> float | None:
            if not values:
                return None
            v = sorted(values)
            return 1e3 * v[min(len(v) - 1, math.ceil(q / 100.0 * len(v)) - 1)]  # nearest-rank percentile

        return {
            "ticks": len(self.durations_s),
            "overruns": self.overruns,
            "tick_p50_ms": pct(self.durations_s, 50.0),
            "tick_p99_ms": pct(self.durations_s, 99.0),
            "tick_max_ms": 1e3 * max(self.durations_s) if self.durations_s else None,
            "period_jitter_p99_ms": pct(self.jitter_s, 99.0),
            "fix_to_command_p50_ms": pct(self.fix_to_command_s, 50.0),
        }


class ControlLoop:
    """One tick at a time; commands (start, pause, a new mission) may come from any thread."""

    def __init__(
        self,
        navigator: Navigator,
        *,
        sources: Sequence[Source],
        actuator: Actuator,
        sinks: Sequence[Sink] = (),
        estops: Sequence[EStopInput] = (),
        state: RunState = RunState.RUNNING,
        t0_s: float = 0.0,
        perception: Perception | None = None,
    ) -> None:
        self.navigator = navigator
        self.perception = perception
        self.sources = list(sources)
        self.actuator = actuator
        self.sinks = list(sinks)
        self.estops = list(estops)
        self.state = state
        self.transitions: list[Transition] = [Transition(t0_s, state, "start")]
        self.timing = TickTiming()
        self.last_tick: Tick | None = None
        self.last_health: LinkHealth | None = None
        self._carry: list[Measurement] = []  # inputs of the next tick (link health, engagement)
        self._engaged = navigator.engaged
        self._lock = threading.Lock()
        self._commands: list[tuple[str, Any]] = []

    # ------------------------------------------------------------------ commands (thread-safe)

    def request(self, command: str, arg: Any = None) -> None:
        """`start`, `pause`, `mission` (arg: waypoints), `cancel`: applied at the start of the next tick."""
        if command not in ("start", "pause", "mission", "cancel"):
            raise ValueError(f"unknown loop command {command!r}")
        if command == "mission":  # checked here, in the caller's thread: a bad list must not fail a tick
            arg = mission_waypoints(arg)
        with self._lock:
            self._commands.append((command, arg))

    def set_state(self, t_s: float, state: RunState, reason: str) -> None:
        if state is not self.state:
            self.state = state
            self.transitions.append(Transition(t_s, state, reason))

    def _apply_commands(self, now_s: float) -> None:
        with self._lock:
            commands, self._commands = self._commands, []
        for command, arg in commands:
            if command == "start" and self.state in (RunState.READY, RunState.PAUSED):
                self.set_state(now_s, RunState.RUNNING, "START")
            elif command == "pause" and self.state is RunState.RUNNING:
                self.set_state(now_s, RunState.PAUSED, "PAUSE")
            elif command == "mission":  # an input like any other, so a record replays it
                self._carry.append(MissionUpdate(now_s, arg))
                if self.state is RunState.DONE:
                    self.set_state(now_s, RunState.PAUSED, "new mission")
            elif command == "cancel":
                self._carry.append(MissionUpdate(now_s, ()))

    # ------------------------------------------------------------------ the tick

    def step(self, now_s: float) -> Tick:
        t_start = time.perf_counter()
        self._apply_commands(now_s)
        measurements = self._carry
        self._carry = []
        engaged = self.state is RunState.RUNNING
        if engaged is not self._engaged:
            self._engaged = engaged
            measurements.append(Engage(now_s, engaged))
        for source in self.sources:
            measurements.extend(source.poll(now_s))
        if self.perception is not None:  # with the last tick's estimate: the sensor's pose for tracking
            last = self.last_tick
            measurements = self.perception.process(now_s, measurements, last.state if last is not None else None)
        pressed = reset = False
        for estop in self.estops:
            p, r = estop(now_s)
            pressed, reset = pressed or p, reset or r
        measurements.append(EStop(now_s, pressed, reset))
        for sink in self.sinks:
            sink.on_measurements(now_s, measurements)
        tick = self.navigator.step(now_s, measurements)
        levels = tick.levels if engaged else ZERO_LEVELS
        health = self.actuator.send(levels, now_s)
        elapsed_s = time.perf_counter() - t_start
        for m in measurements:  # a fix is stamped on arrival, on the loop's clock: how long it waited for a command
            if type(m) is GnssFix:
                self.timing.fix_to_command_s.append(now_s - m.t_s + elapsed_s)
        if health is not None:
            self.last_health = health
            self._carry.append(health)  # the link's health is an input of the next tick
        self.last_tick = tick
        nav = self.navigator
        if nav.done and (engaged or nav.cancelled) and self.state not in (RunState.DONE, RunState.FAULT):
            # a cancel ends the run in PAUSED or READY too (the mission only completes while RUNNING)
            self.set_state(now_s, RunState.DONE, "mission cancelled" if nav.cancelled else "mission done")
        for sink in self.sinks:
            sink.on_tick(tick)
        self.timing.durations_s.append(time.perf_counter() - t_start)
        return tick


class Clock(Protocol):
    def now(self) -> float: ...

    def sleep_until(self, t_s: float) -> None: ...


class MonotonicClock:
    """Seconds since the clock was made, from time.monotonic (never jumps with the wall clock)."""

    def __init__(self) -> None:
        self._t0 = time.monotonic()

    def now(self) -> float:
        return time.monotonic() - self._t0

    def sleep_until(self, t_s: float) -> None:
        dt = t_s - self.now()
        if dt > 0.0:
            time.sleep(dt)


def run_realtime(
    loop: ControlLoop,
    clock: Clock,
    period_s: float,
    should_stop: Callable[[Tick], bool],
    before_tick: Callable[[float], None] | None = None,
) -> Tick | None:
    """Step the loop every `period_s` on `clock` until `should_stop(tick)`; counts overruns and jitter.

    Ticks are scheduled on a fixed grid from the first one; after an overrun the grid moves on to
    the next slot instead of firing the missed ticks back to back.
    """
    next_t = clock.now()
    tick: Tick | None = None
    while True:
        clock.sleep_until(next_t)
        now = clock.now()
        loop.timing.jitter_s.append(abs(now - next_t))
        if before_tick is not None:
            before_tick(now)
        tick = loop.step(now)
        if should_stop(tick):
            return tick
        next_t += period_s
        late_s = clock.now() - next_t
        if late_s > 0.0:
            loop.timing.overruns += 1
            next_t += math.ceil(late_s / period_s) * period_s  # the first slot not yet past
