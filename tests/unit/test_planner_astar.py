"""A* and the score-optimal search against a plain Dijkstra, by-hand cases and typed failures."""
from __future__ import annotations

import heapq
import math

import numpy as np
import pytest

from antnav.services.common.grid import EXPANDED, OCCUPIED, UNKNOWN, count_corners, path_length
from antnav.services.planner.astar import AStar, AStarParams, astar, score_optimal_path, search
from antnav.services.planner.base import PlanInputError, PlannerParamsError, PlanStatus

MOVES = [(0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1)]


def _moves_from(passable, r, c):
    n_rows, n_cols = passable.shape
    for d, (dr, dc) in enumerate(MOVES):
        nr, nc = r + dr, c + dc
        if not (0 <= nr < n_rows and 0 <= nc < n_cols) or not passable[nr, nc]:
            continue
        if dr and dc and not (passable[r + dr, c] and passable[r, c + dc]):
            continue
        yield d, nr, nc, (math.sqrt(2) if dr and dc else 1.0)


def reference_cost(passable, start, goal, w_len, w_turn):
    """Dijkstra over (cell, heading) written independently with heapq: the optimal w_len*L + w_turn*T."""
    best = {}
    heap = [(0.0, start, -1)]
    while heap:
        cost, (r, c), head = heapq.heappop(heap)
        if (r, c, head) in best:
            continue
        best[(r, c, head)] = cost
        if (r, c) == goal:
            return cost
        for d, nr, nc, step in _moves_from(passable, r, c):
            extra = w_turn if head not in (-1, d) else 0.0
            if (nr, nc, d) not in best:
                heapq.heappush(heap, (cost + w_len * step + extra, (nr, nc), d))
    return None


def _valid(passable, path, start, goal):
    assert tuple(path[0]) == start and tuple(path[-1]) == goal
    for (r0, c0), (r1, c1) in zip(path[:-1], path[1:]):
        assert (r1 - r0, c1 - c0) in MOVES
        assert passable[r1, c1]
        if r1 != r0 and c1 != c0:
            assert passable[r1, c0] and passable[r0, c1], "corner cut"


def _random_cases(n, size, density, seed):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        passable = rng.random((size, size)) > density
        free = np.argwhere(passable)
        if len(free) < 2:
            continue
        a, b = rng.choice(len(free), 2, replace=False)
        out.append((passable, tuple(int(v) for v in free[a]), tuple(int(v) for v in free[b])))
    return out


def test_astar_is_exact_against_dijkstra():
    unreachable = 0
    for passable, start, goal in _random_cases(150, 12, 0.3, seed=1):
        path = astar(passable, start, goal)
        ref = reference_cost(passable, start, goal, 1.0, 0.0)
        if ref is None:
            assert path is None
            unreachable += 1
            continue
        _valid(passable, path, start, goal)
        assert path_length(path) == pytest.approx(ref)
    assert 0 < unreachable < 150  # both branches exercised


@pytest.mark.parametrize("delta,zeta", [(0.7, 0.3), (1.0, 0.0), (1.0, 2.0), (0.2, 1.0)])
def test_score_optimal_is_exact_against_dijkstra(delta, zeta):
    for passable, start, goal in _random_cases(80, 10, 0.25, seed=2):
        path = score_optimal_path(passable, start, goal, delta, zeta)
        ref = reference_cost(passable, start, goal, delta, zeta)
        if ref is None:
            assert path is None
            continue
        _valid(passable, path, start, goal)
        assert delta * path_length(path) + zeta * count_corners(path) == pytest.approx(ref)


