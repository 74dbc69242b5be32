"""The dashboard on the real machine's loop: estimate and detections on the map, runtime state, START and PAUSE."""

from __future__ import annotations

import json
import math
import queue
import threading
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import pytest

from forestnav.assembly import assemble
from forestnav.config.mission import parse_mission
from forestnav.config.profile import parse_profile
from forestnav.core.types import (
    ZERO_TWIST,
    FixMode,
    LinkHealth,
    Measurement,
    ObstacleBoxes,
    PersonDetection,
    PersonDetections,
    Pose2D,
    State,
    TrackLevels,
)
from forestnav.dashboard.server import Dashboard, DashboardStopped
from forestnav.dashboard.view import view_from_documents, view_from_scenario
from forestnav.loop import ControlLoop, RunState
from forestnav.navigator import Tick
from forestnav.planning.mission import Phase
from forestnav.safety.supervisor import Action, StopReason
from forestnav.sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
PROFILE = """
name: lv600
geometry: {length_m: 3.1, width_m: 1.9}
safety: {person_stop_radius_m: 6.5, gnss_timeout_s: 0.8}
mounts: {camera: {fwd_m: 1.0}}
"""
MISSION = "name: north_stand\nwaypoints: [[30, 0], [30, 20]]\n"
PERIOD_S = 0.05  # the loop's tick on its own (passed-in) clock


def wait_until(condition: Callable[[], bool], timeout_s: float = 5.0, what: str = "condition") -> None:
    """Poll `condition` until it holds; fail naming `what` when it has not within `timeout_s`."""
    done = threading.Event()
    for _ in range(int(timeout_s / 0.01) + 1):
        if condition():
            return
        done.wait(0.01)
    raise AssertionError(f"timed out waiting for {what}")


def machine_view() -> Any:
    return view_from_documents(parse_profile(PROFILE), parse_mission(MISSION))


def tick_at(
    t_s: float,
    estimate: Pose2D,
    *,
    last_fix_t_s: float | None = None,
    last_heading_t_s: float | None = None,
    reason: StopReason | None = StopReason.PAUSED,
) -> Tick:
    state = State(t_s, estimate, 0.0, 0.0, fix_mode=FixMode.RTK_FIXED, last_fix_t_s=last_fix_t_s,
                  last_heading_t_s=last_heading_t_s, valid=True)  # fmt: skip
    return Tick(t_s, Action.STOP, ZERO_TWIST, reason, TrackLevels(0, 0), Phase.ALIGN, 0, state, None, ZERO_TWIST)


# ---------------------------------------------------------------------------------------------- the state sent


def test_on_the_machine_people_are_the_latest_detections_placed_at_the_estimate() -> None:
    dash = Dashboard(machine_view(), port=0, speed=0.0)
    north = Pose2D(10.0, 5.0, math.pi / 2)
    dash.on_measurements(10.0, [PersonDetections(9.9, (PersonDetection(3.0, 0.0), PersonDetection(2.0, -2.0)))])
    dash.on_tick(tick_at(10.0, north), north, RunState.READY, "inputs fresh")
    st = dash.latest_state()
    assert st is not None
    # camera 1 m ahead of the reference point, machine facing north: 4 m and (3 m ahead, 2 m right)
    assert st["people"] == [pytest.approx([10.0, 9.0]), pytest.approx([12.0, 8.0])]
    assert st["person_m"] == pytest.approx(math.hypot(3.0, 2.0)) and st["person_alert"] is True  # within 6.5 m
    assert (st["x_m"], st["y_m"], st["yaw_rad"]) == (10.0, 5.0, pytest.approx(math.pi / 2))

    dash.on_measurements(10.1, [PersonDetections(10.1, ())])  # the detector sees no one now
    dash.on_tick(tick_at(10.1, north), north, RunState.READY, "inputs fresh")
    st = dash.latest_state()
    assert st is not None and st["people"] == [] and st["person_m"] is None and st["person_alert"] is False


