"""The ACO kernel's pieces against hand-computed values, parameters, and each typed failure."""
from __future__ import annotations

import math

import numpy as np
import pytest

from antnav.services.common.grid import EXPANDED, FREE, OCCUPIED, UNKNOWN
from antnav.services.planner.aco import (
    ACOParams,
    ConventionalACO,
    ImprovedACO,
    _prepare,
    corner_table,
    deposit_amounts,
    elitist_ant,
    evaporate_and_deposit,
    path_score,
    transition_weights,
)
from antnav.services.planner.base import PlannerParamsError, PlanStatus

S2 = math.sqrt(2.0)
PLANNERS = [ImprovedACO, ConventionalACO]


def test_goal_distance_eta_on_a_3x3_grid():
    # From the centre (1, 1) toward the goal (2, 2): eta = 1 / (d_ij + octile(j, goal)).
    passable = np.ones((3, 3), dtype=np.bool_)
    nbr, eta_pow = _prepare(passable, 1, 1, 2, 2, 1, 1.0)
    expected = [1 / 2, 1 / S2, 1 / 2, 1 / (2 + S2), 1 / (2 + S2), 1 / (3 * S2), 1 / (2 + S2), 1 / (2 + S2)]
    np.testing.assert_allclose(eta_pow[4], expected)
    np.testing.assert_array_equal(nbr[4], [5, 8, 7, 6, 3, 0, 1, 2])
    # The literal Eq. 6: 1 / d_ij only.
    _, eta_step = _prepare(passable, 1, 1, 2, 2, 0, 1.0)
    np.testing.assert_allclose(eta_step[4], [1, 1 / S2] * 4)


def test_geodesic_eta_goes_round_obstacles():
    # 3x3 with the centre blocked, goal (0, 0). Obstacle-aware distances:
    # (0,1)=1, (1,0)=1, (0,2)=2, (2,0)=2, (1,2)=3 and (2,1)=3 (their diagonals to the
    # goal's neighbours would cut the blocked centre), (2,2)=4.
    passable = np.ones((3, 3), dtype=np.bool_)
    passable[1, 1] = False
    nbr, eta_pow = _prepare(passable, 2, 2, 0, 0, 2, 1.0)
    # From (2, 2): south to (1, 2) and west to (2, 1), eta = 1 / (1 + 3); no diagonal.
    assert eta_pow[8, 6] == pytest.approx(0.25) and eta_pow[8, 4] == pytest.approx(0.25)
    assert nbr[8, 5] == -1 and eta_pow[8, 5] == 0.0
    assert eta_pow[5, 6] == pytest.approx(1 / 3)  # (1, 2) south to (0, 2): 1 / (1 + 2)
    # The octile form ignores the blocked centre: h(1, 2) = 1 + sqrt 2 instead of 3.
    _, octile = _prepare(passable, 2, 2, 0, 0, 1, 1.0)
    assert octile[8, 6] == pytest.approx(1 / (2 + S2))


def test_transition_probability_uniform_pheromone():
    # tau = 1, gamma = 2, first move (v = 1): p_d = eta_d^2 / sum.
    passable = np.ones((3, 3), dtype=np.bool_)
    _, eta_pow = _prepare(passable, 1, 1, 2, 2, 1, 2.0)
    out = np.zeros(8)
    total = transition_weights(np.ones(8), eta_pow[4], corner_table("turn_penalty")[8],
                               np.ones(8, dtype=np.bool_), 1.0, out)
    expected_total = 1 / 4 + 1 / 2 + 1 / 4 + 4 / (2 + S2) ** 2 + 1 / 18
    assert total == pytest.approx(expected_total)
    assert out[1] / total == pytest.approx(0.5 / expected_total)  # the diagonal onto the goal
    assert out[5] / total == pytest.approx((1 / 18) / expected_total)


def test_transition_probability_with_pheromone_corner_and_tabu():
    # phi = 2; previous move east, so v = 1/(1+t): [1, 1/2, 1/3, 1/4, 1/5, 1/4, 1/3, 1/2];
    # moves 2..7 are not allowed (visited or blocked).
    tau = np.array([2.0, 1.0, 3.0, 1, 1, 1, 1, 1])
    eta_pow = np.array([0.5, 0.25, 1, 1, 1, 1, 1, 1])
    allowed = np.array([True, True, False, False, False, False, False, False])
    v = corner_table("turn_penalty", 1.0)[0]
    np.testing.assert_allclose(v, [1, 1 / 2, 1 / 3, 1 / 4, 1 / 5, 1 / 4, 1 / 3, 1 / 2])
    out = np.zeros(8)
    total = transition_weights(tau, eta_pow, v, allowed, 2.0, out)
    # east: 2^2 * 0.5 * 1 = 2; north-east: 1 * 0.25 * 1/2 = 0.125
    assert total == pytest.approx(2.125)
    assert out[0] / total == pytest.approx(2 / 2.125)
    assert out[1] / total == pytest.approx(0.125 / 2.125)
    assert np.all(out[2:] == 0)


