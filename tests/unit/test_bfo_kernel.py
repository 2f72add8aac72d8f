"""BFO's windowed repellent sum and its kept costs against the form they replaced.

The reference below is the kernel as it was before (a loop over every obstacle cell, each cost
computed anew), written out again. With the old cut (t < 746, exactly the terms that are not
0.0) the new kernel gives the same paths and evaluation counts bit for bit: the window and the
kept costs change nothing. With the cut in force (t < -ln(1e-17)) a cost moves by about one unit
in its last place at most, and the paths of these grids are the same.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from antnav.services.common.grid import EXPANDED, FREE, MOVE_DC, MOVE_DR, OCCUPIED
from antnav.services.planner.base import traversable
from antnav.services.planner.bfo import (_BLOCKED_PENALTY, _DEAD_END, _OUT_OF_STEPS, _REACHED, _T_KEEP, BFO,
                                         BFOParams, _bfo_path, _clamp_to_disc, _cost, _random_in_disc,
                                         cost_reach, obstacle_rows)


@njit
def _ref_cost(y, x, passable, obst_r, obst_c, gr, gc, k_goal, k_obst, inv_two_sigma2):
    """J(p) of the module docstring for the point (row y, column x)."""
    n_rows, n_cols = passable.shape
    j = k_goal * math.sqrt((y - gr) ** 2 + (x - gc) ** 2)
    rep = 0.0
    for i in range(obst_r.shape[0]):
        d2 = (y - obst_r[i]) ** 2 + (x - obst_c[i]) ** 2
        t = d2 * inv_two_sigma2
        if t < 746.0:  # beyond it exp(-t) is exactly 0.0 and adds nothing: skipped, the sum is the same
            rep += math.exp(-t)
    j += k_obst * rep
    r = int(math.floor(y + 0.5))
    c = int(math.floor(x + 0.5))
    if r < 0 or r >= n_rows or c < 0 or c >= n_cols or not passable[r, c]:
        j += _BLOCKED_PENALTY
    return j


@njit
def _ref_forage(cy, cx, passable, obst_r, obst_c, gr, gc, k_goal, k_obst, inv_two_sigma2,
            n_bact, n_chem, n_swim, step, radius, n_repro, n_elim, p_elim):
    """One path step: the colony's best point around (cy, cx); returns (y, x, evaluations)."""
    by = np.empty(n_bact)
    bx = np.empty(n_bact)
    health = np.zeros(n_bact)
    for i in range(n_bact):
        by[i], bx[i] = _random_in_disc(cy, cx, radius)
    best_y, best_x = cy, cx
    best_j = _ref_cost(cy, cx, passable, obst_r, obst_c, gr, gc, k_goal, k_obst, inv_two_sigma2)
    evals = 1
    for _elim in range(n_elim):
        for _repro in range(n_repro):
            health[:] = 0.0
            for _chem in range(n_chem):
                for i in range(n_bact):
                    j_last = _ref_cost(by[i], bx[i], passable, obst_r, obst_c, gr, gc, k_goal, k_obst,
                                   inv_two_sigma2)
                    evals += 1
                    if j_last < best_j:
                        best_j, best_y, best_x = j_last, by[i], bx[i]
                    # Tumble: a random direction, one move.
                    a = 2.0 * math.pi * np.random.random()
                    uy = math.sin(a)
                    ux = math.cos(a)
                    by[i], bx[i] = _clamp_to_disc(by[i] + step * uy, bx[i] + step * ux, cy, cx, radius)
                    j_new = _ref_cost(by[i], bx[i], passable, obst_r, obst_c, gr, gc, k_goal, k_obst,
                                  inv_two_sigma2)
                    evals += 1
                    # Swim: keep the direction while the cost falls.
                    m = 0
                    while m < n_swim and j_new < j_last:
                        m += 1
                        j_last = j_new
                        if j_last < best_j:
                            best_j, best_y, best_x = j_last, by[i], bx[i]
                        by[i], bx[i] = _clamp_to_disc(by[i] + step * uy, bx[i] + step * ux, cy, cx, radius)
                        j_new = _ref_cost(by[i], bx[i], passable, obst_r, obst_c, gr, gc, k_goal, k_obst,
                                      inv_two_sigma2)
                        evals += 1
                    if j_new < best_j:
                        best_j, best_y, best_x = j_new, by[i], bx[i]
                    health[i] += j_new
            # Reproduction: the healthier half (lower accumulated cost) splits and
            # replaces the other half; stable order so equal health is deterministic.
            order = np.argsort(health, kind="mergesort")
            half = n_bact // 2
            for k in range(half):
                src = order[k]
                dst = order[n_bact - 1 - k]
                by[dst] = by[src]
                bx[dst] = bx[src]
        # Elimination and dispersal.
        for i in range(n_bact):
            if np.random.random() < p_elim:
                by[i], bx[i] = _random_in_disc(cy, cx, radius)
    return best_y, best_x, evals


