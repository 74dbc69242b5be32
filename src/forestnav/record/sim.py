"""Recording a simulated run: the simulator's callbacks feed a RunRecorder.

`SimRecording(scenario, path, profile=run_profile(scenario, controller, planner))` gives `on_tick`
and `on_measurements` for `forestnav.sim.runner.simulate`. It records the run's setup (profile,
mission, start), so that `forestnav replay` can re-run its navigator, and adds what only the
simulator knows (true pose and speed, people's true positions). A navigator's occupancy grid is
recorded through `grid_source`; without one, the report rebuilds the map from the recorded LiDAR boxes.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

from forestnav.config.profile import MachineProfile
from forestnav.control.common import distance_to_segment
from forestnav.core.angles import wrap_pi
from forestnav.core.types import MagField, Measurement, Pose2D
from forestnav.geo.frames import magnetic_north_yaw_rad
from forestnav.navigator import Tick
from forestnav.planning.mission import Phase
from forestnav.record.writer import GridLike, Obstacle2D, RunRecorder
from forestnav.safety.supervisor import Action
from forestnav.sim.runner import run_profile
from forestnav.sim.scenario import Scenario
from forestnav.sim.world import World

PEOPLE_PERIOD_S = 0.1  # true people positions at the people sensor's usual rate


def compass_heading(scenario: Scenario) -> Callable[[MagField], float]:
    """Heading from one magnetometer sample alone (level, calibrated): the raw heading the filter smooths."""
    s = scenario.world.sensors
    north = magnetic_north_yaw_rad(s.mag.declination_rad, scenario.frame.convergence_rad)
    import numpy as np

    inv = np.linalg.inv(np.array(s.mag.soft_iron, dtype=float))
    h = s.mag.hard_iron_ut
    (a00, a01, a02), (a10, a11, a12) = (float(v) for v in inv[0]), (float(v) for v in inv[1])

    def heading(m: MagField) -> float:
        d0, d1, d2 = m.field_ut[0] - h[0], m.field_ut[1] - h[1], m.field_ut[2] - h[2]
        bx = a00 * d0 + a01 * d1 + a02 * d2
        by = a10 * d0 + a11 * d1 + a12 * d2
        return wrap_pi(north - math.atan2(by, bx))

    return heading


class SimRecording:
    """Callbacks for `simulate` that write the run to an MCAP file; call `close` in a `finally`."""

    def __init__(
        self,
        scenario: Scenario,
        path: str,
        *,
        run_info: dict[str, str] | None = None,
        grid_source: Callable[[], GridLike | None] | None = None,
        background: bool = True,
        profile: MachineProfile | None = None,
    ) -> None:
        """`profile`: the one the run assembles its navigator from (`run_profile(scenario, controller, planner)`);
        None: the scenario's own plugins, as `simulate` without overrides uses them."""
        self.scenario = scenario
        self.recorder = RunRecorder(
            path,
            run_info={"scenario": scenario.name, "source": scenario.source, **(run_info or {})},
            compass=compass_heading(scenario),
            background=background,
        )
        self._world = World(list(scenario.world.obstacles), list(scenario.world.people))
        self._grid_source = grid_source
        self._last_people_t = -math.inf
        self._last_true: Pose2D | None = None
        self._last_true_t = 0.0
        self._last_t = 0.0
        start = scenario.world.start  # where simulate starts the first line
        self.recorder.setup(
            profile=profile if profile is not None else run_profile(scenario),
            mission=scenario.mission,
            start_xy=(start.x_m, start.y_m),
        )
        self.recorder.mission(
            scenario=scenario.name,
            datum=scenario.mission.datum,
            start=scenario.start,
            waypoints=scenario.waypoints,
            obstacles=[Obstacle2D(tuple(zip(*o.geometry.exterior.xy, strict=True))) for o in scenario.world.obstacles],
            people_paths=[p.path for p in scenario.world.people],
            person_stop_radius_m=scenario.profile.safety.person_stop_radius_m,
            lidar_fwd_m=scenario.world.sensors.lidar.mount_fwd_m,
        )

    def on_measurements(self, t_s: float, measurements: Sequence[Measurement]) -> None:
        self.recorder.measurements(t_s, measurements)

    def on_tick(self, tick: Tick, true_pose: Pose2D) -> None:
        t = tick.t_s
        # the true speed from successive true poses: the runner hands over the pose, not the drive train
        dt = t - self._last_true_t
        v = w = 0.0
        if self._last_true is not None and dt > 0.0:
            lp = self._last_true
            v = math.hypot(true_pose.x_m - lp.x_m, true_pose.y_m - lp.y_m) / dt
            heading = math.atan2(true_pose.y_m - lp.y_m, true_pose.x_m - lp.x_m)
            if v > 1e-6 and math.cos(heading - true_pose.yaw_rad) < 0.0:
                v = -v
            w = wrap_pi(true_pose.yaw_rad - lp.yaw_rad) / dt
        self._last_true, self._last_true_t = true_pose, t
        cte = None
        seg = tick.segment  # the waypoint-to-waypoint line, not the planned leg: as the run's metrics score it
        if tick.phase is Phase.TRACK and tick.action is not Action.STOP and seg is not None:
            cte = distance_to_segment(seg, true_pose.x_m, true_pose.y_m)
        self.recorder.tick(tick, true_pose=true_pose, true_v_mps=v, true_w_radps=w, cte_m=cte)
        if self._world.people and t - self._last_people_t >= PEOPLE_PERIOD_S - 1e-9:
            self._last_people_t = t
            self.recorder.people_truth(t, self._world.people_positions(t))
        if self._grid_source is not None and (grid := self._grid_source()) is not None:
            self.recorder.grid(t, grid)
        self._last_t = t

    def close(self, summary: dict[str, Any] | None = None, error: BaseException | None = None) -> None:
        grid = self._grid_source() if self._grid_source is not None else None
        try:
            if grid is not None and not self.recorder.closed:
                self.recorder.grid(self._last_t, grid, force=True)  # the map at the end, for the report
        finally:
            self.recorder.close(summary, error)
