"""The finish rule of the sub-goal stage: when a goal counts as reached, and where to drive before.

The goal's ``tolerance`` is the circle the robot builder asks the robot to end in; the stage judges
by the estimated pose (odometry), which drifts from the true one. Stopping the moment the estimate
enters the circle leaves the robot on its edge, and any odometry error can put the true pose
outside it. So, with ``d`` the estimated distance from the robot to the goal and ``tol`` the
goal's tolerance:

* ``d > tol``: outside; the cost function chooses the sub-goal (``finish`` returns None).
* ``d <= finish_fraction * tol``: reached (the finish radius; the rest of the tolerance is the
  margin for odometry error).
* otherwise (inside the tolerance, outside the finish radius) the robot drives on to the goal's
  cell, unless it can get no closer on the grid, and then it is reached as well: the goal's cell is
  the robot's own, or it is not a FREE cell reachable from the robot (in the safety margin of a
  wall, occupied, unknown, walled off, outside the grid), or the robot's own cell is not
  traversable.

The rule reads only the grid, the goal and the parameter (no history), so it cannot hover: every
answer inside the tolerance is either "reached" or a drive to a reachable FREE goal cell other
than the robot's, and the shared follower stops only within ``goal_tolerance`` (0.05 m) of that
cell's centre, which is inside the cell on cells of 0.1 m or more and within the finish radius
(0.05 + res / sqrt 2 <= 0.15 m) on finer ones with the defaults. ``finish_fraction = 1`` is the
rule before this one (reached as soon as the estimate is inside the tolerance).
Pure: no transport imports.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from antnav.services.common.grid import CELL_NAMES, EXPANDED, FREE, LocalGrid
from antnav.services.common.reach import reachable


@dataclass(frozen=True)
class Finish:
    """The rule's answer inside the tolerance: reached (``reason`` says why when it is not the
    finish radius), or drive on to the goal's cell ``(row, col)``."""

    reached: bool
    row: int = -1
    col: int = -1
    reason: str = ""


def finish(grid: LocalGrid, pose_xy: tuple[float, float], goal_xy: tuple[float, float], tolerance: float,
           finish_fraction: float) -> Finish | None:
    """The finish rule (module docstring): None outside the tolerance, else a `Finish`."""
    d = math.hypot(goal_xy[0] - pose_xy[0], goal_xy[1] - pose_xy[1])
    if d > tolerance:
        return None
    if d <= finish_fraction * tolerance:
        return Finish(True)
    r0, c0 = int(grid.robot_row), int(grid.robot_col)
    cells = np.asarray(grid.cells)
    cell = grid.cell_of(*goal_xy)
    if cell is None:
        return Finish(True, reason="inside the tolerance; the goal is outside the local grid")
    row, col = int(cell[0]), int(cell[1])
    if (row, col) == (r0, c0):
        return Finish(True, reason="inside the tolerance, in the goal's cell: the grid brings the robot no closer")
    if not grid.inside(r0, c0) or cells[r0, c0] not in (FREE, EXPANDED):
        return Finish(True, reason="inside the tolerance; the robot's cell is not traversable")
    free = cells == FREE
    if not (free[row, col] and reachable(free, (r0, c0))[row, col]):
        what = CELL_NAMES.get(int(cells[row, col]), "?") if not free[row, col] else "walled off"
        return Finish(True, reason=f"inside the tolerance; the goal's cell is {what}: the grid brings the robot "
                                   "no closer")
    return Finish(False, row, col)