@njit
def _ref_bfo_path(passable, obst_r, obst_c, sr, sc, gr, gc, k_goal, k_obst, sigma,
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
            y, x, e = _ref_forage(float(r), float(c), passable, obst_r, obst_c, float(gr), float(gc),
                              k_goal, k_obst, inv_two_sigma2, n_bact, n_chem, n_swim, step, radius,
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


RNG = np.random.default_rng(16)
P = BFOParams()


def random_grid(n, density):
    cells = np.full((n, n), FREE, dtype=np.int8)
    pick = RNG.random((n, n))
    cells[pick < density] = OCCUPIED
    cells[(pick >= density) & (pick < 1.5 * density)] = EXPANDED
    return cells


def endpoints(cells):
    free = np.argwhere(cells == FREE)
    a, b = RNG.choice(len(free), 2, replace=False)
    return tuple(int(v) for v in free[a]), tuple(int(v) for v in free[b])


def run_both(cells, start, goal, seed, t_keep):
    """(new kernel's path, code, evaluations), (reference's)."""
    mask = np.ascontiguousarray(traversable(cells, start))
    row_start, cols = obstacle_rows(cells)
    obst_r, obst_c = np.nonzero((cells == OCCUPIED) | (cells == EXPANDED))
    common = (P.n_bacteria, P.chemotactic_steps, P.swim_length, P.step_size, P.sample_radius, P.reproduction_steps,
              P.elimination_steps, P.elimination_prob, P.max_steps, seed)
    buf, k, code, ev = _bfo_path(mask, row_start, cols, start[0], start[1], goal[0], goal[1], P.k_goal, P.k_obstacle,
                                 P.obstacle_sigma, t_keep, cost_reach(P.obstacle_sigma, t_keep), *common)
    rbuf, rk, rcode, rev = _ref_bfo_path(mask, obst_r.astype(np.float64), obst_c.astype(np.float64), start[0],
                                         start[1], goal[0], goal[1], P.k_goal, P.k_obstacle, P.obstacle_sigma, *common)
    return (buf[:k].copy(), code, ev), (rbuf[:rk].copy(), rcode, rev)


CASES = [(n, density) for n in (9, 17, 41) for density in (0.05, 0.2, 0.4)]


@pytest.mark.parametrize("n,density", CASES)
def test_with_the_old_cut_the_paths_are_those_of_the_old_kernel(n, density):
    for trial in range(4):
        cells = random_grid(n, density)
        start, goal = endpoints(cells)
        new, ref = run_both(cells, start, goal, 1000 * n + trial, 746.0)
        assert np.array_equal(new[0], ref[0]) and new[1:] == ref[1:]


@pytest.mark.parametrize("n,density", CASES)
def test_with_the_cut_in_force_the_paths_stay(n, density):
    for trial in range(4):
        cells = random_grid(n, density)
        start, goal = endpoints(cells)
        new, ref = run_both(cells, start, goal, 7 + 1000 * n + trial, _T_KEEP)
        assert np.array_equal(new[0], ref[0]) and new[1:] == ref[1:]


def test_the_cost_is_the_old_sum_less_terms_below_1e_17():
    inv = 1.0 / (2.0 * P.obstacle_sigma ** 2)
    for n, density in CASES:
        cells = random_grid(n, density)
        passable = cells == FREE
        row_start, cols = obstacle_rows(cells)
        obst_r, obst_c = (a.astype(np.float64) for a in np.nonzero((cells == OCCUPIED) | (cells == EXPANDED)))
        for y, x in RNG.uniform(-2.0, n + 1.0, (200, 2)):
            gy, gx = RNG.uniform(0, n, 2)
            ref = _ref_cost(y, x, passable, obst_r, obst_c, gy, gx, P.k_goal, P.k_obstacle, inv)
            exact = _cost(y, x, passable, row_start, cols, gy, gx, P.k_goal, P.k_obstacle, inv, 746.0,
                          cost_reach(P.obstacle_sigma, 746.0))
            assert exact == ref  # same terms, same order: the same bits
            cut = _cost(y, x, passable, row_start, cols, gy, gx, P.k_goal, P.k_obstacle, inv, _T_KEEP,
                        cost_reach(P.obstacle_sigma))
            # what is dropped: each term below 1e-17, and the sum only loses them
            dropped = sum(math.exp(-t) for t in ((y - obst_r) ** 2 + (x - obst_c) ** 2) * inv if t >= _T_KEEP)
            assert cut <= ref
            assert ref - cut <= P.k_obstacle * dropped + 4 * np.spacing(ref)


def test_the_window_reaches_every_kept_term():
    # the cut is exp(-t) = 1e-17, and cost_reach bounds the distance of every term kept by it
    assert math.exp(-_T_KEEP) == pytest.approx(1e-17)
    for sigma in (0.3, 0.6, 1.0, 2.5):
        inv = 1.0 / (2.0 * sigma * sigma)
        reach = cost_reach(sigma)
        d = reach * (1.0 - 1e-12)
        assert (d * d) * inv < _T_KEEP * (1.0 + 1e-6)
        assert (reach * 1.0001) ** 2 * inv > _T_KEEP


def test_obstacle_rows_are_the_cells_by_row():
    cells = random_grid(13, 0.3)
    row_start, cols = obstacle_rows(cells)
    for r in range(13):
        expected = np.nonzero((cells[r] == OCCUPIED) | (cells[r] == EXPANDED))[0]
        assert np.array_equal(cols[row_start[r]:row_start[r + 1]], expected.astype(np.float64))


def test_the_planner_uses_the_cut():
    cells = random_grid(41, 0.2)
    start, goal = endpoints(cells)
    result = BFO().plan(cells, start, goal, np.random.default_rng(5))
    seed = int(np.random.default_rng(5).integers(0, 2**32))
    new, _ref = run_both(cells, start, goal, seed, _T_KEEP)
    path = result.cells if result.ok else result.info["partial"]
    assert np.array_equal(path, new[0]) and result.info["evaluations"] == new[2]
