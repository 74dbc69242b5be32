"""`forestnav ros`: the navigator as a ROS 1 node, on the same assembly and control loop as `drive`.

The core never imports rospy: this module does, and is imported only by the `ros` command. The
loop ticks on `RosTicker` at the profile's control rate, on ROS time (so `/use_sim_time` and
a `/clock` are honoured); subscriber callbacks only convert and queue, and the tick drains the
queue as `drive`'s loop drains its device readers.

Topics (names relative, so `__ns:=` and `from:=to` remapping work as for any node; the defaults
are the thesis box's):

- in: `gps/fix` NavSatFix, `imu/data` Imu, `imu/mag` MagneticField, `obstacles` MarkerArray (CUBE
  markers, as `adaptive_clustering` publishes), `people` PoseArray, `estop` Bool (true presses;
  the latch holds until the `~reset_estop` service), `~mission` PoseArray or `~mission_path` Path
  (map frame; a new mission from the estimate);
- out: `cmd_vel` Twist (after the safety gate, zero unless RUNNING), `~levels` Int16MultiArray
  [left, right] (for a rosserial bridge to the microcontroller), `odom` Odometry, TF map -> odom
  (identity: the estimate is in the map frame) and odom -> base_link, `~plan` Path, `~grid`
  OccupancyGrid, `/diagnostics`, `~markers` (waypoints and the reference line), and the
  forestnav topics a bag needs to replay the run exactly (`forestnav.bags.contract`);
- services: `~start`, `~pause`, `~cancel`, `~reset_estop` (std_srvs/Trigger).
"""

from __future__ import annotations

import json
import math
import threading
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from forestnav.assembly import assemble
from forestnav.config.mission import MissionPlan
from forestnav.config.profile import MachineProfile
from forestnav.core.types import LinkHealth, Measurement, TrackLevels
from forestnav.dashboard.server import EStopLatch
from forestnav.loop import ControlLoop, RunState
from forestnav.navigator import Tick
from forestnav.ros import convert as C
from forestnav.runtime.drive import StopLog, readiness

DIAGNOSTICS_PERIOD_S = 1.0
GRID_PERIOD_S = 1.0


@dataclass(frozen=True)
class NodeOptions:
    """What the command line and the ROS parameters set (frames: the accepted frame_ids per input)."""

    autostart: bool = False
    gnss_frames: tuple[str, ...] = ()  # () accepts any frame (a receiver's frame says little)
    imu_frames: tuple[str, ...] = ("imu_link", "imu", "base_link")
    lidar_frames: tuple[str, ...] = ("velodyne", "lidar", "lidar_link")
    camera_frames: tuple[str, ...] = ("camera_link", "camera")
    base_frame: str = "base_link"
    odom_frame: str = "odom"
    map_frame: str = "map"
    wait_for_recorder_s: float = 0.0  # wait this long for subscribers to the contract topics (a rosbag record)


TICK_POLL_S = 0.002  # how often the ticker reads ROS time: a tick starts at most this late


class RosTicker:
    """Calls `tick(scheduled_s)` every `period_s` of ROS time (the wall clock, or /clock on simulated time) from
    its own thread, on a fixed grid from the first tick; after a stall the grid moves on to the next slot.

    Written here rather than rospy.Timer: on simulated time rospy's Timer (a Rate over rospy.sleep) now and
    then never fired at all after the node started, although the node heard /clock (seen in the launch test,
    intermittently); reading the clock every TICK_POLL_S keeps no state that can go wrong.
    """

    def __init__(self, get_time: Callable[[], float], period_s: float, tick: Callable[[float], None],
                 log_error: Callable[[str], None]) -> None:
        self._get_time, self._period_s, self._tick, self._log_error = get_time, period_s, tick, log_error
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="forestnav-ros-tick", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        period = self._period_s
        next_s = self._get_time() + period
        while not self._stop.is_set():
            now = self._get_time()
            if now < next_s - 10.0 * period:  # the clock went back (a simulator restarted): start the grid again
                next_s = now + period
            if now < next_s:
                self._stop.wait(TICK_POLL_S)
                continue
            try:
                self._tick(next_s)
            except Exception as err:  # a tick that fails must not end the ticking: the next one may succeed
                self._log_error(f"forestnav: tick failed: {type(err).__name__}: {err}")
            next_s += period
            late_s = self._get_time() - next_s
            if late_s > 0.0:
                next_s += math.ceil(late_s / period) * period

    def shutdown(self) -> None:
        self._stop.set()
        if threading.current_thread() is not self._thread:
            self._thread.join(1.0)


