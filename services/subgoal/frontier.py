"""Reachable free space and its frontier: the sub-goal candidates of section 3.2.

The paper keeps "only the most marginal grid units in the collision-free space" as sub-goal
candidates. Here that is the frontier of the free space the robot can actually reach:

* reachable: FREE cells connected to the robot's cell by 8-connected moves without corner
  cutting (a diagonal move needs both orthogonal neighbours passable), the same motion rule as
  every planner (docs/conventions.md, "Paths"). The robot's cell is the start even if it is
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

# 8-connected moves, (drow, dcol); diagonals are checked for corner cutting.
_MOVES = np.array(
    [(0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1)], dtype=np.int64
)


@njit(cache=True)
def _flood(passable, r0, c0, moves):
    n_rows, n_cols = passable.shape
    seen = np.zeros((n_rows, n_cols), dtype=np.bool_)
    queue = np.empty(n_rows * n_cols, dtype=np.int64)
    seen[r0, c0] = True
    queue[0] = r0 * n_cols + c0
    head = 0
    tail = 1
    while head < tail:
        r = queue[head] // n_cols
        c = queue[head] % n_cols
        head += 1
        for k in range(moves.shape[0]):
            dr = moves[k, 0]
            dc = moves[k, 1]
            rr = r + dr
            cc = c + dc
            if rr < 0 or rr >= n_rows or cc < 0 or cc >= n_cols:
                continue
            if seen[rr, cc] or not passable[rr, cc]:
                continue
            if dr != 0 and dc != 0 and not (passable[r + dr, c] and passable[r, c + dc]):
                continue  # no corner cutting
            seen[rr, cc] = True
            queue[tail] = rr * n_cols + cc
            tail += 1
    return seen


def reachable(passable: np.ndarray, start: tuple[int, int]) -> np.ndarray:
    """(H, W) bool: the cells reachable from ``start`` through ``passable`` cells.

    8-connected, no corner cutting. ``start`` is always reachable and counts as passable itself
    (so a start in the expansion margin can be left). Raises ``SubgoalError`` for a mask that is
    not 2-D boolean or a start outside it.
    """
    mask = np.asarray(passable)
    if mask.ndim != 2 or mask.dtype != np.bool_ or mask.size == 0:
        raise SubgoalError(f"passable must be a non-empty 2-D bool array, got {mask.dtype} {mask.shape}")
    try:
        r0, c0 = (int(v) for v in start)
    except (TypeError, ValueError):
        raise SubgoalError(f"start must be a (row, col) pair, got {start!r}") from None
    if not (0 <= r0 < mask.shape[0] and 0 <= c0 < mask.shape[1]):
        raise SubgoalError(f"start {(r0, c0)} is outside the {mask.shape[0]}x{mask.shape[1]} grid")
    grid = np.array(mask, dtype=np.bool_, copy=True)
    grid[r0, c0] = True
    return _flood(grid, r0, c0, _MOVES)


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