def test_the_state_carries_the_runtime_state_its_reason_and_each_inputs_age() -> None:
    dash = Dashboard(machine_view(), port=0, speed=0.0)
    here = Pose2D(0.0, 0.0, 0.0)
    dash.on_measurements(10.0, [ObstacleBoxes(9.8, ()), PersonDetections(9.9, ())])
    dash.on_tick(tick_at(10.0, here, last_fix_t_s=9.5), here, RunState.WAITING, "waiting for rtk_fixed")
    st = dash.latest_state()
    assert st is not None
    assert st["run_state"] == "waiting" and st["run_reason"] == "waiting for rtk_fixed"
    ages = st["ages_s"]
    assert ages["heading"] is None  # never heard: the page shows "never", in red
    assert (ages["gnss"], ages["obstacles"], ages["people"]) == pytest.approx((0.5, 0.2, 0.1))
    assert st["estop_latched"] is False and st["estop_pressed"] is False


def test_the_estop_latch_shows_while_the_supervisor_holds_the_machine_for_it() -> None:
    dash = Dashboard(machine_view(), port=0, speed=0.0)
    here = Pose2D(0.0, 0.0, 0.0)
    dash.on_tick(tick_at(1.0, here, reason=StopReason.ESTOP), here, RunState.RUNNING, "START")
    latched = dash.latest_state()
    dash.on_tick(tick_at(1.05, here, reason=None), here, RunState.RUNNING, "START")
    clear = dash.latest_state()
    assert latched is not None and latched["estop_latched"] is True
    assert clear is not None and clear["estop_latched"] is False


def test_the_simulator_still_draws_the_worlds_people_and_no_runtime_state() -> None:
    scenario = load_scenario(ROOT / "scenarios" / "faults" / "people_crossing.yaml")
    dash = Dashboard(view_from_scenario(scenario), port=0, speed=0.0)
    truth = Pose2D(1.0, 0.0, 0.0)
    dash.on_measurements(3.0, [PersonDetections(3.0, (PersonDetection(2.0, 0.0),))])  # a ghost the world lacks
    dash.on_tick(tick_at(3.0, Pose2D(1.2, 0.1, 0.0)), truth)
    st = dash.latest_state()
    assert st is not None
    assert st["people"] == [[12.0, -10.0], [26.0, -12.0], [34.0, 0.0]]  # where each walker is at 3 s
    assert (st["x_m"], st["y_m"], st["est"]) == (1.0, 0.0, [1.2, 0.1, 0.0])
    assert st["run_state"] is None and st["run_reason"] is None


# ---------------------------------------------------------------------------------------------- the command path


@pytest.fixture
def commanded() -> Iterator[tuple[Dashboard, queue.Queue[str]]]:
    received: queue.Queue[str] = queue.Queue()
    dash = Dashboard(machine_view(), port=0, speed=0.0, on_command=received.put)
    dash.start()
    try:
        yield dash, received
    finally:
        dash.stop()


def test_a_start_message_from_the_page_reaches_on_command(commanded: tuple[Dashboard, queue.Queue[str]]) -> None:
    from websockets.sync.client import connect

    dash, received = commanded
    with connect(f"ws://127.0.0.1:{dash.port}/ws", open_timeout=5) as ws:
        hello = json.loads(ws.recv(timeout=5))
        assert hello["mission"]["controls"] is True
        ws.send(json.dumps({"type": "start"}))
        assert received.get(timeout=5) == "start"
        ws.send(json.dumps({"type": "pause"}))
        assert received.get(timeout=5) == "pause"


def test_unknown_or_malformed_commands_are_ignored_and_the_page_stays_connected(
    commanded: tuple[Dashboard, queue.Queue[str]],
) -> None:
    from websockets.sync.client import connect

    dash, received = commanded
    with connect(f"ws://127.0.0.1:{dash.port}/ws", open_timeout=5) as ws:
        ws.recv(timeout=5)
        for junk in ('{"type": "launch"}', '{"type": "START"}', '{"type": 3}', '["start"]', "start", "{"):
            ws.send(junk)
        ws.send(json.dumps({"type": "pause"}))
        # messages are handled in order, so a forwarded junk command would have come out first
        assert received.get(timeout=5) == "pause"
        assert received.empty()


def test_without_on_command_the_page_has_no_controls_and_start_is_ignored() -> None:
    from websockets.sync.client import connect

    dash = Dashboard(machine_view(), port=0, speed=0.0)
    dash.start()
    try:
        with connect(f"ws://127.0.0.1:{dash.port}/ws", open_timeout=5) as ws:
            assert json.loads(ws.recv(timeout=5))["mission"]["controls"] is False
            ws.send(json.dumps({"type": "start"}))
            ws.send(json.dumps({"type": "estop"}))  # handled after the start: the connection is still up
            wait_until(lambda: dash.estop.pressed, what="the e-stop press after an ignored start")
    finally:
        dash.stop()


