"""Live operator dashboard: a local web page fed over a WebSocket, with a working E-STOP.

The run (the simulator, or `forestnav drive`'s control loop) calls the dashboard from its own
thread and the server runs in a thread of its own with an asyncio loop, so neither blocks the
other: the run's thread only swaps a snapshot under a lock (and, given a `speed`, sleeps to keep
pace), and the server thread broadcasts the latest snapshot at `rate_hz` to every page.

The API, for both callers:

- `Dashboard(view, *, host, port, speed, rate_hz, token, on_command)`: `view` is a
  `DashboardView` (`view_from_scenario(scenario)` or `view_from_documents(profile, mission)`);
  a loop on its own clock passes `speed=0` (no pacing).
- `on_measurements(t_s, measurements)` and `on_tick(tick, pose, run_state=None, reason=None)`
  once per tick, in that order. `pose` is what the map draws: the simulator's truth, or on the
  machine the estimate (`tick.state.pose`). With a simulated world the people drawn are its
  people; without one they are the latest `PersonDetections` placed at the estimate.
  `run_state` (a `RunState`) and `reason` (of the last transition) are shown when given; the
  simulator gives none, as it runs from the first tick.
- `on_command(kind)`: given, the page shows START and PAUSE, and a press calls it with "start"
  or "pause" from the server thread (`ControlLoop.request` fits: it only queues). It must not
  block. Without it those messages are ignored, as is any unknown one.
- E-STOP and reset reach the run through `estop_source`, which the run ORs with its other
  e-stop inputs each tick; the page shows the button and the supervisor's latch.

Bound to 127.0.0.1 (or localhost, ::1) the page is open; bound to any other address every request
(page and WebSocket) must carry the token printed at start (`?token=...`), or it is refused
with 403.
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import ipaddress
import json
import math
import secrets
import threading
import time
from collections.abc import Callable, Sequence
from http import HTTPStatus
from importlib import resources
from typing import Any
from urllib.parse import parse_qs, urlsplit

from forestnav.core.errors import ConfigError
from forestnav.core.types import Measurement, ObstacleBoxes, PersonDetection, PersonDetections, Pose2D
from forestnav.dashboard.view import DashboardView, mission_message
from forestnav.loop import RunState
from forestnav.navigator import Tick
from forestnav.safety.supervisor import Action, StopReason

RESET_HOLD_S = 0.5  # seconds of run time (simulated or the loop's) the reset stays asserted, as a held button
COMMANDS = ("start", "pause")  # what the page may ask of the run through `on_command`
STATIC = {"/": ("index.html", "text/html; charset=utf-8"), "/app.js": ("app.js", "text/javascript; charset=utf-8")}


class DashboardStopped(Exception):
    """Raised in the sim thread's tick callback to end a run when the dashboard is stopped."""


OPEN_HOSTS = ("127.0.0.1", "localhost", "::1")  # served without a token; any other address needs one


def needs_token(host: str) -> bool:
    """True unless bound to the local host's own loopback address (127.0.0.2 or 0.0.0.0 need the token)."""
    try:
        return host not in OPEN_HOSTS and ipaddress.ip_address(host) != ipaddress.ip_address("127.0.0.1")
    except ValueError:
        return True


WILDCARD_HOSTS = ("0.0.0.0", "::", "")


def reachable_hosts(host: str) -> list[str]:
    """Addresses a browser can use for a server bound to `host`: the host's own addresses for a wildcard.

    "http://0.0.0.0:8765/" opens nothing on another machine, so a wildcard bind lists this machine's
    interface addresses (from its host name, and the one the default route leaves by), loopback last.
    """
    if host not in WILDCARD_HOSTS:
        return [host]
    import socket

    found: list[str] = []
    with contextlib.suppress(OSError):
        for info in socket.getaddrinfo(socket.gethostname(), None, socket.AF_INET):
            found.append(str(info[4][0]))
    with contextlib.suppress(OSError), socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.connect(("192.0.2.1", 9))  # a UDP connect sends nothing: it only picks the outbound interface
        found.append(str(s.getsockname()[0]))
    outside = [a for a in dict.fromkeys(found) if not a.startswith("127.") and a != "0.0.0.0"]
    return [*outside, "127.0.0.1"]


