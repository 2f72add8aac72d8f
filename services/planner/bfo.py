"""Bacterial foraging optimisation (BFO) path planning, one of the paper's comparison methods.

The paper's reference [11] (Hossain and Ferdous, "Autonomous robot path
planning in dynamic environment using a new optimization technique inspired by
bacterial foraging", 2015) plans one position at a time: around the robot's
current position a colony of bacteria forages for the best next position, the
cost of a position combining the attraction of the goal and the repulsion of
the obstacles, and the best position the colony found becomes the next point
of the path. Here the positions are continuous points in cell units and the
result is mapped to the 8-connected grid:

* cost of a point ``p`` (cells; ``x`` = column, ``y`` = row):
  ``J(p) = k_goal * |p - goal| + k_obstacle * sum_o exp(-|p - o|^2 / (2 sigma^2))``
  over the OCCUPIED and EXPANDED cells ``o`` (a Gaussian repellent per obstacle
  cell, as in ref. [11]; the goal term is the distance itself so that the pull
  does not fade far from the goal), plus ``1e6`` when ``p`` falls in a cell that
  is not traversable (outside the grid, an obstacle, its margin or unknown).
  The sum keeps the cells where ``t = |p - o|^2 / (2 sigma^2) < -ln(1e-17)``
  (about 39.14: within 5.3 cells of ``p`` at the default sigma 0.6) and drops
  the others, whose ``exp(-t)`` is below 1e-17; the kept cells are found in a
  window of rows and columns around ``p`` (the obstacle cells of each row, in
  column order) rather than by a loop over every obstacle cell of the grid, and
  are summed in the same row-major order as before. Why it cannot matter beyond
  the last bits: the nearest dropped term is below 1e-17 and the terms fall off
  as ``exp(-t)`` with the distance, so the dropped part of ``k_obstacle * sum`` is
  about 1e-17 (at most ``k_obstacle`` x the cells beyond the radius x 1e-17 in
  theory), while ``J`` is at least the goal distance plus the kept terms: the
  change is about one unit in the last place of ``J`` (2.2e-16 at ``J`` = 1), and
  a path differs only where two candidate points' costs agree to that. (Before,
  only the terms with ``t > 745``, which are exactly 0.0, were left out.);
* one path step: ``n_bacteria`` bacteria start uniformly in the disc of radius
  ``sample_radius`` around the current cell's centre; ``elimination_steps`` x
  ``reproduction_steps`` x ``chemotactic_steps`` loops of Passino's BFO
  (tumble: a random unit direction and a move of ``step_size``; swim: keep
  moving that way, up to ``swim_length`` moves, while the cost falls;
  reproduction: the healthier half by accumulated cost replaces the other
  half; elimination-dispersal: each bacterium is re-placed at random with
  probability ``elimination_prob``). Bacteria stay in the disc (projected
  back onto its rim);
* the best point found becomes the next path cell: the traversable, unvisited
  8-neighbour (no corner cutting) whose centre is nearest to it; the goal is
  entered as soon as it is such a neighbour;
* a cell with no such neighbour is a dead end, since the walk never revisits a
  cell. As in ``apf.py`` (``base.failure_status``), that is ``NO_PATH`` when the goal
  is not reachable at all and ``BUDGET_EXCEEDED`` when it was (the walk trapped
  itself); ``max_steps`` path steps without reaching the goal is
  ``BUDGET_EXCEEDED`` too. The reason string says which.

A bacterium's cost at its position is kept between the chemotactic steps (its
last evaluation was at that very point; reproduction copies it with the
position; elimination drops it), so it is not computed again; the result is the
same and ``info["evaluations"]`` still counts every evaluation the algorithm
makes, kept ones included.

Random numbers: the passed ``numpy.random.Generator`` draws one 32-bit seed per
call, which seeds numba's generator inside the kernel, so the same rng seed
gives the same path in any process. Pure numpy/numba; no transport imports.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from antnav.services.common.grid import EXPANDED, MOVE_DC, MOVE_DR, OCCUPIED
from antnav.services.planner.base import (
    PlanInputError,
    PlannerParamsError,
    PlanResult,
    PlanStatus,
    failure_status,
    walk_task,
)

_BLOCKED_PENALTY = 1e6
# The repellent sum keeps the terms with t < _T_KEEP: beyond it exp(-t) < 1e-17 (module docstring).
_T_KEEP = -math.log(1e-17)  # 39.1439...

# Kernel return codes.
_REACHED, _DEAD_END, _OUT_OF_STEPS = 0, 1, 2


@dataclass(frozen=True)
class BFOParams:
    """Colony size, loop counts and cost weights; distances in cells.

    Defaults keep one plan on a 17x17 grid to a few milliseconds (about 200
    cost evaluations per path step) while the colony still resolves the eight
    neighbours: ``sample_radius`` 1.5 covers the diagonal neighbours (1.41),
    ``step_size`` 0.3 lets a bacterium cross a cell in a few swims.
    """

    n_bacteria: int = 8
    chemotactic_steps: int = 4
    swim_length: int = 3
    step_size: float = 0.3  # cells per tumble / swim move (Passino's C(i))
    elimination_prob: float = 0.25  # per bacterium, per elimination-dispersal event
    reproduction_steps: int = 2
    elimination_steps: int = 1
    sample_radius: float = 1.5  # cells around the current cell where bacteria forage
    k_goal: float = 1.0
    k_obstacle: float = 2.0
    obstacle_sigma: float = 0.6  # cells, width of each obstacle cell's repellent
    max_steps: int = 400  # path steps before BUDGET_EXCEEDED

    def __post_init__(self):
        for name in ("n_bacteria", "chemotactic_steps", "reproduction_steps", "elimination_steps",
                     "max_steps"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise PlannerParamsError(f"BFOParams.{name} must be an integer >= 1, got {value!r}")
        if isinstance(self.swim_length, bool) or not isinstance(self.swim_length, int) \
                or self.swim_length < 0:
            raise PlannerParamsError(
                f"BFOParams.swim_length must be an integer >= 0, got {self.swim_length!r}"
            )
        if self.n_bacteria < 2:
            raise PlannerParamsError(
                f"BFOParams.n_bacteria must be >= 2 (reproduction splits the colony), got {self.n_bacteria}"
            )
        for name in ("step_size", "sample_radius", "k_goal", "obstacle_sigma"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                    or value <= 0:
                raise PlannerParamsError(f"BFOParams.{name} must be a finite number > 0, got {value!r}")
        if not (isinstance(self.k_obstacle, (int, float)) and math.isfinite(self.k_obstacle)
                and self.k_obstacle >= 0):
            raise PlannerParamsError(
                f"BFOParams.k_obstacle must be a finite number >= 0, got {self.k_obstacle!r}"
            )
        if not (0.0 <= self.elimination_prob <= 1.0):
            raise PlannerParamsError(
                f"BFOParams.elimination_prob must lie in [0, 1], got {self.elimination_prob!r}"
            )


@njit(cache=True)
def _cost(y, x, passable, row_start, obst_c, gr, gc, k_goal, k_obst, inv_two_sigma2, t_keep, reach):
    """J(p) of the module docstring for the point (row y, column x).

    The obstacle cells are those of ``np.nonzero`` (row-major): row r's columns are
    ``obst_c[row_start[r]:row_start[r + 1]]``, ascending. A term is kept when t < ``t_keep``
    (the planner passes ``_T_KEEP``); ``reach`` = ``cost_reach(sigma, t_keep)`` (cells) bounds the
    distance of a kept term in rows and in columns, the test of each term being t itself.
    """
    n_rows, n_cols = passable.shape
    j = k_goal * math.sqrt((y - gr) ** 2 + (x - gc) ** 2)
    rep = 0.0
    r_lo = max(0, int(math.ceil(y - reach)))
    r_hi = min(n_rows - 1, int(math.floor(y + reach)))
    c_lo = x - reach
    c_hi = x + reach
    for r in range(r_lo, r_hi + 1):
        dy2 = (y - float(r)) ** 2
        for i in range(row_start[r], row_start[r + 1]):
            c = obst_c[i]
            if c < c_lo:
                continue
            if c > c_hi:
                break
            t = (dy2 + (x - c) ** 2) * inv_two_sigma2
            if t < t_keep:  # beyond it exp(-t) is below 1e-17 (t_keep = _T_KEEP): dropped
                rep += math.exp(-t)
    j += k_obst * rep
    r = int(math.floor(y + 0.5))
    c = int(math.floor(x + 0.5))
    if r < 0 or r >= n_rows or c < 0 or c >= n_cols or not passable[r, c]:
        j += _BLOCKED_PENALTY
    return j


def obstacle_rows(cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The OCCUPIED and EXPANDED cells of ``cells`` as ``(row_start, cols)`` for ``_cost``: row r's
    obstacle columns (float64, ascending) are ``cols[row_start[r]:row_start[r + 1]]``."""
    obst_r, obst_c = np.nonzero((cells == OCCUPIED) | (cells == EXPANDED))
    row_start = np.searchsorted(obst_r, np.arange(cells.shape[0] + 1)).astype(np.int64)
    return row_start, obst_c.astype(np.float64)


