"""Acceptance of the improved ACO on 200 random 17x17 local grids (brief: h2_aco_astar).

The yardsticks are exact: A* for the shortest length, and ``score_optimal_path`` for the
minimum of delta*L + zeta*T.
"""
from __future__ import annotations

import numpy as np
import pytest

from antnav.services.common.grid import EXPANDED, FREE, OCCUPIED, count_corners, path_length
from antnav.services.planner.aco import ACOParams, ConventionalACO, ImprovedACO
from antnav.services.planner.astar import astar, score_optimal_path
from antnav.services.planner.base import PlanStatus, traversable

N_GRIDS = 200
SIZE = 17
N_OBSTACLES = 12  # each with its 8-neighbour expansion: about a third of the grid blocked


def random_local_grid(rng: np.random.Generator, size: int = SIZE, n_obstacles: int = N_OBSTACLES):
    """A local grid like perception's: occupied cells, their 8 neighbours EXPANDED, robot in the centre.

    The goal is a FREE cell at least 4 moves from the start with a path between them.
    """
    while True:
        cells = np.full((size, size), FREE, dtype=np.int8)
        occupied = rng.integers(0, size, size=(n_obstacles, 2))
        for r, c in occupied:
            cells[max(r - 1, 0): r + 2, max(c - 1, 0): c + 2] = EXPANDED
        for r, c in occupied:
            cells[r, c] = OCCUPIED
        start = (size // 2, size // 2)
        if cells[start] == OCCUPIED:
            continue
        free = np.argwhere(cells == FREE)
        goal = tuple(int(v) for v in free[rng.integers(len(free))])
        path = astar(traversable(cells, start), start, goal)
        if path is not None and len(path) >= 5:
            return cells, start, goal


@pytest.fixture(scope="module")
def cases():
    rng = np.random.default_rng(20240601)
    return [random_local_grid(rng) for _ in range(N_GRIDS)]


def _score(path, delta, zeta):
    return delta * path_length(path) + zeta * count_corners(path)


def test_length_within_3_percent_of_astar_with_zeta_zero(cases):
    planner = ImprovedACO(ACOParams(delta=1.0, zeta=0.0))
    aco_lengths, astar_lengths = [], []
    for i, (cells, start, goal) in enumerate(cases):
        result = planner.plan(cells, start, goal, np.random.default_rng(i))
        assert result.status is PlanStatus.OK, (i, result.reason)
        aco_lengths.append(result.length)
        astar_lengths.append(path_length(astar(traversable(cells, start), start, goal)))
    assert np.mean(aco_lengths) <= 1.03 * np.mean(astar_lengths)
    # A* is exact: no ant may beat it.
    assert np.all(np.array(aco_lengths) >= np.array(astar_lengths) - 1e-9)


def test_group2_score_within_3_percent_of_exact_optimum(cases):
    delta, zeta = 0.7, 0.3
    planner = ImprovedACO(ACOParams(delta=delta, zeta=zeta))
    aco_scores, best_scores = [], []
    for i, (cells, start, goal) in enumerate(cases):
        result = planner.plan(cells, start, goal, np.random.default_rng(i))
        assert result.status is PlanStatus.OK, (i, result.reason)
        assert result.info["score"] == pytest.approx(_score(result.cells, delta, zeta))
        aco_scores.append(result.info["score"])
        optimum = score_optimal_path(traversable(cells, start), start, goal, delta, zeta)
        best_scores.append(_score(optimum, delta, zeta))
    assert np.mean(aco_scores) <= 1.03 * np.mean(best_scores)
    assert np.all(np.array(aco_scores) >= np.array(best_scores) - 1e-9)


def test_fewer_corners_than_conventional_aco(cases):
    improved = ImprovedACO(ACOParams(delta=0.7, zeta=0.3))
    conventional = ConventionalACO(ACOParams())
    improved_corners, conventional_corners = [], []
    for i, (cells, start, goal) in enumerate(cases):
        a = improved.plan(cells, start, goal, np.random.default_rng(i))
        b = conventional.plan(cells, start, goal, np.random.default_rng(i))
        assert a.ok and b.ok, (i, a.reason, b.reason)
        improved_corners.append(a.corners)
        conventional_corners.append(b.corners)
    assert np.mean(improved_corners) < np.mean(conventional_corners)


def _is_valid_path(cells, path, start, goal):
    mask = traversable(cells, start)
    if tuple(path[0]) != tuple(start) or tuple(path[-1]) != tuple(goal):
        return False
    for (r0, c0), (r1, c1) in zip(path[:-1], path[1:]):
        dr, dc = r1 - r0, c1 - c0
        if max(abs(dr), abs(dc)) != 1 or not mask[r1, c1]:
            return False
        if dr and dc and not (mask[r0 + dr, c0] and mask[r0, c0 + dc]):
            return False
    return len({tuple(p) for p in path}) == len(path)  # the tabu list: no cell twice


@pytest.mark.parametrize("planner", [ImprovedACO(), ConventionalACO()], ids=lambda p: p.name)
def test_paths_are_valid_and_history_monotone(cases, planner):
    for i, (cells, start, goal) in enumerate(cases[:50]):
        result = planner.plan(cells, start, goal, np.random.default_rng(i))
        assert result.ok
        assert result.cells.dtype == np.int64 and result.cells.shape[1] == 2
        assert _is_valid_path(cells, result.cells, start, goal), i
        history = result.info["best_score_history"]
        assert len(history) == planner.params.iterations
        assert np.all(np.diff(history[np.isfinite(history)]) <= 0)


def test_same_seed_same_path_different_seed_can_differ(cases):
    planner = ImprovedACO()
    differ = 0
    for i, (cells, start, goal) in enumerate(cases[:40]):
        a = planner.plan(cells, start, goal, np.random.default_rng(1000 + i))
        b = planner.plan(cells, start, goal, np.random.default_rng(1000 + i))
        c = planner.plan(cells, start, goal, np.random.default_rng(5000 + i))
        assert np.array_equal(a.cells, b.cells)
        assert np.array_equal(a.info["best_score_history"], b.info["best_score_history"])
        differ += not np.array_equal(a.info["successful_ants"], c.info["successful_ants"])
    assert differ > 0  # the seed is really used
