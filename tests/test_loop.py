"""The control loop: what each tick hands to whom, the runtime states and the real-time schedule.

A real navigator (from `assemble`) runs on a fake estimator whose pose the test sets, so the
supervisor's decisions are those of the real stack while the machine's position is known exactly.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import pytest

from forestnav.assembly import assemble
from forestnav.config.mission import MissionPlan
from forestnav.config.profile import MachineProfile
from forestnav.core.types import (
    Engage,
    EStop,
    FixMode,
    LinkHealth,
    Measurement,
    MissionUpdate,
    ObstacleBoxes,
    PersonDetections,
    Pose2D,
    Segment,
    State,
    TrackLevels,
    Twist,
)
from forestnav.loop import ControlLoop, RunState, TickTiming, Transition, run_realtime
from forestnav.navigator import Navigator, Tick
from forestnav.planning.mission import Phase
from forestnav.safety.supervisor import Action, StopReason

DT = 0.05  # 20 Hz
ZERO = TrackLevels(0, 0)


def t_of(k: int) -> float:
    return k * DT


class PoseEstimator:
    """Reports a valid, fresh, RTK-fixed state at the pose the test sets."""

    def __init__(self) -> None:
        self.pose = Pose2D(0.0, 0.0, 0.0)

    def reset(self) -> None:
        pass

    def update(self, now_s: float, measurements: Sequence[Measurement], last_cmd: Twist) -> State:
        return State(now_s, self.pose, 0.0, 0.0, fix_mode=FixMode.RTK_FIXED, last_fix_t_s=now_s,
                     last_heading_t_s=now_s, valid=True)


class Detections:
    """A source with the LiDAR and the person detector alive and seeing nothing."""

    def __init__(self, log: list[tuple[str, float]] | None = None) -> None:
        self.log = log

    def poll(self, now_s: float) -> list[Measurement]:
        if self.log is not None:
            self.log.append(("poll", now_s))
        return [ObstacleBoxes(now_s, ()), PersonDetections(now_s, ())]


@dataclass
class ScriptedActuator:
    """Records the levels sent; answers with the health scripted per tick time (None: no link)."""

    health: dict[float, LinkHealth] = field(default_factory=dict)
    sent: list[TrackLevels] = field(default_factory=list)

    def send(self, levels: TrackLevels, now_s: float) -> LinkHealth | None:
        self.sent.append(levels)
        return self.health.get(now_s, LinkHealth(now_s, True))


class EventLog:
    """A sink and a spy on the navigator, writing into one ordered log."""

    def __init__(self) -> None:
        self.events: list[tuple[str, float, Any]] = []

    def on_measurements(self, t_s: float, measurements: Sequence[Measurement]) -> None:
        self.events.append(("sink_measurements", t_s, list(measurements)))

    def on_tick(self, tick: Tick) -> None:
        self.events.append(("sink_tick", tick.t_s, tick))

    def spy(self, nav: Navigator) -> list[list[Measurement]]:
        """Wrap nav.step; returns the list of every tick's inputs as the navigator received them."""
        inputs: list[list[Measurement]] = []
        step = nav.step

        def spied(now_s: float, measurements: Sequence[Measurement]) -> Tick:
            inputs.append(list(measurements))
            self.events.append(("navigator", now_s, list(measurements)))
            return step(now_s, measurements)

        nav.step = spied  # type: ignore[method-assign]
        return inputs


Waypoints = tuple[tuple[float, float], ...]


def navigator(waypoints: Waypoints = ((10.0, 0.0), (10.0, 10.0))) -> tuple[Navigator, PoseEstimator]:
    nav = assemble(MachineProfile(), MissionPlan(name="loop-test", waypoints=waypoints), start_xy=(0.0, 0.0))
    est = PoseEstimator()
    nav.estimator = est
    return nav, est


def of_type(measurements: Sequence[Measurement], kind: type) -> list[Any]:
    return [m for m in measurements if isinstance(m, kind)]


# ---------------------------------------------------------------------- one tick's data flow


