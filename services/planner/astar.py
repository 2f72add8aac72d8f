"""A* on the 8-connected grid, and the exact score-optimal search used as the ACO's yardstick.

Two searches share one numba kernel (``_search``):

* ``astar(passable, start, goal, turn_penalty=0.0)``: shortest path, octile heuristic
  (exact for 8 moves of cost 1 and sqrt 2, and consistent, so the first time the goal
  is taken from the open list its path is optimal). With ``turn_penalty > 0`` the
  state also holds the heading and every heading change costs ``turn_penalty``.
* ``score_optimal_path(passable, start, goal, delta, zeta)``: the exact minimum of
  ``delta * L + zeta * T`` (L path length in cells, T = ``count_corners``), the
  improved ACO's ant score (paper Eq. 14). The state is (cell, heading) with 8 headings
  plus "none" at the start, so a corner is charged exactly when the move direction
  changes, as ``count_corners`` counts it.

Moves never cut corners: a diagonal needs both orthogonal neighbours passable.
Ties in the open list are broken by (f, h, insertion order), so the result is
deterministic. The kernel works on any grid size (a 9x9 local grid or a 200x200
map for the full-map yardstick). ``AStar`` wraps ``astar`` in the Planner interface.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from antnav.services.common.grid import MOVE_DC, MOVE_DR
from antnav.services.planner.base import (
    PlanInputError,
    PlannerParamsError,
    PlanResult,
    PlanStatus,
    traversable,
    validate_endpoints,
)

_SQRT2 = math.sqrt(2.0)
_NO_HEADING = 8  # heading index of the start state in the heading search


@njit(cache=True)
def _octile(r, c, gr, gc):
    dr = abs(r - gr)
    dc = abs(c - gc)
    if dr < dc:
        return (dc - dr) + _SQRT2 * dr
    return (dr - dc) + _SQRT2 * dc


@njit(cache=True)
def _less(hf, hh, hq, i, j):
    # Lexicographic (f, h, insertion order): prefer the entry closer to the goal on
    # equal f, then the older one, for a deterministic order.
    if hf[i] != hf[j]:
        return hf[i] < hf[j]
    if hh[i] != hh[j]:
        return hh[i] < hh[j]
    return hq[i] < hq[j]


@njit(cache=True)
def _swap(hf, hh, hq, hv, i, j):
    hf[i], hf[j] = hf[j], hf[i]
    hh[i], hh[j] = hh[j], hh[i]
    hq[i], hq[j] = hq[j], hq[i]
    hv[i], hv[j] = hv[j], hv[i]


@njit(cache=True)
def _search(passable, sr, sc, gr, gc, w_len, w_turn, use_heading):
    """Best-first search; returns (path (k,2) int64, expansions). Empty path if unreachable.

    Edge cost: ``w_len * step`` (step 1 or sqrt 2) plus ``w_turn`` when
    ``use_heading`` and the move direction differs from the previous one.
    Heuristic ``w_len * octile``: admissible and consistent for these costs.
    """
    n_rows, n_cols = passable.shape
    nh = 9 if use_heading else 1
    n_states = n_rows * n_cols * nh
    g = np.full(n_states, np.inf)
    parent = np.full(n_states, -1, dtype=np.int64)
    closed = np.zeros(n_states, dtype=np.bool_)

    cap = 256
    hf = np.empty(cap)
    hh = np.empty(cap)
    hq = np.empty(cap, dtype=np.int64)
    hv = np.empty(cap, dtype=np.int64)
    size = 0
    seq = 0

    start_state = (sr * n_cols + sc) * nh + (_NO_HEADING if use_heading else 0)
    g[start_state] = 0.0
    h0 = w_len * _octile(sr, sc, gr, gc)
    hf[0] = h0
    hh[0] = h0
    hq[0] = 0
    hv[0] = start_state
    size = 1
    seq = 1

    goal_state = -1
    expansions = 0
    while size > 0:
        # Pop the minimum.
        state = hv[0]
        size -= 1
        if size > 0:
            hf[0] = hf[size]
            hh[0] = hh[size]
            hq[0] = hq[size]
            hv[0] = hv[size]
            i = 0
            while True:
                left = 2 * i + 1
                if left >= size:
                    break
                best = left
                right = left + 1
                if right < size and _less(hf, hh, hq, right, left):
                    best = right
                if _less(hf, hh, hq, best, i):
                    _swap(hf, hh, hq, hv, best, i)
                    i = best
                else:
                    break
        if closed[state]:
            continue
        closed[state] = True
        expansions += 1
        cell = state // nh
        head = state % nh
        r = cell // n_cols
        c = cell % n_cols
        if r == gr and c == gc:
            goal_state = state
            break
        g_here = g[state]
        for d in range(8):
            dr = MOVE_DR[d]
            dc = MOVE_DC[d]
            nr = r + dr
            nc = c + dc
            if nr < 0 or nr >= n_rows or nc < 0 or nc >= n_cols or not passable[nr, nc]:
                continue
            step = 1.0
            if dr != 0 and dc != 0:
                # No corner cutting: both orthogonal neighbours must be passable.
                if not passable[r + dr, c] or not passable[r, c + dc]:
                    continue
                step = _SQRT2
            cost = w_len * step
            if use_heading:
                if head != _NO_HEADING and head != d:
                    cost += w_turn
                ns = (nr * n_cols + nc) * 9 + d
            else:
                ns = nr * n_cols + nc
            if closed[ns]:
                continue
            ng = g_here + cost
            if ng < g[ns]:
                g[ns] = ng
                parent[ns] = state
                h = w_len * _octile(nr, nc, gr, gc)
                if size == cap:
                    cap *= 2
                    nf = np.empty(cap)
                    nhh = np.empty(cap)
                    nq = np.empty(cap, dtype=np.int64)
                    nv = np.empty(cap, dtype=np.int64)
                    nf[:size] = hf[:size]
                    nhh[:size] = hh[:size]
                    nq[:size] = hq[:size]
                    nv[:size] = hv[:size]
                    hf, hh, hq, hv = nf, nhh, nq, nv
                i = size
                hf[i] = ng + h
                hh[i] = h
                hq[i] = seq
                hv[i] = ns
                size += 1
                seq += 1
                while i > 0:
                    up = (i - 1) // 2
                    if _less(hf, hh, hq, i, up):
                        _swap(hf, hh, hq, hv, i, up)
                        i = up
                    else:
                        break

    if goal_state < 0:
        return np.zeros((0, 2), dtype=np.int64), expansions
    k = 0
    s = goal_state
    while s >= 0:
        k += 1
        s = parent[s]
    path = np.empty((k, 2), dtype=np.int64)
    s = goal_state
    for idx in range(k - 1, -1, -1):
        cell = s // nh
        path[idx, 0] = cell // n_cols
        path[idx, 1] = cell % n_cols
        s = parent[s]
    return path, expansions


def _check_passable(passable, start, goal) -> tuple[np.ndarray, int, int, int, int]:
    grid = np.asarray(passable)
    if grid.ndim != 2 or grid.size == 0:
        raise PlanInputError(f"passable must be a non-empty 2-D array, got shape {grid.shape}")
    if grid.dtype != np.bool_:
        raise PlanInputError(f"passable must be a boolean mask, got dtype {grid.dtype}")
    n_rows, n_cols = grid.shape
    out = []
    for what, point in (("start", start), ("goal", goal)):
        try:
            r, c = int(point[0]), int(point[1])
        except (TypeError, ValueError, IndexError):
            raise PlanInputError(f"{what} must be a (row, col) pair, got {point!r}") from None
        if not (0 <= r < n_rows and 0 <= c < n_cols):
            raise PlanInputError(f"{what} {(r, c)} is outside the {n_rows}x{n_cols} grid")
        out += [r, c]
    return np.ascontiguousarray(grid), out[0], out[1], out[2], out[3]


def search(
    passable: np.ndarray,
    start: tuple[int, int],
    goal: tuple[int, int],
    w_len: float = 1.0,
    w_turn: float = 0.0,
) -> tuple[np.ndarray | None, int]:
    """Minimum of ``w_len * L + w_turn * T``; returns (path or None, number of expansions).

    The start cell is left whatever its own value (a start in the margin is the
    caller's decision); every other cell of the path, the goal included, is passable.
    """
    w_len, w_turn = float(w_len), float(w_turn)
    if not (math.isfinite(w_len) and math.isfinite(w_turn)) or w_len < 0 or w_turn < 0:
        raise PlanInputError(f"weights must be finite and >= 0, got {w_len}, {w_turn}")
    if w_len == 0.0 and w_turn == 0.0:
        raise PlanInputError("at least one of the weights must be positive")
    grid, sr, sc, gr, gc = _check_passable(passable, start, goal)
    path, expansions = _search(grid, sr, sc, gr, gc, w_len, w_turn, w_turn > 0.0)
    return (path if len(path) else None), int(expansions)


def astar(
    passable: np.ndarray,
    start: tuple[int, int],
    goal: tuple[int, int],
    turn_penalty: float = 0.0,
) -> np.ndarray | None:
    """Shortest 8-connected path (k, 2) of (row, col), or None if the goal is unreachable.

    ``turn_penalty`` (cells of length per heading change) makes the search minimise
    ``L + turn_penalty * T`` instead of ``L``.
    """
    return search(passable, start, goal, 1.0, turn_penalty)[0]


def score_optimal_path(
    passable: np.ndarray,
    start: tuple[int, int],
    goal: tuple[int, int],
    delta: float,
    zeta: float,
) -> np.ndarray | None:
    """The exact minimiser of ``delta * L + zeta * T`` (paper Eq. 14), or None if unreachable.

    This is the reference the improved ACO's best score is measured against.
    """
    return search(passable, start, goal, delta, zeta)[0]


@dataclass(frozen=True)
class AStarParams:
    """``turn_penalty``: cost of one heading change, in cells of path length (0: plain shortest path)."""

    turn_penalty: float = 0.0

    def __post_init__(self) -> None:
        if not math.isfinite(self.turn_penalty) or self.turn_penalty < 0:
            raise PlannerParamsError(f"turn_penalty must be finite and >= 0, got {self.turn_penalty}")


class AStar:
    """A* on the local grid, in the Planner interface (deterministic; ``rng`` is unused)."""

    name = "astar"
    deterministic = True  # never draws from rng: the planner stage passes None (base.Planner)
    Params = AStarParams

    def __init__(self, params: AStarParams | None = None) -> None:
        self.params = params if params is not None else AStarParams()

    def plan(self, cells, start, goal, rng: np.random.Generator) -> PlanResult:
        failure = validate_endpoints(cells, start, goal)
        if failure is not None:
            return failure
        mask = traversable(cells, start)
        path, expansions = search(mask, start, goal, 1.0, self.params.turn_penalty)
        if path is None:
            return PlanResult.failure(
                PlanStatus.NO_PATH,
                f"goal {tuple(goal)} is not reachable from start {tuple(start)}",
                iterations=expansions,
            )
        return PlanResult.success(path, iterations=expansions, info={"expansions": expansions})

    def warmup(self) -> None:
        """Compile the numba kernel (cached on disk) before the first timed call."""
        warmup()


def warmup() -> None:
    """Compile both variants of the search kernel."""
    grid = np.ones((3, 3), dtype=np.bool_)
    _search(grid, 0, 0, 2, 2, 1.0, 0.0, False)
    _search(grid, 0, 0, 2, 2, 1.0, 1.0, True)