def test_corner_tables():
    assert np.all(corner_table(None) == 1.0)
    v = corner_table("turn_penalty", 2.0)
    assert v[8].tolist() == [1.0] * 8  # no previous move, no corner
    assert v[3, 3] == 1.0 and v[3, 4] == pytest.approx(1 / 3) and v[3, 7] == pytest.approx(1 / 9)
    lit = corner_table("paper_atan2")
    # 1/|atan2(dy, dx)|, 1 for theta = 0; the same row whatever the previous move.
    expected = [1, 4 / math.pi, 2 / math.pi, 4 / (3 * math.pi), 1 / math.pi,
                4 / (3 * math.pi), 2 / math.pi, 4 / math.pi]
    for prev in range(9):
        np.testing.assert_allclose(lit[prev], expected)


def test_ant_score():
    # E, E, NE, N: L = 3 + sqrt 2, T = 2 (E->NE, NE->N).
    dirs = np.array([0, 0, 1, 2, 5, 5])
    length, corners, score = path_score(dirs, 4, 0.7, 0.3)
    assert length == pytest.approx(3 + S2)
    assert corners == 2
    assert score == pytest.approx(0.7 * (3 + S2) + 0.3 * 2)
    assert path_score(dirs, 0, 0.7, 0.3)[2] == 0.0


def _toy_colony():
    # Three ants from cell 0 over one edge each: A east (score 2), B north (4), C NE (5).
    ant_cells = np.array([[0, 1], [0, 2], [0, 3]])
    ant_dirs = np.array([[0], [2], [1]])
    ant_moves = np.array([1, 1, 1])
    return ant_cells, ant_dirs, ant_moves


def test_ranked_update_excludes_the_worst_ant():
    scores = np.array([2.0, 4.0, 5.0])
    amounts = np.zeros(3)
    deposit_amounts(scores, np.array([True, True, True]), 1.0, True, amounts)
    np.testing.assert_allclose(amounts, [0.5, 0.25, 0.0])  # ranks 1, 2 deposit; rank m = 3 does not
    tau = np.ones((4, 8))
    evaporate_and_deposit(tau, 0.5, *_toy_colony(), amounts)
    assert tau[0, 0] == pytest.approx(0.5 + 0.5)
    assert tau[0, 2] == pytest.approx(0.5 + 0.25)
    assert tau[0, 1] == pytest.approx(0.5)  # the worst ant's edge only evaporates
    assert np.count_nonzero(tau == 0.5) == 4 * 8 - 2


def test_ranked_update_with_a_failed_ant():
    # The failed ant takes the last rank, so both successful ants deposit.
    amounts = np.zeros(3)
    deposit_amounts(np.array([2.0, np.inf, 4.0]), np.array([True, False, True]), 2.0, True, amounts)
    np.testing.assert_allclose(amounts, [1.0, 0.0, 0.5])


def test_conventional_update_every_successful_ant():
    amounts = np.zeros(3)
    deposit_amounts(np.array([2.0, 4.0, 5.0]), np.array([True, True, True]), 1.0, False, amounts)
    np.testing.assert_allclose(amounts, [0.5, 0.25, 0.2])
    tau = np.full((4, 8), 2.0)
    evaporate_and_deposit(tau, 0.25, *_toy_colony(), amounts)
    assert tau[0, 0] == pytest.approx(1.5 + 0.5)
    assert tau[0, 2] == pytest.approx(1.5 + 0.25)
    assert tau[0, 1] == pytest.approx(1.5 + 0.2)


def test_elitist_ant_choice():
    success = np.array([True, False, True, False])
    assert elitist_ant(success, 0.0) == 1  # first failed ant
    assert elitist_ant(success, 0.6) == 3  # int(0.6 * 2) = 1: second failed ant
    assert elitist_ant(success, 0.999) == 3
    everyone = np.array([True, True, True, True])
    assert elitist_ant(everyone, 0.5) == 2  # no failure: any ant, int(0.5 * 4)
    assert elitist_ant(everyone, 0.99) == 3