class EStopLatch:
    """The operator's button as the runner sees it: pressed until reset; reset held for RESET_HOLD_S of sim time."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._pressed = False
        self._reset_requested = False
        self._reset_until_s = -math.inf
        self.pressed_wall_s: float | None = None  # for the page: when the last press arrived

    def press(self) -> None:
        with self._lock:
            self._pressed = True
            self._reset_requested = False
            self.pressed_wall_s = time.monotonic()

    def reset(self) -> None:
        with self._lock:
            self._pressed = False
            self._reset_requested = True

    @property
    def pressed(self) -> bool:
        return self._pressed

    def __call__(self, t_s: float) -> tuple[bool, bool]:
        with self._lock:
            if self._reset_requested:
                self._reset_requested = False
                self._reset_until_s = t_s + RESET_HOLD_S
            return self._pressed, t_s < self._reset_until_s


def _in_body(p: PersonDetection, view: DashboardView) -> tuple[float, float]:
    """A detection from the camera's frame into the body frame (x forward, y left), as the navigator does."""
    c, s = math.cos(view.camera_yaw_rad), math.sin(view.camera_yaw_rad)
    return view.camera_fwd_m + c * p.x_m - s * p.y_m, view.camera_left_m + s * p.x_m + c * p.y_m


def _age_s(now_s: float, last_s: float | None) -> float | None:
    return None if last_s is None else now_s - last_s