def cost_reach(sigma: float, t_keep: float = _T_KEEP) -> float:
    """Cells from a point beyond which (in rows or in columns) no kept term lies: the distance of
    t = ``t_keep``, with a margin for rounding."""
    return math.sqrt(t_keep * 2.0 * sigma * sigma) * (1.0 + 1e-9) + 1e-9


@njit(cache=True)
def _clamp_to_disc(y, x, cy, cx, radius):
    dy = y - cy
    dx = x - cx
    d = math.sqrt(dy * dy + dx * dx)
    if d > radius:
        return cy + dy * radius / d, cx + dx * radius / d
    return y, x


@njit(cache=True)
def _random_in_disc(cy, cx, radius):
    # Uniform in the disc: sqrt of a uniform radius fraction.
    rr = radius * math.sqrt(np.random.random())
    a = 2.0 * math.pi * np.random.random()
    return cy + rr * math.sin(a), cx + rr * math.cos(a)


@njit(cache=True)
def _forage(cy, cx, passable, row_start, obst_c, gr, gc, k_goal, k_obst, inv_two_sigma2, t_keep, reach,
            n_bact, n_chem, n_swim, step, radius, n_repro, n_elim, p_elim):
    """One path step: the colony's best point around (cy, cx); returns (y, x, evaluations)."""
    by = np.empty(n_bact)
    bx = np.empty(n_bact)
    health = np.zeros(n_bact)
    jb = np.empty(n_bact)  # each bacterium's cost at its position, where known (have)
    have = np.zeros(n_bact, dtype=np.bool_)
    for i in range(n_bact):
        by[i], bx[i] = _random_in_disc(cy, cx, radius)
    best_y, best_x = cy, cx
    best_j = _cost(cy, cx, passable, row_start, obst_c, gr, gc, k_goal, k_obst, inv_two_sigma2, t_keep, reach)
    evals = 1
    for _elim in range(n_elim):
        for _repro in range(n_repro):
            health[:] = 0.0
            for _chem in range(n_chem):
                for i in range(n_bact):
                    if have[i]:  # its last evaluation was at this very point
                        j_last = jb[i]
                    else:
                        j_last = _cost(by[i], bx[i], passable, row_start, obst_c, gr, gc, k_goal, k_obst,
                                       inv_two_sigma2, t_keep, reach)
                    evals += 1
                    if j_last < best_j:
                        best_j, best_y, best_x = j_last, by[i], bx[i]
                    # Tumble: a random direction, one move.
                    a = 2.0 * math.pi * np.random.random()
                    uy = math.sin(a)
                    ux = math.cos(a)
                    by[i], bx[i] = _clamp_to_disc(by[i] + step * uy, bx[i] + step * ux, cy, cx, radius)
                    j_new = _cost(by[i], bx[i], passable, row_start, obst_c, gr, gc, k_goal, k_obst,
                                  inv_two_sigma2, t_keep, reach)
                    evals += 1
                    # Swim: keep the direction while the cost falls.
                    m = 0
                    while m < n_swim and j_new < j_last:
                        m += 1
                        j_last = j_new
                        if j_last < best_j:
                            best_j, best_y, best_x = j_last, by[i], bx[i]
                        by[i], bx[i] = _clamp_to_disc(by[i] + step * uy, bx[i] + step * ux, cy, cx, radius)
                        j_new = _cost(by[i], bx[i], passable, row_start, obst_c, gr, gc, k_goal, k_obst,
                                      inv_two_sigma2, t_keep, reach)
                        evals += 1
                    if j_new < best_j:
                        best_j, best_y, best_x = j_new, by[i], bx[i]
                    health[i] += j_new
                    jb[i] = j_new
                    have[i] = True
            # Reproduction: the healthier half (lower accumulated cost) splits and
            # replaces the other half; stable order so equal health is deterministic.
            order = np.argsort(health, kind="mergesort")
            half = n_bact // 2
            for k in range(half):
                src = order[k]
                dst = order[n_bact - 1 - k]
                by[dst] = by[src]
                bx[dst] = bx[src]
                jb[dst] = jb[src]
                have[dst] = have[src]
        # Elimination and dispersal.
        for i in range(n_bact):
            if np.random.random() < p_elim:
                by[i], bx[i] = _random_in_disc(cy, cx, radius)
                have[i] = False
    return best_y, best_x, evals


