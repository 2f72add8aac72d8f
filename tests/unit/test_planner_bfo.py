"""BFO: the cost by hand, determinism, valid paths, typed failures."""
from __future__ import annotations

import math

import numpy as np
import pytest

from antnav.services.common.grid import EXPANDED, FREE, OCCUPIED, count_corners, path_length
from antnav.services.planner.astar import astar
from antnav.services.planner.base import PlanInputError, PlannerParamsError, PlanStatus
from antnav.services.planner.bfo import _T_KEEP, BFO, BFOParams, _cost, cost_reach, obstacle_rows


def assert_valid_path(cells, path, start, goal):
    assert tuple(path[0]) == tuple(start) and tuple(path[-1]) == tuple(goal)
    assert len({tuple(p) for p in path}) == len(path), "a cell is visited twice"
    for (r0, c0), (r1, c1) in zip(path[:-1], path[1:]):
        dr, dc = r1 - r0, c1 - c0
        assert max(abs(dr), abs(dc)) == 1
        assert cells[r1, c1] == FREE
        if dr and dc:
            assert cells[r0 + dr, c0] == FREE or (r0 + dr, c0) == tuple(start)
            assert cells[r0, c0 + dc] == FREE or (r0, c0 + dc) == tuple(start)


def _wall_grid():
    cells = np.zeros((17, 17), dtype=np.int8)
    cells[5:12, 8] = OCCUPIED
    cells[4:13, 7] = EXPANDED
    cells[4:13, 9] = EXPANDED
    cells[4, 8] = cells[12, 8] = EXPANDED
    return cells


def test_cost_by_hand():
    passable = np.ones((5, 5), dtype=np.bool_)
    passable[0, 1] = False
    cells = np.zeros((5, 5), dtype=np.int8)
    cells[0, 1] = OCCUPIED
    row_start, obst_c = obstacle_rows(cells)
    sigma = 0.6
    inv = 1.0 / (2 * sigma * sigma)
    far = (_T_KEEP, cost_reach(sigma))

    def cost(y, x):
        return _cost(y, x, passable, row_start, obst_c, 3.0, 4.0, 1.0, 2.0, inv, *far)

    # Point (row 0, col 0), goal (row 3, col 4): distance 5; one obstacle at distance 1.
    assert cost(0.0, 0.0) == pytest.approx(5.0 + 2.0 * math.exp(-1.0 / 0.72))
    # A point inside the blocked cell carries the penalty; so does a point outside the grid.
    assert cost(0.1, 1.2) > 1e5
    assert cost(-0.6, 0.0) > 1e5


def test_same_seed_same_path():
    cells = _wall_grid()
    planner = BFO()
    a = planner.plan(cells, (8, 1), (8, 15), np.random.default_rng(3))
    b = planner.plan(cells, (8, 1), (8, 15), np.random.default_rng(3))
    assert a.status == b.status and np.array_equal(a.cells, b.cells)
    assert a.info["evaluations"] == b.info["evaluations"] > 0


def test_open_grid_goes_straight():
    cells = np.zeros((9, 9), dtype=np.int8)
    result = BFO().plan(cells, (4, 0), (4, 8), np.random.default_rng(0))
    assert result.ok
    assert result.length == pytest.approx(8.0)


def test_around_a_wall_paths_are_valid():
    cells = _wall_grid()
    optimum = path_length(astar(cells == FREE, (8, 1), (8, 15)))
    reached = 0
    for seed in range(10):
        result = BFO().plan(cells, (8, 1), (8, 15), np.random.default_rng(seed))
        if result.ok:
            reached += 1
            assert_valid_path(cells, result.cells, (8, 1), (8, 15))
            assert result.length >= optimum - 1e-9
            assert result.corners == count_corners(result.cells)
        else:
            assert result.status in (PlanStatus.NO_PATH, PlanStatus.BUDGET_EXCEEDED)
    assert reached >= 8


def test_random_grids_valid_paths():
    rng = np.random.default_rng(11)
    ok = 0
    for _ in range(60):
        cells = np.where(rng.random((13, 13)) < 0.1, OCCUPIED, FREE).astype(np.int8)
        start, goal = (6, 6), (int(rng.integers(13)), int(rng.integers(13)))
        cells[start] = FREE
        cells[goal] = FREE
        if start == goal:
            continue
        result = BFO().plan(cells, start, goal, rng)
        if result.ok:
            ok += 1
            assert_valid_path(cells, result.cells, start, goal)
    assert ok > 30


def test_goal_in_another_component_is_a_dead_end():
    cells = np.zeros((7, 7), dtype=np.int8)
    cells[:, 3] = OCCUPIED  # a full wall splits the grid
    result = BFO().plan(cells, (3, 0), (3, 6), np.random.default_rng(0))
    assert result.status is PlanStatus.NO_PATH
    assert result.reason.startswith("dead end")
    partial = result.info["partial"]
    assert (partial[:, 1] < 3).all()


def test_budget_and_endpoints():
    cells = np.zeros((9, 9), dtype=np.int8)
    budget = BFO(BFOParams(max_steps=2)).plan(cells, (4, 0), (4, 8), np.random.default_rng(0))
    assert budget.status is PlanStatus.BUDGET_EXCEEDED
    cells[0, 0] = OCCUPIED
    cells[8, 8] = EXPANDED
    assert BFO().plan(cells, (0, 0), (4, 4), np.random.default_rng(0)).status is PlanStatus.START_BLOCKED
    assert BFO().plan(cells, (4, 4), (8, 8), np.random.default_rng(0)).status is PlanStatus.GOAL_BLOCKED
    assert BFO().plan(cells, (8, 8), (4, 4), np.random.default_rng(0)).ok  # start in the margin


@pytest.mark.parametrize(
    "kwargs",
    [dict(n_bacteria=1), dict(chemotactic_steps=0), dict(swim_length=-1), dict(step_size=0.0),
     dict(elimination_prob=1.5), dict(k_obstacle=-1.0), dict(obstacle_sigma=float("inf")),
     dict(max_steps=0), dict(n_bacteria=2.5)],
)
def test_bad_params(kwargs):
    with pytest.raises(PlannerParamsError):
        BFOParams(**kwargs)


def test_rng_is_required():
    with pytest.raises(PlanInputError):
        BFO().plan(np.zeros((5, 5), dtype=np.int8), (0, 0), (4, 4), None)