def test_sinks_see_the_measurements_before_the_navigator_and_the_tick_after() -> None:
    nav, _ = navigator()
    log = EventLog()
    order: list[tuple[str, float]] = []
    loop = ControlLoop(nav, sources=[Detections(order)], actuator=ScriptedActuator(), sinks=[log])
    log.spy(nav)
    ticks = [loop.step(t_of(k)) for k in range(3)]
    kinds = [e[0] for e in log.events]
    assert kinds == ["sink_measurements", "navigator", "sink_tick"] * 3
    for k in range(3):
        seen, given, tick = log.events[3 * k : 3 * k + 3]
        assert seen[1] == given[1] == t_of(k)
        assert seen[2] == given[2]  # the recorder sees exactly what the navigator is given
        assert tick[2] is ticks[k]
    assert order == [("poll", t_of(k)) for k in range(3)]  # each source polled once a tick, at the tick's time


def test_estop_inputs_are_ored_into_one_estop_appended_last() -> None:
    nav, _ = navigator()
    log = EventLog()
    inputs = log.spy(nav)
    estops = [
        lambda t: (t == t_of(2), False),  # one button, pressed at tick 2 only
        lambda t: (False, t == t_of(5)),  # the operator's reset, at tick 5
        lambda t: (t == t_of(4), False),  # another button, pressed at tick 4 only
    ]
    loop = ControlLoop(nav, sources=[Detections()], actuator=ScriptedActuator(), estops=estops)
    ticks = [loop.step(t_of(k)) for k in range(7)]
    for given in inputs:
        assert len(of_type(given, EStop)) == 1
        assert isinstance(given[-1], EStop)
    merged = [given[-1] for given in inputs if isinstance(given[-1], EStop)]
    assert len(merged) == 7
    assert [(e.pressed, e.reset) for e in merged] == [
        (False, False), (False, False), (True, False), (False, False), (True, False), (False, True), (False, False)
    ]
    assert [e.t_s for e in merged] == [t_of(k) for k in range(7)]
    # the latch holds from tick 2 to the reset at tick 5, when the button is up
    assert [tk.reason for tk in ticks] == [None, None] + [StopReason.ESTOP] * 3 + [None, None]


def test_link_health_after_tick_k_is_an_input_of_tick_k_plus_1() -> None:
    nav, _ = navigator()
    log = EventLog()
    inputs = log.spy(nav)
    cut = LinkHealth(t_of(3), False, "serial port failed: cable cut")
    actuator = ScriptedActuator(health={t_of(3): cut})
    loop = ControlLoop(nav, sources=[Detections()], actuator=actuator)
    ticks = [loop.step(t_of(k)) for k in range(6)]
    assert of_type(inputs[0], LinkHealth) == []  # nothing sent before the first tick
    for k in range(1, 6):
        (health,) = of_type(inputs[k], LinkHealth)
        assert health.t_s == t_of(k - 1)  # sent after tick k-1, delivered with tick k
    assert of_type(inputs[4], LinkHealth) == [cut]
    assert ticks[3].action is Action.GO and ticks[3].reason is None  # the tick that saw the failure happen
    assert ticks[4].action is Action.STOP and ticks[4].reason is StopReason.LINK  # latency: one tick
    assert ticks[4].levels == ZERO
    assert ticks[5].action is Action.GO  # health ok again after tick 4
    assert loop.last_health == LinkHealth(t_of(5), True)


def test_an_actuator_without_a_link_feeds_back_nothing() -> None:
    class NoLink:
        def send(self, levels: TrackLevels, now_s: float) -> LinkHealth | None:
            return None

    nav, _ = navigator()
    inputs = EventLog().spy(nav)
    loop = ControlLoop(nav, sources=[Detections()], actuator=NoLink())
    for k in range(3):
        loop.step(t_of(k))
    assert all(of_type(given, LinkHealth) == [] for given in inputs)
    assert loop.last_health is None


# ---------------------------------------------------------------------- runtime states


