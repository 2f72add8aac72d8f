"""APF: the potential values by hand, greedy descent, the local-minimum failure, typed failures."""
from __future__ import annotations

import math

import numpy as np
import pytest

from antnav.services.common.grid import EXPANDED, FREE, OCCUPIED, UNKNOWN, path_length
from antnav.services.planner.apf import APF, APFParams, obstacle_distance, potential_field
from antnav.services.planner.astar import astar
from antnav.services.planner.base import PlannerParamsError, PlanStatus

RNG = np.random.default_rng(0)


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


def test_obstacle_distance_by_hand():
    cells = np.zeros((3, 5), dtype=np.int8)
    cells[0, 4] = OCCUPIED
    cells[2, 0] = EXPANDED
    cells[1, 2] = UNKNOWN  # not an obstacle for the field
    d = obstacle_distance(cells)
    assert d[0, 4] == 0.0 and d[2, 0] == 0.0
    assert d[0, 2] == pytest.approx(2.0)  # to (0, 4)
    assert d[1, 1] == pytest.approx(math.sqrt(2.0))  # to (2, 0)
    assert d[1, 2] == pytest.approx(math.sqrt(5.0))  # to (0, 4) and to (2, 0), both sqrt 5
    assert np.all(np.isinf(obstacle_distance(np.zeros((2, 2), dtype=np.int8))))



def test_obstacle_distance_equals_the_brute_force_minimum():
    """The separable passes give exactly the minimum over every obstacle cell (the definition)."""
    rng = np.random.default_rng(7)
    for _ in range(200):
        shape = tuple(int(n) for n in rng.integers(1, 30, 2))
        cells = rng.choice([FREE, OCCUPIED, EXPANDED, UNKNOWN], size=shape, p=rng.dirichlet(np.ones(4)))
        cells = cells.astype(np.int8)
        obs_r, obs_c = np.nonzero((cells == OCCUPIED) | (cells == EXPANDED))
        rows, cols = np.indices(shape)
        if obs_r.size:
            want = np.sqrt(((rows[..., None] - obs_r) ** 2 + (cols[..., None] - obs_c) ** 2).min(axis=-1))
        else:
            want = np.full(shape, np.inf)
        assert np.array_equal(obstacle_distance(cells), want)

def test_potential_by_hand():
    cells = np.zeros((3, 5), dtype=np.int8)
    cells[0, 4] = OCCUPIED
    params = APFParams(k_att=1.0, k_rep=20.0, influence_radius=2.5)
    u = potential_field(cells, (1, 0), params)
    # (0, 2): d_goal = sqrt 5 -> 0.5 * 5 = 2.5; rho = 2 <= 2.5 -> 0.5 * 20 * (1/2 - 1/2.5)^2 = 0.1.
    assert u[0, 2] == pytest.approx(2.6)
    # (1, 1): d_goal = 1 -> 0.5; rho = sqrt 10 > 2.5 -> no repulsion.
    assert u[1, 1] == pytest.approx(0.5)
    assert u[1, 0] == 0.0
    assert math.isinf(u[0, 4])
    conic = potential_field(cells, (1, 0), APFParams(attractive="conic", k_att=2.0, k_rep=20.0,
                                                     influence_radius=2.5))
    assert conic[0, 2] == pytest.approx(2.0 * math.sqrt(5.0) + 0.1)


def test_open_grid_descends_straight_to_the_goal():
    cells = np.zeros((9, 9), dtype=np.int8)
    result = APF().plan(cells, (4, 0), (4, 8), RNG)
    assert result.ok
    assert result.cells.tolist() == [[4, c] for c in range(9)]
    assert result.length == 8.0 and result.corners == 0
    diagonal = APF().plan(cells, (0, 0), (8, 8), RNG)
    assert diagonal.ok and diagonal.length == pytest.approx(8 * math.sqrt(2.0))