class Dashboard:
    """Serve the live view of one run. `start()`, pass the callbacks to the run, then `stop()` (module docstring)."""

    def __init__(
        self,
        view: DashboardView,
        *,
        host: str = "127.0.0.1",
        port: int = 8765,
        speed: float = 4.0,
        rate_hz: float = 20.0,
        token: str | None = None,
        on_command: Callable[[str], None] | None = None,
    ) -> None:
        if not speed >= 0.0:
            raise ConfigError(f"dashboard speed must be >= 0 (0 = unpaced), got {speed}")
        if not rate_hz > 0.0:
            raise ConfigError(f"dashboard rate_hz must be > 0, got {rate_hz}")
        self.view = view
        self.on_command = on_command
        self.host = host
        self.port = port
        self.speed = speed
        self.rate_hz = rate_hz
        self.token = (token or secrets.token_urlsafe(18)) if needs_token(host) else None
        self.estop = EStopLatch()
        hello = {"type": "hello", "mission": mission_message(view, controls=on_command is not None)}
        self._mission_json = json.dumps(hello)
        self._lock = threading.Lock()
        self._state: dict[str, Any] | None = None
        self._seq = 0
        self._nearest_person_m: float | None = None
        self._people_body: list[tuple[float, float]] = []  # the latest detections, body frame
        self._people_t_s: float | None = None  # when the person detector and the LiDAR last spoke
        self._boxes_t_s: float | None = None
        self._path_version = 0
        self._last_ref: Any = None
        self._path: list[list[float]] = []
        self._last_pose: tuple[float, Pose2D] | None = None
        self._wall0: float | None = None
        self._sim0 = 0.0
        self._stopping = threading.Event()
        self._stopped = threading.Event()
        self._ready = threading.Event()
        self._thread: threading.Thread | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._error: BaseException | None = None
        self._finished: dict[str, Any] | None = None
        self.clients = 0

    # ------------------------------------------------------------------ lifecycle
    @property
    def url(self) -> str:
        """The page's address; bound to all interfaces, the addresses another machine can reach it at."""
        return " ".join(self.urls)

    @property
    def urls(self) -> list[str]:
        query = f"?token={self.token}" if self.token else ""
        return [f"http://{f'[{h}]' if ':' in h else h}:{self.port}/{query}" for h in reachable_hosts(self.host)]

    def start(self, timeout_s: float = 10.0) -> None:
        self._thread = threading.Thread(target=self._serve_thread, name="forestnav-dashboard", daemon=True)
        self._thread.start()
        if not self._ready.wait(timeout_s):
            raise ConfigError(f"dashboard did not start on {self.host}:{self.port} within {timeout_s} s")
        if self._error is not None:
            raise ConfigError(f"cannot serve the dashboard on {self.host}:{self.port}: {self._error}") from None

    def stop(self) -> None:
        self._stopping.set()
        if self._thread is not None:
            self._thread.join(5.0)

    def wait(self) -> None:
        """Block until `stop()` (Ctrl-C raises KeyboardInterrupt here)."""
        while not self._stopping.wait(0.2):
            pass

    def finish(self, summary: dict[str, Any] | None, error: BaseException | None) -> None:
        with self._lock:
            self._finished = {
                "completed": bool(summary and summary.get("completed")),
                "error": None if error is None else type(error).__name__,
            }
            if self._state is not None:
                self._state = {**self._state, "finished": self._finished}
                self._seq += 1

    def latest_state(self) -> dict[str, Any] | None:
        """The last state message made for the pages (None before the first tick)."""
        with self._lock:
            return self._state

    # ------------------------------------------------------------------ run side
    def estop_source(self, t_s: float) -> tuple[bool, bool]:
        return self.estop(t_s)

    def on_measurements(self, t_s: float, measurements: Sequence[Measurement]) -> None:
        for m in measurements:
            if isinstance(m, PersonDetections):
                self._people_body = [_in_body(p, self.view) for p in m.people]
                self._people_t_s = m.t_s
                self._nearest_person_m = min((math.hypot(x, y) for x, y in self._people_body), default=None)
            elif isinstance(m, ObstacleBoxes):
                self._boxes_t_s = m.t_s

    def _people_on_map(self, t_s: float, estimate: Pose2D) -> list[list[float]]:
        if self.view.world_people is not None:
            return [list(p.position(t_s)) for p in self.view.world_people]
        c, s = math.cos(estimate.yaw_rad), math.sin(estimate.yaw_rad)
        return [[estimate.x_m + c * x - s * y, estimate.y_m + s * x + c * y] for x, y in self._people_body]

    def on_tick(self, tick: Tick, pose: Pose2D, run_state: RunState | None = None, reason: str | None = None) -> None:
        if self._stopping.is_set():
            raise DashboardStopped("dashboard stopped")
        t = tick.t_s
        st = tick.state
        v_pose = w_pose = 0.0
        if self._last_pose is not None and t > self._last_pose[0]:
            t0, p0 = self._last_pose
            dt = t - t0
            v_pose = math.hypot(pose.x_m - p0.x_m, pose.y_m - p0.y_m) / dt
            w_pose = math.remainder(pose.yaw_rad - p0.yaw_rad, 2 * math.pi) / dt
        self._last_pose = (t, pose)
        ref = tick.reference
        last = self._last_ref
        if (
            ref is not None
            and ref is not last
            and (last is None or ref.segment != last.segment or ref.path != last.path)
        ):
            self._last_ref = ref
            self._path = [[float(x), float(y)] for x, y in ref.path]
            self._path_version += 1
        cte = None
        if ref is not None and tick.segment is not None:  # scored against the waypoint line, as the summary is
            from forestnav.control.common import distance_to_segment

            cte = distance_to_segment(tick.segment, pose.x_m, pose.y_m)
        near = self._nearest_person_m
        radius = self.view.person_stop_radius_m
        wp = self.view.waypoints
        goal = tick.goal_index
        state = {
            "type": "state",
            "t_s": t,
            "x_m": pose.x_m,
            "y_m": pose.y_m,
            "yaw_rad": pose.yaw_rad,
            "est": [st.pose.x_m, st.pose.y_m, st.pose.yaw_rad],
            "v_mps": v_pose,
            "w_radps": w_pose,
            "v_est_mps": st.v_mps,
            "v_cmd_mps": tick.cmd.v_mps,
            "w_cmd_radps": tick.cmd.w_radps,
            "levels": [tick.levels.left, tick.levels.right],
            "cte_m": cte,
            "tracking": tick.phase.value == "track" and tick.action is not Action.STOP,
            "fix_mode": st.fix_mode.label,
            "phase": tick.phase.value,
            "goal_index": goal,
            "goals_total": len(wp),
            "goal_xy": list(wp[goal]) if 0 <= goal < len(wp) else None,
            "action": tick.action.value,
            "reason": tick.reason.value if tick.reason is not None else None,
            "estop_pressed": self.estop.pressed,
            "estop_latched": tick.reason is StopReason.ESTOP,  # the latch is the supervisor's most severe reason
            "run_state": None if run_state is None else run_state.value,
            "run_reason": reason,
            "ages_s": {
                "gnss": _age_s(t, st.last_fix_t_s),
                "heading": _age_s(t, st.last_heading_t_s),
                "obstacles": _age_s(t, self._boxes_t_s),
                "people": _age_s(t, self._people_t_s),
            },
            "person_m": near,
            "person_alert": (near is not None and near <= radius)
            or (tick.reason is not None and tick.reason.value == "person"),
            "people": self._people_on_map(t, st.pose),
            "path_version": self._path_version,
            "path": self._path,
            "finished": self._finished,
        }
        with self._lock:
            self._state = state
            self._seq += 1
        self._pace(t)

    def _pace(self, t_s: float) -> None:
        """Keep run time at `speed` x wall time (no pacing at speed 0); sleeping here blocks only the run's thread."""
        if self.speed <= 0.0:
            return
        now = time.monotonic()
        if self._wall0 is None:
            self._wall0, self._sim0 = now, t_s
            return
        ahead = (t_s - self._sim0) / self.speed - (now - self._wall0)
        if ahead > 0.0:
            self._stopping.wait(ahead)
        elif ahead < -1.0:  # fell behind (slow machine, paused process): catch up from here, don't sprint
            self._wall0, self._sim0 = now, t_s

    # ------------------------------------------------------------------ server side
    def _serve_thread(self) -> None:
        loop = asyncio.new_event_loop()
        self._loop = loop
        try:
            loop.run_until_complete(self._main())
        except BaseException as err:  # reported to start() when it happens before the server is up
            self._error = err
            self._ready.set()
        finally:
            loop.close()
            self._stopped.set()

    def _authorized(self, path: str) -> bool:
        if self.token is None:
            return True
        given = parse_qs(urlsplit(path).query).get("token", [""])[0]
        return hmac.compare_digest(given.encode(), self.token.encode())

    async def _main(self) -> None:
        from websockets.asyncio.server import broadcast, serve
        from websockets.datastructures import Headers
        from websockets.http11 import Response

        static = resources.files("forestnav.dashboard") / "static"
        clients: set[Any] = set()

        def process_request(connection: Any, request: Any) -> Any:
            if not self._authorized(request.path):
                return connection.respond(HTTPStatus.FORBIDDEN, "forbidden: this dashboard needs ?token=...\n")
            route = urlsplit(request.path).path
            if route == "/ws":
                return None  # go on with the WebSocket handshake
            if route in STATIC:
                name, ctype = STATIC[route]
                body = (static / name).read_bytes()
                headers = Headers(
                    [("Content-Type", ctype), ("Content-Length", str(len(body))), ("Cache-Control", "no-store")]
                )
                return Response(HTTPStatus.OK.value, "OK", headers, body)
            return connection.respond(HTTPStatus.NOT_FOUND, "not found\n")

        async def handler(ws: Any) -> None:
            clients.add(ws)
            self.clients = len(clients)
            try:
                await ws.send(self._mission_json)
                async for text in ws:
                    self._command(text)
            finally:
                clients.discard(ws)
                self.clients = len(clients)

        async with serve(handler, self.host, self.port, process_request=process_request) as server:
            self.port = next(iter(server.sockets)).getsockname()[1]  # the real port when asked for 0
            self._ready.set()
            period = 1.0 / self.rate_hz
            sent = -1
            while not self._stopping.is_set():
                await asyncio.sleep(period)
                with self._lock:
                    seq, state = self._seq, self._state
                if state is not None and seq != sent and clients:
                    sent = seq
                    broadcast(clients, json.dumps(state))
            for ws in list(clients):
                with contextlib.suppress(Exception):
                    await ws.close()

    def _command(self, text: Any) -> None:
        try:
            msg = json.loads(text)
        except (TypeError, ValueError):
            return
        kind = msg.get("type") if isinstance(msg, dict) else None
        if kind == "estop":
            self.estop.press()
        elif kind == "reset":
            self.estop.reset()
        elif kind in COMMANDS and self.on_command is not None:
            self.on_command(kind)
