"""The Planner protocol and its registry.

A planner turns the straight reference segment into a drivable polyline that avoids
what the map knows about. `straight` is the no-map planner of the foundation.

`world_map` is a `forestnav.mapping.grid.OccupancyGrid` (or None when there is no map; the
map-based planners then return the straight line). After each `plan` a planner's
`last_note` says, in one line, anything the caller should report (a goal moved out of an
obstacle, a start moved out of a safety zone); it is "" otherwise.

The map-based planners are registered through small factories that import their module on
first use, so selecting `straight` never loads numba; each factory's `config_type` is the
dataclass of the parameters a profile gives under `planners: {NAME: {...}}`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

from forestnav.core.registry import Registry
from forestnav.core.types import Segment


class Planner(Protocol):
    last_note: str

    def reset(self) -> None: ...

    def plan(self, start_xy: tuple[float, float], segment: Segment, world_map: Any) -> list[tuple[float, float]]:
        """Polyline from `start_xy` to the segment's end; raises NoPathError when none exists."""
        ...


PLANNERS: Registry[Planner] = Registry("planner")


@PLANNERS.register("straight")
class StraightPlanner:
    """The segment itself: no map, no detour."""

    def __init__(self) -> None:
        self.last_note = ""

    def reset(self) -> None:
        pass

    def plan(self, start_xy: tuple[float, float], segment: Segment, world_map: Any) -> list[tuple[float, float]]:
        return [(segment.x0_m, segment.y0_m), (segment.x1_m, segment.y1_m)]


ASTAR_WEIGHT_SETS = ("line", "thesis", "exact")  # the names of forestnav.planning.astar.WEIGHT_SETS


@dataclass(frozen=True)
class AStarConfig:
    """`astar` parameters: a named weight set (the line cost, or the thesis's heuristic, §5.2.2.1), optional
    heuristic weights in place of the set's, and the path smoothing.

    `weight_set` "line" (the default) charges each step for its distance from the reference line, so a detour
    returns to the line right after the obstacle; "thesis" is the thesis's heuristic (0.5, 8, 0.5) with no line
    cost; "exact" the shortest path. A profile that gives `weights` and no `weight_set` (as every profile did
    before the sets) keeps its old meaning: those heuristic weights, no line cost."""

    weight_set: str | None = None  # line (g charges line distance), thesis, exact; null: line (thesis if `weights`)
    weights: tuple[float, float, float] | None = None  # h's We (goal), Wo (1/obstacle), Wl (line); null: the set's
    line_cost: float | None = None  # Wc: a step costs length*(1 + Wc*(cells off the line - 0.5)); null: the set's (0.1)
    smoothing_tolerance_cells: float = 2.0  # round_edges keeps the path within this of the grid path

    def __post_init__(self) -> None:
        if self.weight_set is not None and self.weight_set not in ASTAR_WEIGHT_SETS:
            raise ValueError(f"weight_set must be one of {', '.join(ASTAR_WEIGHT_SETS)}, got {self.weight_set!r}")
        if self.weights is not None and not all(math.isfinite(w) and w >= 0.0 for w in self.weights):
            raise ValueError(f"weights must be finite and >= 0, got {list(self.weights)}")
        if self.line_cost is not None and not (math.isfinite(self.line_cost) and self.line_cost >= 0.0):
            raise ValueError(f"line_cost must be finite and >= 0, got {self.line_cost}")
        if not self.smoothing_tolerance_cells >= 0.0:
            raise ValueError("smoothing_tolerance_cells must be >= 0")

    @property
    def set_name(self) -> str:
        """The weight set in force: the one named, else "thesis" when `weights` is given, else "line"."""
        if self.weight_set is not None:
            return self.weight_set
        return "thesis" if self.weights is not None else "line"


@dataclass(frozen=True)
class DStarLiteConfig:
    """`dstar_lite` parameters."""

    smoothing_tolerance_cells: float = 2.0  # round_edges keeps the path within this of the grid path

    def __post_init__(self) -> None:
        if not self.smoothing_tolerance_cells >= 0.0:
            raise ValueError("smoothing_tolerance_cells must be >= 0")


class _PlannerFactory:
    """A registry factory that imports its planner's module on first use and declares its config type
    (looked up lazily too: bug's and vector_field's live in their own, heavier, modules)."""

    def __init__(self, build: Callable[[Any], Planner], config_type: Callable[[], type]) -> None:
        self._build = build
        self._config_type = config_type

    @property
    def config_type(self) -> type:
        return self._config_type()

    def __call__(self, config: Any = None) -> Planner:
        return self._build(config if config is not None else self.config_type())


def _astar(cfg: AStarConfig) -> Planner:
    from forestnav.planning.astar import AStarPlanner, astar_weights

    return AStarPlanner(astar_weights(cfg), cfg.smoothing_tolerance_cells)


def _dstar_lite(cfg: DStarLiteConfig) -> Planner:
    from forestnav.planning.dstar_lite import DStarLitePlanner

    return DStarLitePlanner(cfg.smoothing_tolerance_cells)


def _bug(cfg: Any) -> Planner:
    from forestnav.planning.bug import BugPlanner

    return BugPlanner(cfg)


def _vector_field(cfg: Any) -> Planner:
    from forestnav.planning.vector_field_planner import VectorFieldPlanner

    return VectorFieldPlanner(cfg)


def _bug_config() -> type:
    from forestnav.planning.bug import BugConfig

    return BugConfig


def _vector_field_config() -> type:
    from forestnav.planning.vector_field_planner import VectorFieldConfig

    return VectorFieldConfig


PLANNERS.register("astar")(_PlannerFactory(_astar, lambda: AStarConfig))
PLANNERS.register("dstar_lite")(_PlannerFactory(_dstar_lite, lambda: DStarLiteConfig))
PLANNERS.register("bug")(_PlannerFactory(_bug, _bug_config))
PLANNERS.register("vector_field")(_PlannerFactory(_vector_field, _vector_field_config))


def warm_up() -> None:
    """Compile the grid planners' numba kernels (or load them from cache); call once at start-up."""
    from forestnav.planning.astar import warm_up as _warm

    _warm()