@njit(cache=True)
def _bfo_path(passable, row_start, obst_c, sr, sc, gr, gc, k_goal, k_obst, sigma, t_keep, reach,
              n_bact, n_chem, n_swim, step, radius, n_repro, n_elim, p_elim, max_steps, seed):
    """The whole BFO walk; returns (path buffer, length, code, evaluations)."""
    np.random.seed(seed)
    n_rows, n_cols = passable.shape
    inv_two_sigma2 = 1.0 / (2.0 * sigma * sigma)
    path = np.empty((max_steps + 1, 2), dtype=np.int64)
    visited = np.zeros((n_rows, n_cols), dtype=np.bool_)
    r, c = sr, sc
    path[0, 0] = r
    path[0, 1] = c
    visited[r, c] = True
    k = 1
    evals = 0
    for _ in range(max_steps):
        if r == gr and c == gc:
            return path, k, _REACHED, evals
        # Allowed moves: traversable, unvisited, no corner cutting. Enter the goal at once.
        n_allowed = 0
        goal_next = False
        allowed = np.zeros(8, dtype=np.bool_)
        for d in range(8):
            nr = r + MOVE_DR[d]
            nc = c + MOVE_DC[d]
            if nr < 0 or nr >= n_rows or nc < 0 or nc >= n_cols:
                continue
            if not passable[nr, nc] or visited[nr, nc]:
                continue
            if MOVE_DR[d] != 0 and MOVE_DC[d] != 0:
                if not passable[r + MOVE_DR[d], c] or not passable[r, c + MOVE_DC[d]]:
                    continue
            allowed[d] = True
            n_allowed += 1
            if nr == gr and nc == gc:
                goal_next = True
        if n_allowed == 0:
            return path, k, _DEAD_END, evals
        if goal_next:
            nr, nc = gr, gc
        else:
            y, x, e = _forage(float(r), float(c), passable, row_start, obst_c, float(gr), float(gc),
                              k_goal, k_obst, inv_two_sigma2, t_keep, reach, n_bact, n_chem, n_swim, step, radius,
                              n_repro, n_elim, p_elim)
            evals += e
            best_d = np.inf
            nr, nc = r, c
            for d in range(8):
                if not allowed[d]:
                    continue
                dd = (y - (r + MOVE_DR[d])) ** 2 + (x - (c + MOVE_DC[d])) ** 2
                if dd < best_d:
                    best_d = dd
                    nr = r + MOVE_DR[d]
                    nc = c + MOVE_DC[d]
        r, c = nr, nc
        path[k, 0] = r
        path[k, 1] = c
        k += 1
        visited[r, c] = True
    if r == gr and c == gc:
        return path, k, _REACHED, evals
    return path, k, _OUT_OF_STEPS, evals


