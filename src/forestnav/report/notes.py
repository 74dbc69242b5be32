"""The goals a planner moved, read from the navigator's notes (the run summary's `notes`).

A planner moves a goal that lies inside an obstacle back along its line to a free point
(planning/astar.py, planning/bug.py) and says so in `last_note`; the navigator keeps the note,
prefixed with the goal's number counted from 1 ("goal 2: goal (15.00, 12.00) m inside an obstacle; ...").
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass

_NUM = r"(-?\d+(?:\.\d+)?)"
# the planners' note (planning/astar.py, planning/bug.py) as the navigator prefixes it with "goal N: "
_MOVED = re.compile(
    rf"goal (\d+): .*?goal \({_NUM}, {_NUM}\) m (inside an obstacle); moved {_NUM} m back along the line "
    rf"to \({_NUM}, {_NUM}\) m"
)


@dataclass(frozen=True)
class MovedGoal:
    goal: int  # numbered from 1, as in the note
    from_xy_m: tuple[float, float]
    to_xy_m: tuple[float, float]
    distance_m: float
    reason: str


def moved_goals(notes: Iterable[str]) -> list[MovedGoal]:
    """The goals the planner moved, from the navigator's notes (the first move of each goal)."""
    out: dict[int, MovedGoal] = {}
    for note in notes:
        m = _MOVED.search(note)
        if m is None:
            continue
        g = int(m.group(1))
        if g not in out:
            fx, fy, reason, d, tx, ty = m.group(2), m.group(3), m.group(4), m.group(5), m.group(6), m.group(7)
            out[g] = MovedGoal(g, (float(fx), float(fy)), (float(tx), float(ty)), float(d), reason)
    return list(out.values())