CLOCK_WAIT_S = 30.0  # how long a node on simulated time waits for the first /clock before it ticks anyway
BEFORE_CLOCK = C.Rejected("before_clock")  # an input heard while ROS time is still 0 (no /clock yet)


@dataclass
class InputQueue:
    """The loop's Source: what the callbacks converted since the last tick, and what they refused."""

    lock: threading.Lock = field(default_factory=threading.Lock)
    pending: list[Measurement] = field(default_factory=list)
    received: Counter[str] = field(default_factory=Counter)
    rejected: Counter[str] = field(default_factory=Counter)  # "topic:reason"
    last_s: dict[str, float] = field(default_factory=dict)

    def put(self, topic: str, m: Measurement | C.Rejected | None, t_s: float) -> None:
        with self.lock:
            self.received[topic] += 1
            if isinstance(m, C.Rejected):
                self.rejected[f"{topic}:{m.reason}"] += 1
            elif m is not None:
                self.pending.append(m)
                self.last_s[topic] = t_s

    def count(self, topic: str, reasons: dict[str, int]) -> None:
        with self.lock:
            for r, n in reasons.items():
                self.rejected[f"{topic}:{r}"] += n

    def poll(self, now_s: float) -> list[Measurement]:
        with self.lock:
            out, self.pending = self.pending, []
        return out


class LevelsActuator:
    """Publishes the levels for the microcontroller's bridge; ROS says nothing of the link, so no health."""

    def __init__(self, publish: Any) -> None:
        self._publish = publish
        self.sent = 0

    def send(self, levels: TrackLevels, now_s: float) -> LinkHealth | None:
        self._publish(levels)
        self.sent += 1
        return None