def test_levels_are_zero_unless_running_and_engage_is_sent_once_per_change() -> None:
    nav, _ = navigator()
    inputs = EventLog().spy(nav)
    actuator = ScriptedActuator()
    loop = ControlLoop(nav, sources=[Detections()], actuator=actuator, state=RunState.READY)
    ticks = []
    for k in range(12):
        if k == 3:
            loop.request("start")
        if k == 8:
            loop.request("pause")
        ticks.append(loop.step(t_of(k)))
    engages = [(k, e.engaged) for k, given in enumerate(inputs) for e in of_type(given, Engage)]
    assert engages == [(0, False), (3, True), (8, False)]  # the navigator was built engaged
    running = range(3, 8)
    for k, tick in enumerate(ticks):
        if k in running:
            assert tick.action is Action.GO
            assert actuator.sent[k] == tick.levels != ZERO
        else:
            assert tick.action is Action.STOP and tick.reason is StopReason.PAUSED
            assert actuator.sent[k] == ZERO
    assert loop.transitions == [
        Transition(0.0, RunState.READY, "start"),
        Transition(t_of(3), RunState.RUNNING, "START"),
        Transition(t_of(8), RunState.PAUSED, "PAUSE"),
    ]
    assert loop.state is RunState.PAUSED


def test_the_loop_sends_zero_whatever_the_navigator_says_when_not_running() -> None:
    nav = StubNavigator(TrackLevels(90, 90))
    actuator = ScriptedActuator()
    loop = ControlLoop(nav, sources=[], actuator=actuator, state=RunState.WAITING)  # type: ignore[arg-type]
    loop.step(0.0)
    loop.set_state(t_of(1), RunState.RUNNING, "test")
    loop.step(t_of(1))
    loop.set_state(t_of(2), RunState.FAULT, "device lost")
    loop.step(t_of(2))
    assert actuator.sent == [ZERO, TrackLevels(90, 90), ZERO]


def test_start_in_ready_runs_at_the_next_tick_and_start_in_waiting_is_ignored() -> None:
    nav, _ = navigator()
    loop = ControlLoop(nav, sources=[Detections()], actuator=ScriptedActuator(), state=RunState.WAITING)
    loop.request("start")
    loop.step(0.0)
    assert loop.state is RunState.WAITING  # START is refused until READY
    loop.set_state(t_of(1), RunState.READY, "inputs fresh")
    loop.step(t_of(1))
    loop.request("start")
    assert loop.state is RunState.READY  # applied at the start of the next tick, not at once
    tick = loop.step(t_of(2))
    assert loop.state is RunState.RUNNING and tick.action is Action.GO
    assert loop.transitions[-1] == Transition(t_of(2), RunState.RUNNING, "START")
    assert len(loop.transitions) == 3


def test_a_new_mission_arrives_as_an_input_and_starts_from_the_current_estimate() -> None:
    nav, est = navigator()
    inputs = EventLog().spy(nav)
    loop = ControlLoop(nav, sources=[Detections()], actuator=ScriptedActuator())
    for k in range(3):
        loop.step(t_of(k))
    est.pose = Pose2D(3.0, 1.0, 0.0)
    loop.request("mission", [(3, 9), [-2.5, 9.0]])
    tick = loop.step(t_of(3))
    assert of_type(inputs[3], MissionUpdate) == [MissionUpdate(t_of(3), ((3.0, 9.0), (-2.5, 9.0)))]
    assert nav.mission.waypoints == [(3.0, 9.0), (-2.5, 9.0)]
    assert nav.mission.start_xy == (3.0, 1.0)  # from the estimate, not the old mission's start
    assert nav.mission.segment == Segment(3.0, 1.0, 3.0, 9.0)
    assert tick.phase is Phase.ALIGN  # facing east, the new first goal is due north
    assert tick.goal_index == 0 and nav.mission.goals_total == 2
    assert loop.state is RunState.RUNNING


def test_cancel_ends_the_mission_and_the_run_not_completed() -> None:
    nav, _ = navigator()
    inputs = EventLog().spy(nav)
    actuator = ScriptedActuator()
    loop = ControlLoop(nav, sources=[Detections()], actuator=actuator)
    for k in range(3):
        loop.step(t_of(k))
    loop.request("cancel")
    tick = loop.step(t_of(3))
    assert of_type(inputs[3], MissionUpdate) == [MissionUpdate(t_of(3), ())]
    assert nav.done and nav.cancelled
    assert not (nav.done and not nav.cancelled)  # the summaries' `completed`
    assert tick.phase is Phase.DONE and tick.levels == ZERO and actuator.sent[3] == ZERO
    assert loop.state is RunState.DONE
    assert loop.transitions[-1] == Transition(t_of(3), RunState.DONE, "mission cancelled")


