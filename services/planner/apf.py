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
Pure numpy; no transport imports.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from antnav.services.common.grid import EXPANDED, MOVES, OCCUPIED
from antnav.services.planner.base import (
    PlannerParamsError,
    PlanResult,
    PlanStatus,
    failure_status,
    traversable,
    validate_endpoints,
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
    n_rows, n_cols = cells.shape
    far = (n_rows + n_cols) ** 2  # more than any squared distance inside the grid
    r = np.arange(n_rows)
    dr2 = (r[:, None] - r[None, :]) ** 2  # (row, obstacle row)
    column = np.where(obstacle[None, :, :], dr2[:, :, None], far).min(axis=1)  # (row, col)
    c = np.arange(n_cols)
    dc2 = (c[:, None] - c[None, :]) ** 2  # (col, obstacle col)
    d2 = (column[:, None, :] + dc2[None, :, :]).min(axis=-1)
    return np.sqrt(d2.astype(float))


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


class APF:
    """Greedy descent of a discrete artificial potential field, in the Planner interface."""

    name = "apf"
    Params = APFParams

    def __init__(self, params: APFParams | None = None):
        self.params = params if params is not None else APFParams()

    def plan(self, cells, start, goal, rng: np.random.Generator) -> PlanResult:
        failure = validate_endpoints(cells, start, goal)
        if failure is not None:
            return failure
        cells = np.asarray(cells)
        start = (int(start[0]), int(start[1]))
        goal = (int(goal[0]), int(goal[1]))
        mask = traversable(cells, start)
        field = potential_field(cells, goal, self.params)
        n_rows, n_cols = cells.shape
        visited = np.zeros(cells.shape, dtype=bool)
        path = [start]
        visited[start] = True
        here = start
        for step in range(self.params.max_steps):
            if here == goal:
                return PlanResult.success(np.array(path), iterations=step)
            best, best_u = None, math.inf
            for dr, dc in MOVES:
                r, c = here[0] + int(dr), here[1] + int(dc)
                if not (0 <= r < n_rows and 0 <= c < n_cols) or not mask[r, c] or visited[r, c]:
                    continue
                if dr != 0 and dc != 0 and not (mask[here[0] + dr, here[1]] and mask[here[0], here[1] + dc]):
                    continue  # no corner cutting
                if (r, c) == goal:
                    best, best_u = (r, c), -math.inf
                    break
                if field[r, c] < best_u:
                    best, best_u = (r, c), float(field[r, c])
            if best is None or best_u >= field[here]:
                return PlanResult.failure(
                    failure_status(mask, start, goal),
                    f"local minimum at {here}: no unvisited neighbour has a lower potential",
                    iterations=step,
                    info={"partial": np.array(path, dtype=np.int64)},
                )
            path.append(best)
            visited[best] = True
            here = best
        if here == goal:
            return PlanResult.success(np.array(path), iterations=self.params.max_steps)
        return PlanResult.failure(
            PlanStatus.BUDGET_EXCEEDED,
            f"goal not reached within max_steps={self.params.max_steps}",
            iterations=self.params.max_steps,
            info={"partial": np.array(path, dtype=np.int64)},
        )
