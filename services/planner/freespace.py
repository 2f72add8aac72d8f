"""The freespace-assumption replanning reference: D* Lite's behaviour on the memory's map.

Planning with the freespace assumption (Koenig, Tovey, Smirnov; the behaviour of D* Lite): the
robot moves along a shortest path to the goal on what it knows, with every unknown cell assumed
free, and replans whenever the map changes. Here each ``plan()`` computes the goal-distance field
(``antnav.services.common.field``, the one the sub-goal stage reads) on ``cells`` with OCCUPIED
and EXPANDED blocked, FREE and UNKNOWN passable, and walks down it from the start: from every
cell, the first move in the order of ``MOVES`` (east, then counter-clockwise) whose cost plus the
neighbour's distance equals the cell's distance. A walk down an unchanged field from the next cell
is the rest of the same walk, so replanning at every step changes the path only where the map
changed, as D* Lite's repairs do; what differs from D* Lite is the work, not the moves.

The start must be FREE or EXPANDED like every planner's; the goal may be FREE or UNKNOWN (a
goal not seen yet is assumed reachable), never OCCUPIED or EXPANDED.

``scope = "map"``: the grid-world runner gives this planner the memory's whole map and the goal
(no sub-goal); given a local grid and a sub-goal, as the planner service does, it plans on the
local grid with unknown cells assumed free. Deterministic: ``rng`` is ignored.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from antnav.services.common.field import SQRT2, field_on_map
from antnav.services.common.grid import CELL_NAMES, EXPANDED, FREE, MOVES, OCCUPIED
from antnav.services.planner.base import PlanResult, PlanStatus, _as_cell, check_grid

# Two path costs closer than this (relative) are equal when the walk picks its move.
_TIE_RTOL = 1e-9


@dataclass(frozen=True)
class FreespaceParams:
    """No parameters: the reference is the plain shortest path under the freespace assumption."""


class FreespacePlanner:
    """Shortest path with unknown cells assumed free (name ``freespace``, scope ``map``)."""

    name = "freespace"
    deterministic = True  # never draws from rng: the planner stage passes None (base.Planner)
    scope = "map"
    Params = FreespaceParams

    def __init__(self, params: FreespaceParams | None = None):
        self.params = params if params is not None else FreespaceParams()

    def plan(self, cells: np.ndarray, start: tuple[int, int], goal: tuple[int, int],
             rng: np.random.Generator) -> PlanResult:
        arr = check_grid(cells)
        (sr, sc), (gr, gc) = _as_cell(start, "start"), _as_cell(goal, "goal")
        n_rows, n_cols = arr.shape
        if not (0 <= sr < n_rows and 0 <= sc < n_cols):
            return PlanResult.failure(PlanStatus.START_BLOCKED, f"start {(sr, sc)} is outside the {n_rows}x{n_cols} grid")
        if not (0 <= gr < n_rows and 0 <= gc < n_cols):
            return PlanResult.failure(PlanStatus.GOAL_BLOCKED, f"goal {(gr, gc)} is outside the {n_rows}x{n_cols} grid")
        blocked = (arr == OCCUPIED) | (arr == EXPANDED)
        if arr[sr, sc] not in (FREE, EXPANDED):  # the robot's own cell is always seen
            code = int(arr[sr, sc])
            return PlanResult.failure(PlanStatus.START_BLOCKED, f"start {(sr, sc)} is {CELL_NAMES.get(code, code)}")
        if blocked[gr, gc]:
            code = int(arr[gr, gc])
            return PlanResult.failure(PlanStatus.GOAL_BLOCKED, f"goal {(gr, gc)} is {CELL_NAMES.get(code, code)}")
        blocked[sr, sc] = False  # a start in the margin may be left
        # Cell units: x = column, y = row, so that map cell (r, c) is the field's cell (r, c).
        field = field_on_map(blocked, 0.0, 0.0, 1.0, (float(gc), float(gr)), keep=(sr, sr + 1, sc, sc + 1))
        path = descend(field, (sr, sc))
        if path is None:
            return PlanResult.failure(PlanStatus.NO_PATH, f"the goal {(gr, gc)} is walled off from {(sr, sc)}")
        return PlanResult.success(path, iterations=len(path))

    def warmup(self) -> None:
        """Compile (or load from numba's cache) the field kernel before the first timed call."""
        warmup()


def descend(field, start: tuple[int, int]) -> np.ndarray | None:
    """The walk down ``field`` (a ``GoalField`` in cell units) from map cell ``start`` to the goal,
    (k, 2) int64 map cells, or None when the start has no way to the goal."""
    dist, passable = field.dist, field.passable
    h, w = dist.shape
    r, c = start[0] - field.row0, start[1] - field.col0
    if not math.isfinite(dist[r, c]):
        return None
    path = [(r, c)]
    while dist[r, c] > 0.0:
        d = dist[r, c]
        for dr, dc in MOVES:
            rr, cc = r + int(dr), c + int(dc)
            if not (0 <= rr < h and 0 <= cc < w) or not passable[rr, cc]:
                continue
            if dr and dc and not (passable[r + dr, c] and passable[r, c + dc]):
                continue
            if dist[rr, cc] + (SQRT2 if dr and dc else 1.0) <= d + _TIE_RTOL * max(1.0, d):
                r, c = rr, cc
                break
        else:  # unreachable for a field computed by goal_distance; keeps the loop finite
            return None
        path.append((r, c))
    return np.array(path, dtype=np.int64) + np.array([field.row0, field.col0])


def warmup() -> None:
    """Compile (or load from numba's cache) the field kernel."""
    FreespacePlanner().plan(np.zeros((3, 3), np.int8), (0, 0), (2, 2), np.random.default_rng(0))