def test_cancel_while_paused_ends_the_run_and_a_new_mission_can_then_complete() -> None:
    nav, est = navigator(((10.0, 0.0),))
    loop = ControlLoop(nav, sources=[Detections()], actuator=ScriptedActuator(), state=RunState.PAUSED)
    loop.step(0.0)
    loop.request("cancel")
    loop.step(t_of(1))
    assert loop.state is RunState.DONE and nav.cancelled
    est.pose = Pose2D(10.0, 0.0, 0.0)
    loop.request("mission", [(10.05, 0.0)])  # within the goal tolerance of where it stands
    loop.step(t_of(2))
    assert loop.state is RunState.PAUSED and not nav.done and not nav.cancelled
    assert loop.transitions[-1] == Transition(t_of(2), RunState.PAUSED, "new mission")
    loop.request("start")
    for k in range(3, 6):
        loop.step(t_of(k))
    assert nav.done and not nav.cancelled  # completed
    assert [(tr.state, tr.reason) for tr in loop.transitions[-3:]] == [
        (RunState.PAUSED, "new mission"), (RunState.RUNNING, "START"), (RunState.DONE, "mission done")
    ]


def test_unknown_commands_and_bad_missions_raise_in_the_callers_thread() -> None:
    nav, _ = navigator()
    loop = ControlLoop(nav, sources=[Detections()], actuator=ScriptedActuator())
    with pytest.raises(ValueError, match="unknown loop command 'resume'"):
        loop.request("resume")
    for bad in ([], [(1.0,)], [("a", 2.0)], [(float("nan"), 0.0)], None):
        with pytest.raises(ValueError):
            loop.request("mission", bad)
    loop.step(0.0)  # nothing was queued
    assert loop.state is RunState.RUNNING and nav.mission.waypoints == [(10.0, 0.0), (10.0, 10.0)]


# ---------------------------------------------------------------------- timing


def test_tick_timing_percentiles_are_nearest_rank() -> None:
    timing = TickTiming(durations_s=[i / 1000.0 for i in range(100, 0, -1)], jitter_s=[0.003, 0.001, 0.002])
    s = timing.summary()
    assert s["ticks"] == 100 and s["overruns"] == 0
    assert s["tick_p50_ms"] == pytest.approx(50.0)  # rank ceil(0.50 * 100) = 50
    assert s["tick_p99_ms"] == pytest.approx(99.0)  # rank ceil(0.99 * 100) = 99
    assert s["tick_max_ms"] == pytest.approx(100.0)
    assert s["period_jitter_p99_ms"] == pytest.approx(3.0)  # rank ceil(2.97) = 3 of 3
    small = TickTiming(durations_s=[0.004, 0.001, 0.003, 0.002]).summary()
    assert small["tick_p50_ms"] == pytest.approx(2.0)  # rank 2 of 4, not the mean of ranks 2 and 3
    empty = TickTiming().summary()
    assert empty == {"ticks": 0, "overruns": 0, "tick_p50_ms": None, "tick_p99_ms": None, "tick_max_ms": None,
                     "period_jitter_p99_ms": None, "fix_to_command_p50_ms": None}
    fixes = TickTiming(fix_to_command_s=[0.030, 0.010, 0.020]).summary()
    assert fixes["fix_to_command_p50_ms"] == pytest.approx(20.0)


def test_a_fix_waits_from_its_arrival_to_its_tick_s_command() -> None:
    from forestnav.core.types import FixMode, GnssFix

    class Once:
        def __init__(self) -> None:
            self.sent = False

        def poll(self, now_s: float) -> list[GnssFix]:
            if self.sent:
                return []
            self.sent = True
            return [GnssFix(now_s - 0.03, 40.2, -8.41, 0.0, FixMode.RTK_FIXED, 0.02)]  # arrived 30 ms before the tick

    nav, _ = navigator()
    loop = ControlLoop(nav, sources=[Once()], actuator=ScriptedActuator())
    loop.step(1.0)
    loop.step(1.05)
    assert len(loop.timing.fix_to_command_s) == 1 and 0.03 <= loop.timing.fix_to_command_s[0] < 0.2