class ForestnavNode:
    """Subscribers, the loop on a timer, publishers. `rospy` and the message modules are passed in."""

    def __init__(
        self, rospy: Any, profile: MachineProfile, mission: MissionPlan, options: NodeOptions, contract: Any = None
    ) -> None:
        from forestnav.ros import messages as M

        if contract is None:
            from forestnav.bags import contract

        self.rospy, self.M, self.contract = rospy, M, contract
        self.profile, self.mission, self.options = profile, mission, options
        self.inputs = InputQueue()
        self.latch = EStopLatch()
        self.stop_log = StopLog()
        self.nav = assemble(profile, mission)
        self.done = threading.Event()
        self.tick_count = 0
        self.estop_presses: list[float] = []  # arrival of each press (ROS time)
        self.estop_latency_s: list[float] = []  # a press's arrival to the first zero /cmd_vel after it, ROS time
        self.estop_latency_ticks: list[int] = []  # ticks begun after a press up to its first zero /cmd_vel (1: next)
        self.moving_while_latched = 0  # ticks begun after a press with a non-zero /cmd_vel while it was latched
        self._press_lock = threading.Lock()  # a press and the start of a tick are ordered by it
        self._ticks_begun = 0
        self._tick_index = 0  # the tick being run (the ticker's thread only)
        self._press_pending: tuple[int, float] | None = None  # (ticks begun before the press, its arrival)
        self._last_tick_s: float | None = None
        self._events_seen = 0
        self._last_diag_s = -math.inf
        self._last_grid_s = -math.inf
        self._plan_sent: Any = None
        self._not_ready: list[str] = []
        self._setup_sent = False
        self._sub: list[Any] = []

        P = rospy.Publisher
        self.pub_cmd = P("cmd_vel", M.Twist, queue_size=10)
        self.pub_levels = P("~levels", M.Int16MultiArray, queue_size=10)
        self.pub_odom = P("odom", M.Odometry, queue_size=10)
        self.pub_plan = P("~plan", M.Path, queue_size=1, latch=True)
        self.pub_grid = P("~grid", M.OccupancyGrid, queue_size=1, latch=True)
        self.pub_diag = P("/diagnostics", M.DiagnosticArray, queue_size=10)
        self.pub_markers = P("~markers", M.MarkerArray, queue_size=1, latch=True)
        self.pub_setup = P(contract.SETUP_TOPIC, M.String, queue_size=1, latch=True)
        self.pub_inputs = P(contract.INPUTS_TOPIC, M.String, queue_size=100)
        self.pub_decision = P(contract.DECISION_TOPIC, M.String, queue_size=100)
        self.tf = M.tf_broadcaster()
        self.actuator = LevelsActuator(self._publish_levels)
        # Before any subscriber: on simulated time a message heard before the first /clock is stamped 0, and one
        # such stamp beside the simulator's epoch (1.78e9 s) made the estimator predict across decades in the
        # first tick, which never ended (the launch test's node: 0 ticks, nothing logged).
        self._wait_for_clock(CLOCK_WAIT_S)
        self.loop = ControlLoop(
            self.nav, sources=[self.inputs], actuator=self.actuator, sinks=[self.stop_log, self],
            estops=[self.latch], state=RunState.WAITING, t0_s=float(rospy.get_time()),
        )  # fmt: skip
        self.stop_log.loop = self.loop
        self._subscribe()
        self._services()
        self._publish_markers()
        self._wait_for_recorder(options.wait_for_recorder_s)
        self.timer = RosTicker(lambda: float(rospy.get_time()), 1.0 / profile.control_rate_hz, self._on_tick,
                               rospy.logerr)

    def _wait_for_clock(self, timeout_s: float) -> None:
        """On simulated time (/use_sim_time) ROS time is 0 until the first /clock: start the loop, its inputs and
        the timer after it, so that stamps and schedule begin on the simulator's clock (on the wall clock this
        returns at once)."""
        import time

        deadline = time.monotonic() + timeout_s
        while self.rospy.get_time() == 0.0 and time.monotonic() < deadline and not self.rospy.is_shutdown():
            time.sleep(0.01)

    def _wait_for_recorder(self, timeout_s: float) -> None:
        """A bag replays only from its first tick: hold the first tick until a recorder hears every contract topic."""
        import time

        deadline = time.monotonic() + timeout_s
        pubs = (self.pub_setup, self.pub_inputs, self.pub_decision)
        while time.monotonic() < deadline and not all(p.get_num_connections() > 0 for p in pubs):
            time.sleep(0.05)

    # ------------------------------------------------------------------ inputs

    def _subscribe(self) -> None:
        rospy, M, o = self.rospy, self.M, self.options
        mounts = self.profile.mounts
        base = (o.base_frame,)
        q = self.inputs

        def now(topic: str) -> float | None:
            """The arrival's ROS time; None, counted, while it is 0 (simulated time before the first /clock, if
            the node gave up waiting for it): a stamp of 0 beside the simulator's epoch is no time at all."""
            t = float(rospy.get_time())
            if t > 0.0:
                return t
            q.put(topic, BEFORE_CLOCK, t)
            return None

        def fix(msg: Any) -> None:
            if (t := now("gps/fix")) is not None:
                q.put("gps/fix", C.navsatfix(msg, t, o.gnss_frames), t)

        def imu(msg: Any) -> None:
            if (t := now("imu/data")) is not None:
                q.put("imu/data", C.imu(msg, t, o.imu_frames), t)

        def mag(msg: Any) -> None:
            if (t := now("imu/mag")) is not None:
                q.put("imu/mag", C.magnetic_field(msg, t, o.imu_frames), t)

        def obstacles(msg: Any) -> None:
            if (t := now("obstacles")) is not None:
                boxes, skipped = C.markers(msg, t, o.lidar_frames, base, mounts.lidar.fwd_m)
                q.count("obstacles", skipped)
                q.put("obstacles", boxes, t)

        def people(msg: Any) -> None:
            if (t := now("people")) is not None:
                q.put("people", C.people(msg, t, o.camera_frames, base, mounts.camera.fwd_m), t)

        def estop(msg: Any) -> None:
            if msg.data:
                self._press(float(rospy.get_time()))  # before the first /clock too: a press is never dropped

        def mission_poses(msg: Any) -> None:
            self._new_mission([(p.position.x, p.position.y) for p in msg.poses], msg.header)

        def mission_path(msg: Any) -> None:
            self._new_mission([(p.pose.position.x, p.pose.position.y) for p in msg.poses], msg.header)

        S = rospy.Subscriber
        self._sub = [
            S("gps/fix", M.NavSatFix, fix, queue_size=20),
            S("imu/data", M.Imu, imu, queue_size=200),
            S("imu/mag", M.MagneticField, mag, queue_size=100),
            S("obstacles", M.MarkerArray, obstacles, queue_size=10),
            S("people", M.PoseArray, people, queue_size=10),
            S("estop", M.Bool, estop, queue_size=10),
            S("~mission", M.PoseArray, mission_poses, queue_size=1),
            S("~mission_path", M.Path, mission_path, queue_size=1),
        ]

    def _new_mission(self, points: list[tuple[float, float]], header: Any) -> None:
        if str(header.frame_id).lstrip("/") not in ("", self.options.map_frame):
            self.inputs.count("mission", {"wrong_frame": 1})
            return
        try:
            self.loop.request("mission", points)
        except ValueError:
            self.inputs.count("mission", {"bad_waypoints": 1})

    def _services(self) -> None:
        rospy, M = self.rospy, self.M

        def handler(action: Any) -> Any:
            def serve(_req: Any) -> Any:
                message = action()
                return M.TriggerResponse(success=True, message=message)

            return serve

        def reset() -> str:
            self.latch.reset()
            return "e-stop reset requested"

        def cmd(name: str) -> Any:
            def go() -> str:
                self.loop.request(name)
                return f"{name} requested (state {self.loop.state.value})"

            return go

        self._srv = [
            rospy.Service("~start", M.Trigger, handler(cmd("start"))),
            rospy.Service("~pause", M.Trigger, handler(cmd("pause"))),
            rospy.Service("~cancel", M.Trigger, handler(cmd("cancel"))),
            rospy.Service("~reset_estop", M.Trigger, handler(reset)),
        ]

    # ------------------------------------------------------------------ the tick

    def _press(self, t_s: float) -> None:
        """The e-stop message: latched, with the count of ticks begun so far. A tick begun after it polls the
        latch after the press, so the latency counts in ticks, free of how late a loaded machine runs them."""
        with self._press_lock:
            self.latch.press()  # the latch holds it: releasing the button is not a reset
            self.estop_presses.append(t_s)
            self._press_pending = (self._ticks_begun, t_s)

    def _on_tick(self, scheduled_s: float) -> None:
        if self.rospy.is_shutdown():
            return
        with self._press_lock:
            self._ticks_begun += 1
            self._tick_index = self._ticks_begun
        now = float(self.rospy.get_time())
        self.loop.timing.jitter_s.append(abs(now - scheduled_s))  # how late this tick started, on ROS time
        self._before_tick(now)
        self.loop.step(now)

    def _before_tick(self, now_s: float) -> None:
        loop = self.loop
        if loop.state not in (RunState.WAITING, RunState.READY):
            return
        self._not_ready = readiness(loop.navigator, loop.last_tick, now_s, self.profile, True)
        if loop.state is RunState.WAITING and not self._not_ready:
            loop.set_state(now_s, RunState.READY, "inputs fresh, fix " + self.profile.startup.required_fix)
            self._info("READY" + ("" if self.options.autostart else ": call ~start"))
            if self.options.autostart:
                loop.set_state(now_s, RunState.RUNNING, "autostart")
        elif loop.state is RunState.READY and self._not_ready:
            loop.set_state(now_s, RunState.WAITING, "; ".join(self._not_ready))

    def on_measurements(self, t_s: float, measurements: Sequence[Measurement]) -> None:
        if not self._setup_sent:
            self.pub_setup.publish(self.M.String(data=self.contract.setup_text(self.profile, self.mission, None)))
            self._setup_sent = True
        self.pub_inputs.publish(self.M.String(data=self.contract.inputs_text(t_s, measurements)))

    def on_tick(self, tick: Tick) -> None:
        M, rospy = self.M, self.rospy
        stamp = rospy.Time.from_sec(tick.t_s)
        running = self.loop.state is RunState.RUNNING
        cmd = tick.cmd if running else None
        moving = cmd is not None and not cmd.is_zero
        self.pub_cmd.publish(M.twist(cmd.v_mps if cmd else 0.0, cmd.w_radps if cmd else 0.0))
        with self._press_lock:  # one view of the press and the latch: a press landing now is the next tick's
            pending, latched = self._press_pending, self.latch.pressed
        after_press = pending is not None and self._tick_index > pending[0]
        if pending is not None and after_press and not moving:
            self.estop_latency_ticks.append(self._tick_index - pending[0])
            self.estop_latency_s.append(float(rospy.get_time()) - pending[1])
            with self._press_lock:
                if self._press_pending is pending:  # not a newer press
                    self._press_pending = None
        if latched and moving and (pending is None or after_press):
            self.moving_while_latched += 1
        self.pub_decision.publish(M.String(data=self.contract.decision_text(tick)))
        pose = tick.state.pose
        self.pub_odom.publish(
            M.odometry(stamp, self.options.odom_frame, self.options.base_frame, pose, tick.state.v_mps,
                       tick.state.w_radps)
        )  # fmt: skip
        self.tf.sendTransform([
            M.transform(stamp, self.options.map_frame, self.options.odom_frame, 0.0, 0.0, 0.0),
            M.transform(stamp, self.options.odom_frame, self.options.base_frame, pose.x_m, pose.y_m, pose.yaw_rad),
        ])
        self.tick_count += 1
        events = self.stop_log.events  # its on_tick ran first: a stop of this tick is there
        for e in events[self._events_seen:]:  # ROS time since the tick before, not stopped for this reason
            e["since_last_tick_s"] = None if self._last_tick_s is None else round(tick.t_s - self._last_tick_s, 4)
        self._events_seen = len(events)
        self._last_tick_s = tick.t_s
        tracker = getattr(self.nav, "_tracker", None)
        path = None if tracker is None else tuple(tracker.path)
        if path != self._plan_sent:
            self._plan_sent = path
            self.pub_plan.publish(M.path(stamp, self.options.map_frame, path or ()))
        if tick.t_s - self._last_grid_s >= GRID_PERIOD_S and self.nav.world_map is not None:
            self._last_grid_s = tick.t_s
            self.pub_grid.publish(M.occupancy_grid(stamp, self.options.map_frame, self.nav.world_map))
        if tick.t_s - self._last_diag_s >= DIAGNOSTICS_PERIOD_S:
            self._last_diag_s = tick.t_s
            self.pub_diag.publish(M.diagnostics(stamp, self.diagnostics(tick.t_s)))
        if self.loop.state is RunState.DONE and not self.done.is_set():
            self._info("mission done")
            self.done.set()

    def _publish_levels(self, levels: TrackLevels) -> None:
        self.pub_levels.publish(self.M.Int16MultiArray(data=[levels.left, levels.right]))

    def _publish_markers(self) -> None:
        self.pub_markers.publish(self.M.mission_markers(self.options.map_frame, self.mission.waypoints))

    def _info(self, text: str) -> None:
        self.rospy.loginfo("forestnav: %s", text)

    # ------------------------------------------------------------------ reports

    def diagnostics(self, now_s: float) -> dict[str, str]:
        """Key-value pairs of the diagnostics status: state, stops by reason, each input's age, rejections."""
        q = self.inputs
        out = {"state": self.loop.state.value, "ticks": str(self.tick_count)}
        for reason, n in sorted(self.stop_log.stops.items()):
            out[f"stops.{reason}"] = str(n)
        with q.lock:
            for topic in ("gps/fix", "imu/data", "imu/mag", "obstacles", "people"):
                last = q.last_s.get(topic)
                out[f"age_s.{topic}"] = "never" if last is None else f"{now_s - last:.3f}"
            for key, n in sorted(q.rejected.items()):
                out[f"rejected.{key}"] = str(n)
        if self._not_ready:
            out["not_ready"] = "; ".join(self._not_ready)
        return out

    def summary(self) -> dict[str, Any]:
        nav, loop = self.nav, self.loop
        return {
            "machine": self.profile.name,
            "mission": self.mission.name,
            "state": loop.state.value,
            "goals_reached": nav.mission.goals_reached,
            "goals_total": nav.mission.goals_total,
            "completed": nav.done and not nav.cancelled,
            "stops": dict(sorted(self.stop_log.stops.items())),
            "stop_events": self.stop_log.events,
            "ticks": self.tick_count,
            **loop.timing.summary(),
            "estop": {"presses": len(self.estop_presses), "latency_s": [round(v, 4) for v in self.estop_latency_s],
                      "latency_ticks": list(self.estop_latency_ticks),
                      "moving_while_latched_ticks": self.moving_while_latched},
            "received": dict(sorted(self.inputs.received.items())),
            "rejected": dict(sorted(self.inputs.rejected.items())),
            "transitions": [
                {"t_s": round(tr.t_s, 3), "state": tr.state.value, "reason": tr.reason} for tr in loop.transitions
            ],
            "notes": list(nav.notes),
        }

    def shutdown(self) -> None:
        self.timer.shutdown()
        self.pub_cmd.publish(self.M.twist(0.0, 0.0))
        self._publish_levels(TrackLevels(0, 0))


def summary_line(summary: dict[str, Any]) -> str:
    return json.dumps(summary, sort_keys=True)