def test_score_optimal_trades_length_for_corners():
    # Open 3x6 grid from (0, 0) to (2, 5): the shortest paths (3 + 2 sqrt 2) need >= 1 corner;
    # no path without a corner exists, so T = 1 is optimal with any zeta.
    passable = np.ones((3, 6), dtype=bool)
    path = score_optimal_path(passable, (0, 0), (2, 5), 0.7, 0.3)
    assert count_corners(path) == 1
    assert path_length(path) == pytest.approx(3 + 2 * math.sqrt(2))
    # A wiggly shortest path exists too: plain A* minimises L only.
    assert path_length(astar(passable, (0, 0), (2, 5))) == pytest.approx(3 + 2 * math.sqrt(2))


def test_turn_penalty_matches_score_search():
    for passable, start, goal in _random_cases(40, 10, 0.2, seed=3):
        a = astar(passable, start, goal, turn_penalty=0.5)
        b = score_optimal_path(passable, start, goal, 1.0, 0.5)
        if a is None:
            assert b is None
            continue
        assert path_length(a) + 0.5 * count_corners(a) == pytest.approx(
            path_length(b) + 0.5 * count_corners(b))


def test_no_corner_cutting_by_hand():
    passable = np.ones((2, 2), dtype=bool)
    passable[0, 1] = False
    path = astar(passable, (0, 0), (1, 1))
    assert path.tolist() == [[0, 0], [1, 0], [1, 1]]  # not the diagonal
    passable[1, 0] = False
    assert astar(passable, (0, 0), (1, 1)) is None


def test_deterministic_and_large_grid():
    rng = np.random.default_rng(4)
    passable = rng.random((200, 200)) > 0.2
    passable[0, 0] = passable[199, 199] = True
    a = astar(passable, (0, 0), (199, 199))
    b = astar(passable, (0, 0), (199, 199))
    assert a is not None and np.array_equal(a, b)
    _valid(passable, a, (0, 0), (199, 199))
    assert path_length(a) >= 199 * math.sqrt(2) - 1e-9


def test_input_errors():
    passable = np.ones((4, 4), dtype=bool)
    with pytest.raises(PlanInputError):
        astar(passable, (0, 0), (4, 0))
    with pytest.raises(PlanInputError):
        astar(passable.astype(np.int8), (0, 0), (1, 1))
    with pytest.raises(PlanInputError):
        search(passable, (0, 0), (1, 1), 0.0, 0.0)
    with pytest.raises(PlanInputError):
        score_optimal_path(passable, (0, 0), (1, 1), -1.0, 0.3)


def test_astar_planner_interface():
    cells = np.zeros((7, 7), dtype=np.int8)
    cells[1:6, 3] = OCCUPIED
    cells[3, 2] = EXPANDED
    planner = AStar()
    r = planner.plan(cells, (3, 0), (3, 6), None)
    assert r.status is PlanStatus.OK
    assert r.length == pytest.approx(path_length(r.cells)) and r.corners == count_corners(r.cells)
    # Around the wall end at row 6: octile (3,0)->(6,2), two straight moves, octile (6,4)->(3,6).
    assert r.length == pytest.approx(4 + 4 * math.sqrt(2))
    assert r.iterations > 0 and r.cells.dtype == np.int64
    # The start may sit in the margin; the goal may not.
    assert planner.plan(cells, (3, 2), (0, 0), None).ok
    assert planner.plan(cells, (0, 0), (3, 2), None).status is PlanStatus.GOAL_BLOCKED
    cells[0, 0] = UNKNOWN
    assert planner.plan(cells, (0, 0), (6, 6), None).status is PlanStatus.START_BLOCKED
    cells[:, 3] = OCCUPIED
    r = planner.plan(cells, (3, 1), (3, 6), None)
    assert r.status is PlanStatus.NO_PATH and r.cells.shape == (0, 2) and r.reason


def test_astar_params():
    with pytest.raises(PlannerParamsError):
        AStarParams(turn_penalty=-1.0)
    cells = np.zeros((3, 6), dtype=np.int8)
    r = AStar(AStarParams(turn_penalty=5.0)).plan(cells, (0, 0), (2, 5), None)
    assert r.ok and r.corners == 1
