"""Reachable free space and its frontier: the sub-goal candidates of section 3.2.

The paper keeps "only the most marginal grid units in the collision-free space" as sub-goal
candidates. Here that is the frontier of the free space the robot can actually reach:

* reachable (``antnav.services.common.reach``): FREE cells connected to the robot's cell by
  8-connected moves without corner cutting (a diagonal move needs both orthogonal neighbours
  passable), the same motion rule as every planner (docs/conventions.md, "Paths"). The robot's cell is the start even if it is
  EXPANDED (a robot that drifted into the safety margin can still leave it), and counts as
  passable for the corner test of the first move, exactly as ``antnav.services.planner.base.traversable``.
* frontier: a reachable FREE cell, other than the robot's own cell, that lies on the border of
  the square or has an UNKNOWN cell among its eight neighbours. Beyond such a cell lies space
  the scan has not shown, which is where progress towards a goal outside the square happens.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from antnav.services.common.grid import FREE, UNKNOWN
from antnav.services.subgoal.errors import SubgoalError

@njit(cache=True)
def _frontier(cells, reach, r0, c0):
    n_rows, n_cols = cells.shape
    out = np.zeros((n_rows, n_cols), dtype=np.bool_)
    for r in range(n_rows):
        for c in range(n_cols):
            if not reach[r, c] or cells[r, c] != FREE or (r == r0 and c == c0):
                continue
            if r == 0 or c == 0 or r == n_rows - 1 or c == n_cols - 1:
                out[r, c] = True
                continue
            for dr in range(-1, 2):
                for dc in range(-1, 2):
                    if cells[r + dr, c + dc] == UNKNOWN:
                        out[r, c] = True
    return out


def frontier(cells: np.ndarray, reach: np.ndarray, robot: tuple[int, int]) -> np.ndarray:
    """(H, W) bool: the sub-goal candidates, i.e. the frontier cells of the reachable free space.

    ``reach`` is the mask from ``reachable``; ``robot`` is the robot's cell, never a candidate.
    """
    grid = np.asarray(cells)
    rmask = np.asarray(reach)
    if grid.ndim != 2 or not np.issubdtype(grid.dtype, np.integer):
        raise SubgoalError(f"cells must be a 2-D integer array, got {grid.dtype} {grid.shape}")
    if rmask.shape != grid.shape or rmask.dtype != np.bool_:
        raise SubgoalError(
            f"reach must be a bool array of shape {grid.shape}, got {rmask.dtype} {rmask.shape}"
        )
    try:
        r0, c0 = (int(v) for v in robot)
    except (TypeError, ValueError):
        raise SubgoalError(f"robot must be a (row, col) pair, got {robot!r}") from None
    return _frontier(np.ascontiguousarray(grid, dtype=np.int8), np.ascontiguousarray(rmask), r0, c0)
