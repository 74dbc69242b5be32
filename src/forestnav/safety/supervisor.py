"""The safety gate: a pure decision from this tick's inputs to an action, a limited command and a reason.

Shaped like Nav2's collision monitor: the navigator asks, the supervisor answers
(`Action.STOP` with a zero command, `SLOW` with a capped one, or `GO`). What must
persist between ticks (the e-stop latch, when a person was last too close, since when
the fix has been poor) is a `SafetyMemory` passed in and returned, so the function holds
no state and every decision can be replayed from its inputs.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from forestnav.core.types import ZERO_TWIST, FixMode, ObstacleBox, PersonDetection, State, Twist


class Action(enum.Enum):
    GO = "go"
    SLOW = "slow"
    STOP = "stop"


class StopReason(enum.Enum):
    """Why the supervisor stopped or slowed the machine; counted by value in the run summary."""

    ESTOP = "estop"
    LINK = "link_lost"
    PERSON = "person"
    OBSTACLE = "obstacle"
    GEOFENCE = "geofence"
    STALE_GNSS = "stale_gnss"
    STALE_HEADING = "stale_heading"
    STALE_OBSTACLES = "stale_obstacles"
    STALE_PEOPLE = "stale_people"
    POOR_FIX = "poor_fix"
    NO_STATE = "no_state"
    NO_PATH = "no_path"
    PAUSED = "paused"  # the runtime is not RUNNING (waiting, ready, paused): the machine is held


@dataclass(frozen=True)
class SafetyConfig:
    """Distances, speeds and timeouts of the safety gate."""

    person_stop_radius_m: float = 5.0  # no person may be this close while the machine moves
    person_stop_margin_m: float = 2.0  # stop this much farther out: detection latency, braking, a walking person
    person_slow_radius_m: float = 10.0  # between the stop distance and this, speed is capped
    person_slow_speed_mps: float = 0.3  # the cap in the slow zone
    person_hold_s: float = 2.0  # stay stopped until no person has been too close for this long
    obstacle_stop_distance_m: float = 0.35  # stop when an obstacle box is this close ahead of the front, at rest ...
    obstacle_stop_time_s: float = 0.75  # ... plus this many seconds of travel at the commanded speed (lag, latency)
    obstacle_release_speed_mps: float = 0.8  # after such a stop, go on only once the corridor is clear for this speed
    spin_margin_m: float = 0.3  # turning in place needs this much room beyond the circle the corners sweep
    corridor_margin_m: float = 0.2  # added to the half width to make the corridor checked ahead
    gnss_timeout_s: float = 1.0  # no GNSS fix for longer -> stop
    heading_timeout_s: float = 0.5  # no absolute heading for longer -> stop
    obstacles_timeout_s: float = 1.0  # no LiDAR detections message for longer -> stop
    people_timeout_s: float = 1.0  # no person-detector message (even an empty one) for longer -> stop
    degraded_speed_mps: float = 0.4  # speed cap while RTK fixed is lost
    float_stop_after_s: float | None = None  # stop when RTK float lasts longer than this (None: never)
    single_stop_after_s: float = 5.0  # stop when only a single-point/DGPS fix lasts longer than this
    geofence_lookahead_s: float = 1.0  # the footprint where the command would take it this soon must stay inside

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if value is not None and value < 0.0:
                raise ValueError(f"{name} must not be negative")

    @property
    def person_stop_distance_m(self) -> float:
        return self.person_stop_radius_m + self.person_stop_margin_m


@dataclass(frozen=True)
class SafetyMemory:
    """What the supervisor remembers between ticks."""

    estop_latched: bool = False
    person_close_s: float | None = None  # when a person was last inside the stop distance
    degraded_since_s: float | None = None  # since when the fix has been worse than RTK fixed
    obstacle_held: bool = False  # stopped for an obstacle ahead: no creeping forward until the way is clear


@dataclass(frozen=True)
class SafetyInputs:
    """What the supervisor looks at this tick (all times on the caller's clock)."""

    estop_pressed: bool
    reset_requested: bool
    people: tuple[PersonDetection, ...]
    boxes: tuple[ObstacleBox, ...]  # latest LiDAR boxes, sensor frame
    last_obstacles_t_s: float | None
    lidar_fwd_m: float  # sensor origin ahead of the reference point
    half_length_m: float
    half_width_m: float
    geofence: tuple[tuple[float, float], ...] | None = None  # work-area polygon, local frame
    link_ok: bool = True  # the serial link to the microcontroller is alive
    last_people_t_s: float | None = None  # the person detector's last message; None: never heard


@dataclass(frozen=True)
class Decision:
    """The gate's answer for one tick: what to do, the command to send and why."""

    action: Action
    cmd: Twist
    reason: StopReason | None = None


def _stop(reason: StopReason) -> Decision:
    return Decision(Action.STOP, ZERO_TWIST, reason)


def _projections(corners: list[tuple[float, float]], ax: float, ay: float) -> tuple[float, float]:
    dots = [x * ax + y * ay for x, y in corners]
    return min(dots), max(dots)


def boxes_overlap(a: list[tuple[float, float]], b: list[tuple[float, float]]) -> bool:
    """Separating-axis test for two rectangles given by their corners in order (Gottschalk et al. 1996)."""
    for poly in (a, b):
        for i in range(2):
            (x0, y0), (x1, y1) = poly[i], poly[i + 1]
            ax, ay = y0 - y1, x1 - x0  # an edge normal
            lo_a, hi_a = _projections(a, ax, ay)
            lo_b, hi_b = _projections(b, ax, ay)
            if hi_a < lo_b or hi_b < lo_a:
                return False
    return True


def obstacle_ahead(inputs: SafetyInputs, cfg: SafetyConfig, v_mps: float) -> bool:
    """An obstacle box overlaps the corridor (width + margins, from the middle of the machine to the stop
    distance past its front) in the direction of travel; exact for oriented boxes."""
    reverse = v_mps < 0.0
    half_w = inputs.half_width_m + cfg.corridor_margin_m
    reach = inputs.half_length_m + cfg.obstacle_stop_distance_m + cfg.obstacle_stop_time_s * abs(v_mps)
    x_far = -reach if reverse else reach
    corridor = [(0.0, -half_w), (x_far, -half_w), (x_far, half_w), (0.0, half_w)]
    for b in inputs.boxes:
        bx = b.x_m + inputs.lidar_fwd_m  # box centre in the body frame
        corners = footprint_corners(bx, b.y_m, b.yaw_rad, 0.5 * b.length_m, 0.5 * b.width_m)
        if boxes_overlap(corridor, corners):
            return True
    return False


def room_to_spin(inputs: SafetyInputs, cfg: SafetyConfig) -> bool:
    """No obstacle box reaches into the circle the footprint's corners sweep when turning in place."""
    radius = math.hypot(inputs.half_length_m, inputs.half_width_m) + cfg.spin_margin_m
    for b in inputs.boxes:
        bx = b.x_m + inputs.lidar_fwd_m
        if math.hypot(bx, b.y_m) - 0.5 * math.hypot(b.length_m, b.width_m) < radius:
            return False
    return True


def point_in_polygon(x: float, y: float, poly: tuple[tuple[float, float], ...]) -> bool:
    """Even-odd ray casting (Shimrat 1962); written out because it runs every tick on four points."""
    inside = False
    n = len(poly)
    for i in range(n):
        (x0, y0), (x1, y1) = poly[i], poly[(i + 1) % n]
        if (y0 > y) != (y1 > y) and x < x0 + (y - y0) * (x1 - x0) / (y1 - y0):
            inside = not inside
    return inside


def footprint_corners(x: float, y: float, yaw: float, half_l: float, half_w: float) -> list[tuple[float, float]]:
    c, s = math.cos(yaw), math.sin(yaw)
    return [
        (x + c * px - s * py, y + s * px + c * py)
        for px, py in ((half_l, half_w), (-half_l, half_w), (-half_l, -half_w), (half_l, -half_w))
    ]


def leaves_geofence(state: State, cmd: Twist, inputs: SafetyInputs, cfg: SafetyConfig) -> bool:
    poly = inputs.geofence
    if poly is None:
        return False
    p = state.pose
    dt = cfg.geofence_lookahead_s
    ahead_yaw = p.yaw_rad + cmd.w_radps * dt
    ahead = (p.x_m + cmd.v_mps * dt * math.cos(ahead_yaw), p.y_m + cmd.v_mps * dt * math.sin(ahead_yaw))
    for x, y, yaw in ((p.x_m, p.y_m, p.yaw_rad), (*ahead, ahead_yaw)):
        for cx, cy in footprint_corners(x, y, yaw, inputs.half_length_m, inputs.half_width_m):
            if not point_in_polygon(cx, cy, poly):
                return True
    return False


def cap_speed(cmd: Twist, v_max_mps: float) -> Twist:
    """Cap forward speed, scaling the yaw rate alike so the path's curvature is kept."""
    if abs(cmd.v_mps) <= v_max_mps:
        return cmd
    k = v_max_mps / abs(cmd.v_mps)
    return Twist(cmd.v_mps * k, cmd.w_radps * k)


def decide(
    now_s: float, state: State, inputs: SafetyInputs, cmd: Twist, cfg: SafetyConfig, memory: SafetyMemory
) -> tuple[Decision, SafetyMemory]:
    """The whole safety gate; the most severe reason wins. Returns the decision and the next memory."""
    # E-stop: latched on press, released only by a reset after the button is up.
    latched = memory.estop_latched or inputs.estop_pressed
    if latched and not inputs.estop_pressed and inputs.reset_requested:
        latched = False
    nearest = min((p.range_m for p in inputs.people), default=math.inf)
    person_close = now_s if nearest <= cfg.person_stop_distance_m else memory.person_close_s
    degraded = state.valid and state.last_fix_t_s is not None and state.fix_mode < FixMode.RTK_FIXED
    degraded_since = (memory.degraded_since_s if memory.degraded_since_s is not None else now_s) if degraded else None
    # built directly rather than by dataclasses.replace, which costs ~5 us a call in this 20 Hz loop
    mem = SafetyMemory(latched, person_close, degraded_since, memory.obstacle_held)

    if latched:
        return _stop(StopReason.ESTOP), mem
    if not inputs.link_ok:
        return _stop(StopReason.LINK), mem
    if person_close is not None and now_s - person_close < cfg.person_hold_s:
        return _stop(StopReason.PERSON), mem
    if not state.valid:
        return _stop(StopReason.NO_STATE), mem
    if state.last_fix_t_s is None or now_s - state.last_fix_t_s > cfg.gnss_timeout_s:
        return _stop(StopReason.STALE_GNSS), mem
    if state.last_heading_t_s is None or now_s - state.last_heading_t_s > cfg.heading_timeout_s:
        return _stop(StopReason.STALE_HEADING), mem
    if inputs.last_obstacles_t_s is None or now_s - inputs.last_obstacles_t_s > cfg.obstacles_timeout_s:
        return _stop(StopReason.STALE_OBSTACLES), mem
    if inputs.last_people_t_s is None or now_s - inputs.last_people_t_s > cfg.people_timeout_s:
        return _stop(StopReason.STALE_PEOPLE), mem  # a dead camera must not leave the machine blind to people
    if degraded_since is not None:
        limit = cfg.float_stop_after_s if state.fix_mode == FixMode.RTK_FLOAT else cfg.single_stop_after_s
        if limit is not None and now_s - degraded_since > limit:
            return _stop(StopReason.POOR_FIX), mem
    if leaves_geofence(state, cmd, inputs, cfg):
        return _stop(StopReason.GEOFENCE), mem
    if cmd.v_mps != 0.0:
        # Hysteresis: once held, the corridor must be clear at the release speed's distance, so a stop
        # followed by a slow restart cannot inch the machine towards the obstacle.
        probe_v = math.copysign(max(abs(cmd.v_mps), cfg.obstacle_release_speed_mps), cmd.v_mps)
        blocked = obstacle_ahead(inputs, cfg, probe_v if memory.obstacle_held else cmd.v_mps)
        mem = SafetyMemory(latched, person_close, degraded_since, blocked)
        if blocked:
            if cmd.w_radps != 0.0 and room_to_spin(inputs, cfg):  # no way forward; turn in place towards a detour
                return Decision(Action.SLOW, Twist(0.0, cmd.w_radps), StopReason.OBSTACLE), mem
            return _stop(StopReason.OBSTACLE), mem
    if cmd.v_mps == 0.0 and cmd.w_radps != 0.0 and not room_to_spin(inputs, cfg):
        return _stop(StopReason.OBSTACLE), mem
    slow: list[tuple[float, StopReason]] = []
    if nearest <= cfg.person_slow_radius_m:
        slow.append((cfg.person_slow_speed_mps, StopReason.PERSON))
    if degraded_since is not None:
        slow.append((cfg.degraded_speed_mps, StopReason.POOR_FIX))
    if slow:
        v_max, reason = min(slow, key=lambda s: s[0])
        if abs(cmd.v_mps) > v_max:
            return Decision(Action.SLOW, cap_speed(cmd, v_max), reason), mem
    return Decision(Action.GO, cmd, None), mem