def test_elitist_reuse_keeps_the_best_path_alive():
    # With one iteration of a single ant the best is that ant's path; the elitist
    # ant then re-deposits it, so a colony that keeps the best path never scores
    # worse over iterations (history is the best-so-far and must be non-increasing).
    cells = np.zeros((9, 9), dtype=np.int8)
    cells[2:7, 4] = OCCUPIED
    r = ImprovedACO(ACOParams(ants=3, iterations=15)).plan(cells, (4, 1), (4, 7), np.random.default_rng(3))
    assert r.ok
    hist = r.info["best_score_history"]
    assert np.all(np.diff(hist) <= 0)
    assert r.info["score"] == hist[-1]


@pytest.mark.parametrize("cls", PLANNERS, ids=lambda c: c.__name__)
@pytest.mark.parametrize("code", [OCCUPIED, UNKNOWN])
def test_start_blocked(cls, code):
    cells = np.zeros((5, 5), dtype=np.int8)
    cells[2, 2] = code
    r = cls().plan(cells, (2, 2), (4, 4), np.random.default_rng(0))
    assert r.status is PlanStatus.START_BLOCKED and r.cells.shape == (0, 2) and r.reason
    r = cls().plan(cells, (7, 2), (4, 4), np.random.default_rng(0))
    assert r.status is PlanStatus.START_BLOCKED and "outside" in r.reason


@pytest.mark.parametrize("cls", PLANNERS, ids=lambda c: c.__name__)
def test_start_in_margin_is_allowed_goal_in_margin_is_not(cls):
    cells = np.zeros((5, 5), dtype=np.int8)
    cells[2, 2] = EXPANDED
    cells[0, 0] = EXPANDED
    ok = cls().plan(cells, (2, 2), (4, 4), np.random.default_rng(0))
    assert ok.ok and tuple(ok.cells[0]) == (2, 2) and tuple(ok.cells[-1]) == (4, 4)
    blocked = cls().plan(cells, (4, 4), (0, 0), np.random.default_rng(0))
    assert blocked.status is PlanStatus.GOAL_BLOCKED and "expanded" in blocked.reason


@pytest.mark.parametrize("cls", PLANNERS, ids=lambda c: c.__name__)
def test_no_path(cls):
    cells = np.zeros((7, 7), dtype=np.int8)
    cells[4:7, 4] = OCCUPIED
    cells[4, 4:7] = OCCUPIED
    # A diagonal gap would be a corner cut: (5, 5) is sealed off even with one gap corner.
    cells[4, 6] = FREE
    cells[5, 6] = OCCUPIED
    r = cls().plan(cells, (1, 1), (6, 6), np.random.default_rng(0))
    assert r.status is PlanStatus.NO_PATH and r.cells.shape == (0, 2)


@pytest.mark.parametrize("cls", PLANNERS, ids=lambda c: c.__name__)
def test_budget_exceeded(cls):
    cells = np.zeros((9, 9), dtype=np.int8)
    params = ACOParams(ants=4, iterations=3, max_steps=3)
    r = cls(params).plan(cells, (0, 0), (8, 8), np.random.default_rng(0))
    assert r.status is PlanStatus.BUDGET_EXCEEDED
    assert r.info["step_limits"] == 4 * 3 and r.info["dead_ends"] == 0
    assert "3-move limit" in r.reason
    # With enough steps the same call succeeds.
    assert cls(ACOParams(ants=4, iterations=3, max_steps=20)).plan(
        cells, (0, 0), (8, 8), np.random.default_rng(0)).ok


def test_start_equals_goal():
    cells = np.zeros((5, 5), dtype=np.int8)
    r = ImprovedACO().plan(cells, (1, 1), (1, 1), np.random.default_rng(0))
    assert r.ok and r.cells.tolist() == [[1, 1]] and r.length == 0.0


@pytest.mark.parametrize(
    "kwargs",
    [dict(ants=0), dict(iterations=-1), dict(ants=2.5), dict(rho=0.0), dict(rho=1.0),
     dict(q=0.0), dict(delta=0.0), dict(zeta=-0.1), dict(gamma=float("nan")),
     dict(heuristic="straight"), dict(corner_mode="cos"), dict(max_steps=-1), dict(tau0=0.0)],
)
def test_params_validation(kwargs):
    with pytest.raises(PlannerParamsError):
        ACOParams(**kwargs)


def test_literal_paper_options_still_plan():
    cells = np.zeros((9, 9), dtype=np.int8)
    cells[3:6, 4] = OCCUPIED
    params = ACOParams(heuristic="paper_step", corner_mode="paper_atan2")
    r = ImprovedACO(params).plan(cells, (4, 0), (4, 8), np.random.default_rng(1))
    # Without goal direction the ants wander: the budget is the only guarantee of an answer.
    assert r.status in (PlanStatus.OK, PlanStatus.BUDGET_EXCEEDED)
    if r.ok:
        assert tuple(r.cells[-1]) == (4, 8)