class BFO:
    """Bacterial foraging next-position planner (paper ref. [11]), in the Planner interface."""

    name = "bfo"
    Params = BFOParams

    def __init__(self, params: BFOParams | None = None):
        self.params = params if params is not None else BFOParams()

    def plan(self, cells, start, goal, rng) -> PlanResult:
        failure, task = walk_task(cells, start, goal)
        if failure is not None:
            return failure
        cells, start, goal, mask = task
        row_start, obst_c = obstacle_rows(cells)
        p = self.params
        if not isinstance(rng, np.random.Generator):
            raise PlanInputError(f"BFO needs a numpy.random.Generator, got {type(rng).__name__}")
        seed = int(rng.integers(0, 2**32))
        buf, k, code, evals = _bfo_path(
            mask, row_start, obst_c, start[0], start[1],
            goal[0], goal[1], float(p.k_goal), float(p.k_obstacle), float(p.obstacle_sigma),
            _T_KEEP, cost_reach(float(p.obstacle_sigma)),
            p.n_bacteria, p.chemotactic_steps, p.swim_length, float(p.step_size),
            float(p.sample_radius), p.reproduction_steps, p.elimination_steps,
            float(p.elimination_prob), p.max_steps, seed,
        )
        path = buf[:k].copy()
        info = {"evaluations": int(evals)}
        if code == _REACHED:
            return PlanResult.success(path, iterations=k - 1, info=info)
        info["partial"] = path
        if code == _DEAD_END:
            here = (int(path[-1, 0]), int(path[-1, 1]))
            return PlanResult.failure(
                failure_status(mask, start, goal),
                f"dead end at {here}: no unvisited traversable neighbour",
                iterations=k - 1, info=info,
            )
        return PlanResult.failure(
            PlanStatus.BUDGET_EXCEEDED, f"goal not reached within max_steps={p.max_steps}",
            iterations=k - 1, info=info,
        )

    def warmup(self) -> None:
        """Compile the numba kernels (cached on disk) before the first timed call."""
        warmup()


def warmup() -> None:
    """Compile the BFO kernel on a tiny grid."""
    cells = np.zeros((3, 3), dtype=np.int8)
    BFO(BFOParams(max_steps=4)).plan(cells, (0, 0), (2, 2), np.random.default_rng(0))
