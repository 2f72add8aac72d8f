"""Artificial potential field (Khatib 1986), one of the paper's comparison methods.

On the local grid, every cell gets a potential ``U = U_att + U_rep``:

* attraction to the goal cell, at distance ``d`` (cells, Euclidean):
  ``quadratic``: ``U_att = k_att * d^2 / 2`` (Khatib's parabolic well);
  ``conic``: ``U_att = k_att * d`` (a constant pull, which does not fade near the goal);
* repulsion (Khatib's FIRAS function) from the nearest OCCUPIED or EXPANDED
  cell, at distance ``rho`` (cells, Euclidean between cell centres):
  ``U_rep = k_rep / 2 * (1/rho - 1/rho0)^2`` for ``rho <= rho0`` (the influence
  radius), else 0; an obstacle cell itself (``rho = 0``) has infinite potential.
  UNKNOWN cells are not traversable but exert no force: the field only knows
  what was seen.

The path is a greedy descent of ``U`` over the 8-connected traversable
neighbours (no corner cutting, no cell visited twice): from the start, step to
the unvisited neighbour of lowest potential (ties: the first in
``antnav.services.common.grid.MOVES`` order). The goal is entered as soon as it is a
neighbour: with repulsion from cells next to the goal its own potential may
exceed a neighbour's, and arrival within one step is the usual termination of a
discrete field. When no unvisited neighbour has a lower potential than the
current cell, the robot sits in a local minimum: the method's known weakness
(paper section 2). It is reported as a typed failure with the reason "local
minimum at (r, c)", and deliberately not repaired by a search of another kind;
the partial descent is returned in ``info["partial"]`` for plots. The status
follows the contract of ``antnav.services.planner.base``: ``BUDGET_EXCEEDED`` when the
goal was reachable (the method failed to find it), ``NO_PATH`` only when it is
not reachable at all (checked with the flood fill of
``antnav.services.common.reach.reachable``, no corner cutting).

APF is deterministic: ``rng`` is accepted for the Planner interface and unused.
Pure numpy and numba; no transport imports.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from antnav.services.common.grid import EXPANDED, MOVES, OCCUPIED
from antnav.services.planner.base import (
    PlannerParamsError,
    PlanResult,
    PlanStatus,
    failure_status,
    walk_task,
)

ATTRACTIVE_FORMS = ("quadratic", "conic")


@dataclass(frozen=True)
class APFParams:
    """Gains and limits of the potential field; distances in cells.

    Defaults from a sweep on the paper's map in the grid-world runner (k_rep in
    {0.5, 2, 5, 20} x influence radius in {1.2, 1.5, 2, 2.5}, both attractive
    forms): with a weak or short-ranged repulsion the descent walks into the
    expanded margin's concave corners and stops; with a strong, long-ranged one
    the repulsion of the margin next to a frontier sub-goal hides the sub-goal.
    ``k_rep = 5`` with a radius of 2 cells lies inside the band that works, with
    Khatib's quadratic well.
    """

    k_att: float = 1.0
    k_rep: float = 5.0
    influence_radius: float = 2.0  # rho0, cells
    attractive: str = "quadratic"  # "quadratic" or "conic"
    max_steps: int = 400  # descent steps before BUDGET_EXCEEDED

    def __post_init__(self):
        for name in ("k_att", "k_rep", "influence_radius"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise PlannerParamsError(f"APFParams.{name} must be a finite number, got {value!r}")
        if self.k_att <= 0:
            raise PlannerParamsError(f"APFParams.k_att must be > 0, got {self.k_att}")
        if self.k_rep < 0:
            raise PlannerParamsError(f"APFParams.k_rep must be >= 0, got {self.k_rep}")
        if self.influence_radius <= 0:
            raise PlannerParamsError(
                f"APFParams.influence_radius must be > 0 cells, got {self.influence_radius}"
            )
        if self.attractive not in ATTRACTIVE_FORMS:
            raise PlannerParamsError(
                f"APFParams.attractive must be one of {ATTRACTIVE_FORMS}, got {self.attractive!r}"
            )
        if isinstance(self.max_steps, bool) or not isinstance(self.max_steps, int) or self.max_steps < 1:
            raise PlannerParamsError(f"APFParams.max_steps must be an integer >= 1, got {self.max_steps!r}")


def obstacle_distance(cells: np.ndarray) -> np.ndarray:
    """Euclidean distance (cells) from every cell to the nearest OCCUPIED or EXPANDED cell.

    ``inf`` everywhere when the grid holds no obstacle. Exact, in integers, in two separable
    passes (the squared distance splits into a row and a column part): first, per cell, the
    squared row offset to the nearest obstacle of its own column; then the minimum over the
    columns of that plus the squared column offset. The same minimum as over every obstacle
    cell, in O(H W (H + W)) instead of O(H W * obstacles).
    """
    cells = np.asarray(cells)
    obstacle = (cells == OCCUPIED) | (cells == EXPANDED)
    if not obstacle.any():
        return np.full(cells.shape, np.inf)
    return _obstacle_distance(np.ascontiguousarray(obstacle))


@njit(cache=True)
def _obstacle_distance(obstacle):
    """The two passes of ``obstacle_distance`` (integers throughout; one square root per cell)."""
    n_rows, n_cols = obstacle.shape
    far = (n_rows + n_cols) ** 2  # more than any squared distance inside the grid
    column = np.empty((n_rows, n_cols), dtype=np.int64)
    for r in range(n_rows):
        for c in range(n_cols):
            best = far
            for ro in range(n_rows):
                if obstacle[ro, c]:
                    d = (r - ro) * (r - ro)
                    if d < best:
                        best = d
            column[r, c] = best
    out = np.empty((n_rows, n_cols))
    for r in range(n_rows):
        for c in range(n_cols):
            best = column[r, 0] + c * c
            for co in range(1, n_cols):
                d = column[r, co] + (c - co) * (c - co)
                if d < best:
                    best = d
            out[r, c] = math.sqrt(float(best))
    return out


def potential_field(cells: np.ndarray, goal: tuple[int, int], params: APFParams) -> np.ndarray:
    """The potential ``U_att + U_rep`` of every cell (float (H, W); ``inf`` on obstacle cells)."""
    cells = np.asarray(cells)
    rows, cols = np.indices(cells.shape)
    d_goal = np.hypot(rows - goal[0], cols - goal[1])
    if params.attractive == "quadratic":
        u_att = 0.5 * params.k_att * d_goal ** 2
    else:
        u_att = params.k_att * d_goal
    rho = obstacle_distance(cells)
    rho0 = params.influence_radius
    with np.errstate(divide="ignore"):
        inv = np.where(rho > 0, 1.0 / np.where(rho > 0, rho, 1.0), np.inf)
    u_rep = np.where(rho <= rho0, 0.5 * params.k_rep * (inv - 1.0 / rho0) ** 2, 0.0)
    return u_att + u_rep


_REACHED, _LOCAL_MINIMUM, _OUT_OF_STEPS = 0, 1, 2


@njit(cache=True)
def _descend(mask, field, sr, sc, gr, gc, max_steps, moves):
    """The greedy descent of ``APF.plan``; returns (path buffer, its length, code, steps)."""
    n_rows, n_cols = mask.shape
    path = np.empty((max_steps + 1, 2), dtype=np.int64)
    visited = np.zeros((n_rows, n_cols), dtype=np.bool_)
    path[0, 0] = sr
    path[0, 1] = sc
    k = 1
    visited[sr, sc] = True
    hr, hc = sr, sc
    for step in range(max_steps):
        if hr == gr and hc == gc:
            return path, k, _REACHED, step
        br, bc = -1, -1
        best_u = math.inf
        for m in range(moves.shape[0]):
            dr = moves[m, 0]
            dc = moves[m, 1]
            r = hr + dr
            c = hc + dc
            if not (0 <= r < n_rows and 0 <= c < n_cols) or not mask[r, c] or visited[r, c]:
                continue
            if dr != 0 and dc != 0 and not (mask[hr + dr, hc] and mask[hr, hc + dc]):
                continue  # no corner cutting
            if r == gr and c == gc:
                br, bc, best_u = r, c, -math.inf
                break
            if field[r, c] < best_u:
                br, bc, best_u = r, c, field[r, c]
        if br < 0 or best_u >= field[hr, hc]:
            return path, k, _LOCAL_MINIMUM, step
        path[k, 0] = br
        path[k, 1] = bc
        k += 1
        visited[br, bc] = True
        hr, hc = br, bc
    if hr == gr and hc == gc:
        return path, k, _REACHED, max_steps
    return path, k, _OUT_OF_STEPS, max_steps


class APF:
    """Greedy descent of a discrete artificial potential field, in the Planner interface."""

    name = "apf"
    deterministic = True  # never draws from rng: the planner stage passes None (base.Planner)
    Params = APFParams

    def __init__(self, params: APFParams | None = None):
        self.params = params if params is not None else APFParams()

    def plan(self, cells, start, goal, rng: np.random.Generator) -> PlanResult:
        failure, task = walk_task(cells, start, goal)
        if failure is not None:
            return failure
        cells, start, goal, mask = task
        field = np.ascontiguousarray(potential_field(cells, goal, self.params), dtype=np.float64)
        buf, k, code, steps = _descend(mask, field, start[0], start[1], goal[0], goal[1], self.params.max_steps,
                                       MOVES)
        path = buf[:k].copy()
        if code == _REACHED:
            return PlanResult.success(path, iterations=steps)
        if code == _LOCAL_MINIMUM:
            here = (int(path[-1, 0]), int(path[-1, 1]))
            return PlanResult.failure(
                failure_status(mask, start, goal),
                f"local minimum at {here}: no unvisited neighbour has a lower potential",
                iterations=steps,
                info={"partial": path},
            )
        return PlanResult.failure(
            PlanStatus.BUDGET_EXCEEDED,
            f"goal not reached within max_steps={self.params.max_steps}",
            iterations=self.params.max_steps,
            info={"partial": path},
        )