def test_wall_in_front_is_a_local_minimum():
    # A wall (with its margin) across the straight line: the descent stops in front of it.
    cells = np.zeros((11, 11), dtype=np.int8)
    cells[2:9, 6] = OCCUPIED
    cells[1:10, 5] = EXPANDED
    cells[1:10, 7] = EXPANDED
    cells[1, 6] = cells[9, 6] = EXPANDED
    start, goal = (5, 1), (5, 10)
    assert astar(cells == FREE, start, goal) is not None  # a path exists around the wall
    result = APF().plan(cells, start, goal, RNG)
    # Reachable but not found: BUDGET_EXCEEDED (base.py's contract), the reason says why.
    assert result.status is PlanStatus.BUDGET_EXCEEDED
    assert result.reason.startswith("local minimum")
    partial = result.info["partial"]
    assert tuple(partial[0]) == start and tuple(partial[-1]) == (5, 4)
    assert len(result.cells) == 0


def test_local_minimum_with_unreachable_goal_is_no_path():
    cells = np.zeros((11, 11), dtype=np.int8)
    cells[:, 6] = OCCUPIED  # a full wall: the goal is in another component
    cells[:, 5] = EXPANDED
    cells[:, 7] = EXPANDED
    result = APF().plan(cells, (5, 1), (5, 10), RNG)
    assert result.status is PlanStatus.NO_PATH
    assert result.reason.startswith("local minimum at (5, 4)")


def test_paths_are_valid_and_never_shorter_than_astar():
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(150):
        cells = np.where(rng.random((13, 13)) < 0.12, OCCUPIED, FREE).astype(np.int8)
        start, goal = (6, 6), (int(rng.integers(13)), int(rng.integers(13)))
        cells[start] = FREE
        cells[goal] = FREE
        if start == goal:
            continue
        result = APF().plan(cells, start, goal, rng)
        if not result.ok:
            assert result.status in (PlanStatus.NO_PATH, PlanStatus.BUDGET_EXCEEDED)
            continue
        checked += 1
        assert_valid_path(cells, result.cells, start, goal)
        optimum = astar(cells == FREE, start, goal)
        assert result.length >= path_length(optimum) - 1e-9
        assert result.length == pytest.approx(path_length(result.cells))
    assert checked > 50


def test_start_in_margin_is_allowed_and_blocked_endpoints_are_typed():
    cells = np.zeros((5, 5), dtype=np.int8)
    cells[2, 0] = EXPANDED
    cells[0, 4] = OCCUPIED
    assert APF().plan(cells, (2, 0), (2, 4), RNG).ok
    assert APF().plan(cells, (0, 4), (2, 2), RNG).status is PlanStatus.START_BLOCKED
    assert APF().plan(cells, (2, 2), (2, 0), RNG).status is PlanStatus.GOAL_BLOCKED
    assert APF().plan(cells, (2, 2), (9, 9), RNG).status is PlanStatus.GOAL_BLOCKED


def test_budget_exceeded():
    cells = np.zeros((9, 9), dtype=np.int8)
    result = APF(APFParams(max_steps=3)).plan(cells, (4, 0), (4, 8), RNG)
    assert result.status is PlanStatus.BUDGET_EXCEEDED
    assert len(result.info["partial"]) == 4


def test_deterministic_and_rng_free():
    cells = np.zeros((9, 9), dtype=np.int8)
    cells[3:6, 4] = OCCUPIED
    a = APF().plan(cells, (4, 0), (1, 8), np.random.default_rng(1))
    b = APF().plan(cells, (4, 0), (1, 8), np.random.default_rng(2))
    assert a.status == b.status and np.array_equal(a.cells, b.cells)


@pytest.mark.parametrize(
    "kwargs",
    [dict(k_att=0.0), dict(k_rep=-1.0), dict(influence_radius=0.0), dict(attractive="gaussian"),
     dict(max_steps=0), dict(k_att=float("nan"))],
)
def test_bad_params(kwargs):
    with pytest.raises(PlannerParamsError):
        APFParams(**kwargs)
