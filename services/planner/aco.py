"""Improved ACO (paper section 3.3, Eq. 10-17) and conventional ACO (Eq. 5-9) on the local grid.

Both planners run one numba kernel (``_colony``) that builds every ant, scores it,
updates the pheromone and keeps the best path, on preallocated arrays with no Python
per step: a 20-ant, 30-iteration colony on a 17x17 grid takes about half a millisecond.

Model (docs/planners.md gives the reasoning and the measured defaults):

* Pheromone lives on directed edges, ``tau[cell, direction]`` (8 directions, the order
  of ``antnav.services.common.grid.MOVES``), initialised to ``tau0``.
* Transition (Eq. 10): from cell i an ant picks j among the allowed cells J_k(i)
  (traversable, 8-connected, no corner cutting, not yet visited by this ant: the tabu
  list) with probability proportional to ``tau_ij^phi * eta_ij^gamma * v_ij``, by roulette.
* Heuristic eta (option ``heuristic``): ``"goal_distance"`` (default)
  ``eta_ij = 1 / (d_ij + h(j))`` with h the octile distance from j to the goal, the usual
  goal-directed form for grid ACO; ``"paper_step"`` the literal Eq. 6, ``eta_ij = 1/d_ij``
  (1 or 1/sqrt 2), which does not steer toward the goal at all; ``"geodesic"`` the same form
  as "goal_distance" with h the obstacle-aware distance to the goal over the allowed moves
  (one label-correcting pass per plan), which draws ants out of pockets instead of into them.
* Corner heuristic v (option ``corner_mode``, improved ACO only): ``"turn_penalty"``
  (default) ``v = 1 / (1 + corner_weight * t)`` with t the turn between the previous move
  and i->j in 45-degree steps (0..4), v = 1 for the first move; ``"paper_atan2"`` the
  literal Eq. 11-12, ``v = 1/|atan2(dy, dx)|`` (1 when the angle is 0). The literal form
  is faulty: atan2 is the absolute heading of the move, not a turn, so it favours some
  headings over others whatever the previous move was, and it is negative for headings
  below the x axis (hence the absolute value).
* An ant fails at a dead end (no allowed move) or after ``max_steps`` moves.
* Improved update (Eq. 13-14): successful ants get ``w_k = delta*L_k + zeta*T_k``; all m
  ants are ranked by w_k ascending (best first), failed ants last; ants of rank <= m-1
  deposit ``Q / w_k`` (their own score, so S(w_k) is read as "the score of the ant at its
  rank") on every edge of their path, so the worst ant never deposits; failed ants deposit
  nothing. Evaporation is Eq. 7: ``tau = (1 - rho) * tau + delta_tau``.
* Elitist reuse (Step 3, Eq. 15-16): after the ants of iteration n are built, one ant s is
  drawn at random among the failed ants U (among all m if none failed) and its trajectory
  is replaced by the best path found before iteration n, before the update. The best path
  by score over all iterations is returned (Eq. 17).
* Conventional ACO (Eq. 5-9): the same construction without v, every successful ant
  deposits ``Q / L_k``, no ranking, no elitist reuse; the best path by length is returned.

Determinism: the numpy Generator passed to ``plan()`` draws one 32-bit seed, and the kernel
seeds numba's own generator with it, so the same seed gives the same path in any process.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from antnav.services.common.grid import MOVE_DC, MOVE_DR
from antnav.services.common.reach import reachable
from antnav.services.planner.base import (
    PlannerParamsError,
    PlanResult,
    PlanStatus,
    traversable,
    validate_endpoints,
)

_STEP = np.array([1.0, math.sqrt(2.0)] * 4)
_NO_HEADING = 8  # previous-direction index before an ant's first move

HEURISTICS = ("goal_distance", "paper_step", "geodesic")
_HEURISTIC_CODES = {"paper_step": 0, "goal_distance": 1, "geodesic": 2}
CORNER_MODES = ("turn_penalty", "paper_atan2")

# Reasons an ant stops (kernel codes).
_ANT_OK = 0
_ANT_DEAD_END = 1
_ANT_STEP_LIMIT = 2


@dataclass(frozen=True)
class ACOParams:
    """Parameters of both ACO planners (defaults measured in docs/planners.md).

    ants (m), iterations (N): colony size and number of iterations.
    phi, gamma: exponents of the pheromone and of the heuristic eta (Eq. 5 / 10).
    rho: evaporation rate in (0, 1) (Eq. 7). q: deposit constant Q (Eq. 9 / 13).
    tau0: initial pheromone on every edge.
    delta, zeta: weights of the ant score w = delta*L + zeta*T (Eq. 14); Table 1 uses
      (1, 0) and (0.7, 0.3). delta > 0 (the score divides Q), zeta >= 0. Conventional ACO
      ignores them and scores by length.
    heuristic: "goal_distance", "paper_step" or "geodesic" (see the module docstring).
    corner_mode: "turn_penalty" or "paper_atan2" (improved ACO only).
    corner_weight: k of the turn penalty v = 1 / (1 + k * turn_in_45_degree_steps).
    max_steps: moves allowed per ant; 0 means no limit beyond the tabu list (an ant can
      never make more moves than there are cells).
    """

    ants: int = 20
    iterations: int = 30
    phi: float = 1.0
    gamma: float = 4.0
    rho: float = 0.3
    q: float = 1.0
    tau0: float = 1.0
    delta: float = 0.7
    zeta: float = 0.3
    heuristic: str = "goal_distance"
    corner_mode: str = "turn_penalty"
    corner_weight: float = 1.0
    max_steps: int = 0

    def __post_init__(self) -> None:
        def positive_int(name: str) -> None:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise PlannerParamsError(f"{name} must be an integer >= 1, got {value!r}")

        def finite(name: str, low: float, low_open: bool) -> None:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
                raise PlannerParamsError(f"{name} must be a number, got {value!r}")
            bad = not math.isfinite(value) or (value <= low if low_open else value < low)
            if bad:
                op = ">" if low_open else ">="
                raise PlannerParamsError(f"{name} must be finite and {op} {low}, got {value!r}")

        positive_int("ants")
        positive_int("iterations")
        for name in ("phi", "gamma", "zeta", "corner_weight"):
            finite(name, 0.0, False)
        for name in ("q", "tau0", "delta"):
            finite(name, 0.0, True)
        finite("rho", 0.0, True)
        if self.rho >= 1.0:
            raise PlannerParamsError(f"rho must lie in (0, 1), got {self.rho!r}")
        if isinstance(self.max_steps, bool) or not isinstance(self.max_steps, (int, np.integer)) or self.max_steps < 0:
            raise PlannerParamsError(f"max_steps must be an integer >= 0 (0: no limit), got {self.max_steps!r}")
        if self.heuristic not in HEURISTICS:
            raise PlannerParamsError(f"heuristic must be one of {HEURISTICS}, got {self.heuristic!r}")
        if self.corner_mode not in CORNER_MODES:
            raise PlannerParamsError(f"corner_mode must be one of {CORNER_MODES}, got {self.corner_mode!r}")


def corner_table(corner_mode: str | None, corner_weight: float = 1.0) -> np.ndarray:
    """v[previous direction (0..7, 8 = none), next direction (0..7)] of Eq. 10.

    ``None`` gives v = 1 everywhere (conventional ACO, Eq. 5).
    """
    v = np.ones((9, 8))
    if corner_mode is None:
        return v
    if corner_mode == "turn_penalty":
        for prev in range(8):
            for d in range(8):
                turn = min((d - prev) % 8, (prev - d) % 8)  # 0..4 steps of 45 degrees
                v[prev, d] = 1.0 / (1.0 + corner_weight * turn)
        return v
    if corner_mode == "paper_atan2":
        # Eq. 11-12 taken literally: theta is the absolute heading atan2(dy, dx) of the
        # move (dy along +row, dx along +col), the same for every previous direction.
        theta = np.abs(np.arctan2(MOVE_DR.astype(float), MOVE_DC.astype(float)))
        literal = np.where(theta == 0.0, 1.0, 1.0 / np.where(theta == 0.0, 1.0, theta))
        v[:, :] = literal[None, :]
        return v
    raise PlannerParamsError(f"corner_mode must be one of {CORNER_MODES} or None, got {corner_mode!r}")


@njit(cache=True)
def transition_weights(tau_i, eta_pow_i, v_i, allowed, phi, out):
    """Unnormalised Eq. 10 weights tau^phi * eta^gamma * v of the 8 moves from one cell.

    ``eta_pow_i`` already holds eta^gamma (computed once per plan). Moves not in
    J_k(i) (``allowed`` False) get 0. Writes ``out`` and returns the sum; the
    transition probability of move d is ``out[d] / sum``.
    """
    total = 0.0
    for d in range(8):
        if allowed[d]:
            t = tau_i[d]
            if phi != 1.0:
                t = t ** phi
            w = t * eta_pow_i[d] * v_i[d]
            out[d] = w
            total += w
        else:
            out[d] = 0.0
    return total


@njit(cache=True)
def path_score(dirs, n_moves, delta, zeta):
    """(L, T, delta*L + zeta*T) of a path given by its move directions (Eq. 14)."""
    length = 0.0
    corners = 0
    for t in range(n_moves):
        length += 1.4142135623730951 if dirs[t] % 2 == 1 else 1.0
        if t > 0 and dirs[t] != dirs[t - 1]:
            corners += 1
    return length, corners, delta * length + zeta * corners


@njit(cache=True)
def deposit_amounts(scores, success, q, ranked, out):
    """Pheromone each ant lays on every edge of its path.

    ranked (improved ACO, Eq. 13): the m ants are sorted by score ascending, failed
    ants last; the ants of rank <= m-1 deposit q / score, so the last-ranked ant
    (the worst, or a failed one) deposits nothing. Not ranked (conventional ACO,
    Eq. 9 with score = L): every successful ant deposits q / score. Failed ants
    always deposit 0.
    """
    m = scores.shape[0]
    for k in range(m):
        out[k] = q / scores[k] if success[k] else 0.0
    if ranked:
        # The rank-m ant: a failed one if any failed, else the highest score
        # (ties: the higher index, so that the order is deterministic).
        worst = -1
        for k in range(m):
            if not success[k]:
                worst = k
                break
        if worst < 0:
            worst = 0
            for k in range(1, m):
                if scores[k] >= scores[worst]:
                    worst = k
        out[worst] = 0.0


@njit(cache=True)
def evaporate_and_deposit(tau, rho, ant_cells, ant_dirs, ant_moves, amounts):
    """Eq. 7: tau = (1 - rho) * tau + sum of the ants' deposits on the edges they used.

    ``tau`` is (n_cells, 8); ant k used the edges (ant_cells[k, t], ant_dirs[k, t])
    for t < ant_moves[k].
    """
    keep = 1.0 - rho
    n_cells = tau.shape[0]
    for c in range(n_cells):
        for d in range(8):
            tau[c, d] *= keep
    for k in range(amounts.shape[0]):
        a = amounts[k]
        if a > 0.0:
            for t in range(ant_moves[k]):
                tau[ant_cells[k, t], ant_dirs[k, t]] += a


@njit(cache=True)
def elitist_ant(success, u):
    """Eq. 15: the ant s whose trajectory is replaced, from one uniform draw u in [0, 1).

    A failed ant at random if any failed, else any ant at random.
    """
    m = success.shape[0]
    n_failed = 0
    for k in range(m):
        if not success[k]:
            n_failed += 1
    if n_failed == 0:
        return min(int(u * m), m - 1)
    pick = min(int(u * n_failed), n_failed - 1)
    for k in range(m):
        if not success[k]:
            if pick == 0:
                return k
            pick -= 1
    return -1


@njit(cache=True)
def _distance_field(nbr, goal):
    """Obstacle-aware distance of every cell to the goal (inf where unreachable).

    Label-correcting search over the allowed moves (they are symmetric: the
    no-corner-cutting test of a diagonal is the same in both directions).
    """
    n_cells = nbr.shape[0]
    dist = np.full(n_cells, np.inf)
    queued = np.zeros(n_cells, dtype=np.bool_)
    ring = np.empty(n_cells, dtype=np.int64)  # circular queue; a cell is at most once in it
    dist[goal] = 0.0
    ring[0] = goal
    queued[goal] = True
    head = 0
    count = 1
    while count > 0:
        i = ring[head]
        head = (head + 1) % n_cells
        count -= 1
        queued[i] = False
        for d in range(8):
            j = nbr[i, d]
            if j < 0:
                continue
            nd = dist[i] + _STEP[d]
            if nd < dist[j] - 1e-12:
                dist[j] = nd
                if not queued[j]:
                    ring[(head + count) % n_cells] = j
                    queued[j] = True
                    count += 1
    return dist


@njit(cache=True)
def _prepare(passable, sr, sc, gr, gc, heuristic, gamma):
    """Neighbour table and eta^gamma table.

    ``heuristic``: 0 "paper_step", 1 "goal_distance" (octile), 2 "geodesic".
    """
    n_rows, n_cols = passable.shape
    n_cells = n_rows * n_cols
    nbr = np.full((n_cells, 8), -1, dtype=np.int64)
    for r in range(n_rows):
        for c in range(n_cols):
            if not passable[r, c]:
                continue
            i = r * n_cols + c
            for d in range(8):
                nr = r + MOVE_DR[d]
                nc = c + MOVE_DC[d]
                if nr < 0 or nr >= n_rows or nc < 0 or nc >= n_cols or not passable[nr, nc]:
                    continue
                if d % 2 == 1 and (not passable[nr, c] or not passable[r, nc]):
                    continue  # no corner cutting
                nbr[i, d] = nr * n_cols + nc
    goal = gr * n_cols + gc
    if heuristic == 2:
        h_cell = _distance_field(nbr, goal)
    else:
        h_cell = np.zeros(n_cells)
        for i in range(n_cells):
            ar = abs(i // n_cols - gr)
            ac = abs(i % n_cols - gc)
            h_cell[i] = abs(ar - ac) + 1.4142135623730951 * min(ar, ac)
    eta_pow = np.zeros((n_cells, 8))
    for i in range(n_cells):
        for d in range(8):
            j = nbr[i, d]
            if j < 0:
                continue
            if heuristic == 0:
                eta = 1.0 / _STEP[d]
            elif np.isfinite(h_cell[j]):
                eta = 1.0 / (_STEP[d] + h_cell[j])
            else:
                eta = 0.0  # geodesic: j cannot reach the goal, never step there
            eta_pow[i, d] = eta ** gamma
    return nbr, eta_pow


@njit(cache=True)
def _colony(nbr, eta_pow, v_table, start, goal, m, n_iter, phi, rho, q, tau0,
            delta, zeta, max_moves, ranked, elitist, seed):
    """Run the whole colony; returns the best path and the bookkeeping.

    Returns (best_cells, best_dirs, best_moves, best_score, history, successes,
    dead_ends, step_limits): the best path as cell indices (best_moves + 1 of them)
    and directions, its score, the best-so-far score after each iteration (inf
    while none), the number of successful ants per iteration, and the total
    number of ants that failed each way.
    """
    np.random.seed(seed)
    n_cells = nbr.shape[0]
    tau = np.full((n_cells, 8), tau0)
    ant_cells = np.empty((m, max_moves + 1), dtype=np.int64)
    ant_dirs = np.empty((m, max_moves), dtype=np.int64)
    ant_moves = np.zeros(m, dtype=np.int64)
    scores = np.zeros(m)
    success = np.zeros(m, dtype=np.bool_)
    amounts = np.zeros(m)
    visit = np.zeros(n_cells, dtype=np.int64)  # walk id that last visited the cell (tabu list)
    allowed = np.zeros(8, dtype=np.bool_)
    weights = np.zeros(8)

    best_cells = np.empty(max_moves + 1, dtype=np.int64)
    best_dirs = np.empty(max_moves, dtype=np.int64)
    best_moves = -1
    best_score = np.inf
    history = np.full(n_iter, np.inf)
    successes = np.zeros(n_iter, dtype=np.int64)
    dead_ends = 0
    step_limits = 0
    walk_id = 0

    for it in range(n_iter):
        it_best = -1
        for k in range(m):
            walk_id += 1
            pos = start
            prev = 8
            moves = 0
            visit[pos] = walk_id
            ant_cells[k, 0] = pos
            outcome = _ANT_OK
            while pos != goal:
                if moves >= max_moves:
                    outcome = _ANT_STEP_LIMIT
                    break
                for d in range(8):
                    j = nbr[pos, d]
                    allowed[d] = j >= 0 and visit[j] != walk_id
                total = transition_weights(tau[pos], eta_pow[pos], v_table[prev], allowed, phi, weights)
                if total <= 0.0:
                    outcome = _ANT_DEAD_END
                    break
                # Roulette wheel (Step 2).
                u = np.random.random() * total
                chosen = -1
                acc = 0.0
                for d in range(8):
                    if weights[d] > 0.0:
                        chosen = d
                        acc += weights[d]
                        if u < acc:
                            break
                j = nbr[pos, chosen]
                ant_dirs[k, moves] = chosen
                moves += 1
                ant_cells[k, moves] = j
                visit[j] = walk_id
                prev = chosen
                pos = j
            ant_moves[k] = moves
            if outcome == _ANT_OK:
                success[k] = True
                scores[k] = path_score(ant_dirs[k], moves, delta, zeta)[2]
                if it_best < 0 or scores[k] < scores[it_best]:
                    it_best = k
            else:
                success[k] = False
                scores[k] = np.inf
                if outcome == _ANT_DEAD_END:
                    dead_ends += 1
                else:
                    step_limits += 1

        n_ok = 0
        for k in range(m):
            if success[k]:
                n_ok += 1
        successes[it] = n_ok
        candidate = -1
        if it_best >= 0 and scores[it_best] < best_score:
            candidate = it_best
        cand_score = scores[it_best] if it_best >= 0 else np.inf
        cand_moves = ant_moves[it_best] if it_best >= 0 else 0
        cand_cells = ant_cells[it_best, : cand_moves + 1].copy() if candidate >= 0 else best_cells[:1]
        cand_dirs = ant_dirs[it_best, :cand_moves].copy() if candidate >= 0 else best_dirs[:0]

        # Step 3 (Eq. 15-16): ant s takes the best path found before this iteration.
        if elitist and best_moves >= 0:
            s = elitist_ant(success, np.random.random())
            ant_moves[s] = best_moves
            ant_cells[s, : best_moves + 1] = best_cells[: best_moves + 1]
            ant_dirs[s, :best_moves] = best_dirs[:best_moves]
            scores[s] = best_score
            success[s] = True

        # Step 4 (Eq. 13-14, or Eq. 7-9 for the conventional colony).
        deposit_amounts(scores, success, q, ranked, amounts)
        evaporate_and_deposit(tau, rho, ant_cells, ant_dirs, ant_moves, amounts)

        if candidate >= 0:
            best_moves = cand_moves
            best_cells[: cand_moves + 1] = cand_cells
            best_dirs[:cand_moves] = cand_dirs
            best_score = cand_score
        history[it] = best_score

    if best_moves < 0:
        return (best_cells[:0], best_dirs[:0], best_moves, best_score, history,
                successes, dead_ends, step_limits)
    return (best_cells[: best_moves + 1].copy(), best_dirs[:best_moves].copy(), best_moves,
            best_score, history, successes, dead_ends, step_limits)


class _Colony:
    """Shared ``plan()`` of both ACO planners; subclasses fix the variant."""

    name = ""
    Params = ACOParams
    _ranked = False
    _elitist = False

    def __init__(self, params: ACOParams | None = None) -> None:
        self.params = params if params is not None else ACOParams()
        self._v = self._corner_table()

    def _corner_table(self) -> np.ndarray:
        raise NotImplementedError

    def _score_weights(self) -> tuple[float, float]:
        raise NotImplementedError

    def plan(self, cells, start, goal, rng: np.random.Generator) -> PlanResult:
        failure = validate_endpoints(cells, start, goal)
        if failure is not None:
            return failure
        p = self.params
        sr, sc = int(start[0]), int(start[1])
        gr, gc = int(goal[0]), int(goal[1])
        if (sr, sc) == (gr, gc):
            return PlanResult.success(np.array([[sr, sc]]), iterations=0, info={"score": 0.0})
        mask = traversable(cells, start)
        n_rows, n_cols = mask.shape
        if not reachable(mask, (sr, sc))[gr, gc]:  # "no path" told apart from "not found"
            return PlanResult.failure(
                PlanStatus.NO_PATH, f"goal {(gr, gc)} is not reachable from start {(sr, sc)}"
            )
        nbr, eta_pow = _prepare(mask, sr, sc, gr, gc, _HEURISTIC_CODES[p.heuristic], float(p.gamma))
        # The tabu list bounds a walk by the number of cells anyway.
        n_cells = n_rows * n_cols
        max_moves = n_cells - 1 if p.max_steps == 0 else min(p.max_steps, n_cells - 1)
        delta, zeta = self._score_weights()
        seed = int(rng.integers(0, 2**32))
        (best_cells, _dirs, best_moves, best_score, history, successes,
         dead_ends, step_limits) = _colony(
            nbr, eta_pow, self._v, sr * n_cols + sc, gr * n_cols + gc, p.ants, p.iterations,
            float(p.phi), float(p.rho), float(p.q), float(p.tau0), delta, zeta, max_moves,
            self._ranked, self._elitist, seed,
        )
        info = {
            "best_score_history": history,
            "successful_ants": successes,
            "dead_ends": int(dead_ends),
            "step_limits": int(step_limits),
            "seed": seed,
        }
        if best_moves < 0:
            return PlanResult.failure(
                PlanStatus.BUDGET_EXCEEDED,
                f"no ant reached goal {(gr, gc)} in {p.iterations} iterations of {p.ants} ants "
                f"({dead_ends} dead ends, {step_limits} at the {max_moves}-move limit)",
                iterations=p.iterations,
                info=info,
            )
        path = np.stack((best_cells // n_cols, best_cells % n_cols), axis=1)
        info["score"] = float(best_score)
        return PlanResult.success(path, iterations=p.iterations, info=info)

    def warmup(self) -> None:
        """Compile the kernels (cached on disk) before the first timed call."""
        warmup()


class ImprovedACO(_Colony):
    """The paper's improved ACO: corner heuristic, ranked score update, elitist reuse."""

    name = "improved_aco"
    _ranked = True
    _elitist = True

    def _corner_table(self) -> np.ndarray:
        return corner_table(self.params.corner_mode, float(self.params.corner_weight))

    def _score_weights(self) -> tuple[float, float]:
        return float(self.params.delta), float(self.params.zeta)


class ConventionalACO(_Colony):
    """Conventional ACO (Eq. 5-9): no corner term, every successful ant deposits Q / L.

    Uses ``ants, iterations, phi, gamma, rho, q, tau0, heuristic, max_steps`` of
    ``ACOParams``; ``delta, zeta, corner_mode, corner_weight`` do not apply.
    """

    name = "aco"

    def _corner_table(self) -> np.ndarray:
        return corner_table(None)

    def _score_weights(self) -> tuple[float, float]:
        return 1.0, 0.0


def warmup() -> None:
    """Compile every kernel once (a few seconds the first time, then from the disk cache)."""
    cells = np.zeros((5, 5), dtype=np.int8)
    rng = np.random.default_rng(0)
    small = ACOParams(ants=2, iterations=2)
    ImprovedACO(small).plan(cells, (2, 2), (4, 4), rng)
    ConventionalACO(small).plan(cells, (2, 2), (0, 0), rng)
