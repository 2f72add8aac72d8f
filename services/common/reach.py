"""Reachability on a grid: which cells a robot can get to from a cell, by the stack's motion rule.

8-connected moves without corner cutting (a diagonal move needs both orthogonal neighbours
passable), as every planner moves (docs/conventions.md, "Paths"). Shared by the sub-goal's
candidates (the reachable frontier) and by the planners that must tell "no path at all" from
"not found" (``antnav.services.planner.base.failure_status``).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from antnav.services.common.grid import MOVES, GridError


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
    (so a start in the expansion margin can be left). Raises ``GridError`` for a mask that is
    not 2-D boolean or a start outside it.
    """
    mask = np.asarray(passable)
    if mask.ndim != 2 or mask.dtype != np.bool_ or mask.size == 0:
        raise GridError(f"passable must be a non-empty 2-D bool array, got {mask.dtype} {mask.shape}")
    try:
        r0, c0 = (int(v) for v in start)
    except (TypeError, ValueError):
        raise GridError(f"start must be a (row, col) pair, got {start!r}") from None
    if not (0 <= r0 < mask.shape[0] and 0 <= c0 < mask.shape[1]):
        raise GridError(f"start {(r0, c0)} is outside the {mask.shape[0]}x{mask.shape[1]} grid")
    grid = np.array(mask, dtype=np.bool_, copy=True)
    grid[r0, c0] = True
    return _flood(grid, r0, c0, MOVES)