class FakeClock:
    """Time moves only when a tick costs time or a sleep ends (late by `late_s[slot]` when scripted)."""

    def __init__(self, t0_s: float = 0.0) -> None:
        self.t_s = t0_s
        self.late_s: dict[float, float] = {}
        self.sleeps: list[float] = []

    def now(self) -> float:
        return self.t_s

    def sleep_until(self, t_s: float) -> None:
        self.sleeps.append(t_s)
        self.t_s = max(self.t_s, t_s) + self.late_s.get(t_s, 0.0)


class StubNavigator:
    """What the loop needs of a navigator; each step can cost clock time."""

    def __init__(self, levels: TrackLevels = ZERO, clock: FakeClock | None = None,
                 cost_s: dict[int, float] | None = None) -> None:
        self.engaged = True
        self.done = False
        self.cancelled = False
        self.levels = levels
        self.clock = clock
        self.cost_s = cost_s or {}
        self.starts: list[float] = []

    def step(self, now_s: float, measurements: Sequence[Measurement]) -> Tick:
        k = len(self.starts)
        self.starts.append(now_s)
        if self.clock is not None:
            self.clock.t_s += self.cost_s.get(k, 0.0)
        state = State(now_s, Pose2D(0.0, 0.0, 0.0), 0.0, 0.0, valid=True)
        return Tick(now_s, Action.GO, Twist(), None, self.levels, Phase.TRACK, 0, state, None, Twist())


PERIOD = 0.125  # exact in binary, so slot arithmetic has no rounding


def test_run_realtime_counts_one_overrun_for_a_tick_of_two_and_a_half_periods_and_skips_to_the_next_slot() -> None:
    clock = FakeClock(t0_s=4.0)
    nav = StubNavigator(clock=clock, cost_s={2: 2.5 * PERIOD})
    loop = ControlLoop(nav, sources=[], actuator=ScriptedActuator())  # type: ignore[arg-type]
    last = run_realtime(loop, clock, PERIOD, lambda tick: len(nav.starts) == 6)
    assert last is not None and last.t_s == nav.starts[-1]
    # tick 2 starts at slot 2 and ends at slot 4.5: slots 3 and 4 are skipped, not fired back to back
    assert [round((t - 4.0) / PERIOD, 9) for t in nav.starts] == [0, 1, 2, 5, 6, 7]
    assert loop.timing.overruns == 1
    assert loop.timing.jitter_s == [0.0] * 6
    assert len(loop.timing.durations_s) == 6
    assert loop.timing.summary()["overruns"] == 1


def test_run_realtime_resumes_on_the_slot_a_long_tick_ends_on() -> None:
    clock = FakeClock()
    nav = StubNavigator(clock=clock, cost_s={1: 2.0 * PERIOD})  # ends exactly on slot 3
    loop = ControlLoop(nav, sources=[], actuator=ScriptedActuator())  # type: ignore[arg-type]
    run_realtime(loop, clock, PERIOD, lambda tick: len(nav.starts) == 4)
    assert [t / PERIOD for t in nav.starts] == [0, 1, 3, 4]
    assert loop.timing.overruns == 1


def test_run_realtime_records_late_wakeups_as_jitter_without_overruns() -> None:
    clock = FakeClock()
    clock.late_s = {2 * PERIOD: 0.010, 4 * PERIOD: 0.004}  # the OS wakes the loop late for slots 2 and 4
    nav = StubNavigator(clock=clock, cost_s={k: 0.02 for k in range(6)})
    calls: list[float] = []
    loop = ControlLoop(nav, sources=[], actuator=ScriptedActuator())  # type: ignore[arg-type]
    run_realtime(loop, clock, PERIOD, lambda tick: len(nav.starts) == 6, before_tick=calls.append)
    assert nav.starts == pytest.approx([0.0, PERIOD, 2 * PERIOD + 0.010, 3 * PERIOD, 4 * PERIOD + 0.004, 5 * PERIOD])
    assert calls == nav.starts  # before_tick sees each tick's time, just before it
    assert loop.timing.jitter_s == pytest.approx([0.0, 0.0, 0.010, 0.0, 0.004, 0.0])
    assert loop.timing.overruns == 0
    s = loop.timing.summary()
    assert s["period_jitter_p99_ms"] == pytest.approx(10.0)  # rank 6 of 6
    assert s["ticks"] == 6