# ---------------------------------------------------------------------------------------------- in the browser


class _Lidar:
    """A LiDAR that reports an empty scene every tick, so only the GNSS and heading inputs are missing."""

    def poll(self, now_s: float) -> list[Measurement]:
        return [ObstacleBoxes(now_s, ())]


class _Idle:
    def __init__(self) -> None:
        self.levels: list[TrackLevels] = []

    def send(self, levels: TrackLevels, now_s: float) -> LinkHealth | None:
        self.levels.append(levels)
        return None


class MachineRun:
    """The real ControlLoop on a navigator with no GNSS, stepped in a thread on its own clock, feeding a dashboard."""

    def __init__(self) -> None:
        profile, mission = parse_profile(PROFILE), parse_mission(MISSION)
        self.actuator = _Idle()
        self.loop = ControlLoop(assemble(profile, mission), sources=[_Lidar()], actuator=self.actuator,
                                state=RunState.READY)  # fmt: skip
        self.commands: list[str] = []
        self.dash = Dashboard(view_from_documents(profile, mission), port=0, speed=0.0, on_command=self._command)
        self.loop.estops.append(self.dash.estop_source)
        self.loop.sinks.append(self)
        self.error: BaseException | None = None
        self._halt = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _command(self, kind: str) -> None:
        self.commands.append(kind)
        self.loop.request(kind)

    # the loop's Sink, as `forestnav drive` wires it: the estimate is the pose, the loop's state is shown
    def on_measurements(self, t_s: float, measurements: Sequence[Measurement]) -> None:
        self.dash.on_measurements(t_s, measurements)

    def on_tick(self, tick: Tick) -> None:
        self.dash.on_tick(tick, tick.state.pose, self.loop.state, self.loop.transitions[-1].reason)

    def _run(self) -> None:
        t_s = 0.0
        try:
            while not self._halt.is_set():
                self.loop.step(t_s)
                t_s += PERIOD_S
                self._halt.wait(PERIOD_S)  # only so the page sees a live loop; the loop's time is t_s
        except DashboardStopped:
            pass
        except BaseException as err:
            self.error = err

    def __enter__(self) -> MachineRun:
        self.dash.start()
        self.thread.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._halt.set()
        self.dash.stop()
        self.thread.join(10.0)
        assert self.error is None, self.error


RUN_STATE_IS = "(want) => window.forestnav.state && window.forestnav.state.run_state === want"


def test_start_and_pause_on_the_page_drive_the_loops_runtime_state(browser_page: Any) -> None:
    page = browser_page
    with MachineRun() as run:
        page.goto(run.dash.url)
        page.wait_for_function(RUN_STATE_IS, arg="ready", timeout=10_000)
        assert page.is_visible("#start") and page.is_visible("#pause") and page.is_visible("#estop")
        assert page.is_enabled("#start") and page.is_disabled("#pause")  # PAUSE applies only when running
        assert page.inner_text("#runstate") == "ready" and page.inner_text("#tlabel") == "time"
        # no GNSS fix and no heading ever: those inputs read "never", in red; the LiDAR is fresh
        assert page.inner_text("#age-gnss") == "never" and "stale" in (page.get_attribute("#age-gnss", "class") or "")
        assert "stale" not in (page.get_attribute("#age-obstacles", "class") or "")
        assert page.inner_text("#age-obstacles").endswith(" s")

        page.click("#start")
        page.wait_for_function(RUN_STATE_IS, arg="running", timeout=10_000)
        assert run.commands == ["start"]
        assert page.inner_text("#runstate") == "running" and page.inner_text("#runreason") == "START"
        assert page.is_disabled("#start") and page.is_enabled("#pause")

        page.click("#pause")
        page.wait_for_function(RUN_STATE_IS, arg="paused", timeout=10_000)
        assert run.commands == ["start", "pause"]
        assert page.inner_text("#runstate") == "paused" and page.inner_text("#runreason") == "PAUSE"
        assert page.is_enabled("#start")
    transitions = [(tr.state, tr.reason) for tr in run.loop.transitions]
    assert transitions == [(RunState.READY, "start"), (RunState.RUNNING, "START"), (RunState.PAUSED, "PAUSE")]
    assert all(lv == TrackLevels(0, 0) for lv in run.actuator.levels)  # no fix, no state: it never moved
