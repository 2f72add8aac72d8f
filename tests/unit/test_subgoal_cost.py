"""The cost terms of Eq. 2, the normalisation of Eq. 3, the choice of Eq. 4, and its edge cases."""
import math

import numpy as np
import pytest

from antnav.services.common.grid import EXPANDED, FREE, OCCUPIED, UNKNOWN, LocalGrid
from antnav.services.perception import PerceptionParams, build_grid
from antnav.services.common.reach import reachable
from antnav.services.subgoal import NoSubgoal, SubgoalError, SubgoalParams, select_subgoal
from antnav.services.subgoal.cost import normalise, wrap

# The paper's cost (Euclidean ds); distance: map is tested in test_subgoal_map.py.
EU = SubgoalParams(distance="euclidean")

PI = math.pi
F, O, E, U = FREE, OCCUPIED, EXPANDED, UNKNOWN


def grid_of(rows, resolution=1.0):
    """A LocalGrid with the robot in the centre cell at world (0, 0)."""
    cells = np.array(rows, dtype=np.int8)
    n = cells.shape[0]
    half = n // 2
    return LocalGrid(cells=cells, resolution=resolution, origin_x=-half * resolution,
                     origin_y=-half * resolution, robot_row=half, robot_col=half)


# Three candidates around the robot at (0, 0): (0, 1) at (0, -1), (1, 2) at (1, 0), (2, 2) at (1, 1).
TINY = grid_of([[O, F, O], [O, F, F], [O, O, F]])
GOAL = (3.0, 0.0)
DS = [math.sqrt(10.0), 2.0, math.sqrt(5.0)]


def test_candidates_and_distance_term():
    res = select_subgoal(TINY, (0.0, 0.0, 0.0), GOAL, EU)
    assert list(zip(res.rows.tolist(), res.cols.tolist())) == [(0, 1), (1, 2), (2, 2)]
    np.testing.assert_allclose(res.ds, DS)


@pytest.mark.parametrize(
    "yaw, expected",
    [
        (0.0, [PI / 2, 0.0, PI / 4]),
        (PI / 2, [PI, PI / 2, PI / 4]),  # facing +y: the cell at (0, -1) is straight behind
        (-3.0, [3.0 - PI / 2, 3.0, 3.0 + PI / 4 - 2 * PI]),  # 3 + pi/4 wraps to -2.498
    ],
)
def test_theta1_is_the_turn_from_the_heading(yaw, expected):
    res = select_subgoal(TINY, (0.0, 0.0, yaw), GOAL, EU)
    np.testing.assert_allclose(res.theta1, np.abs(expected), atol=1e-12)


@pytest.mark.parametrize(
    "mode, expected",
    [
        # Turn at the cell from the robot->cell bearing to the cell->goal bearing.
        ("cell_to_goal", [math.atan(1 / 3) + PI / 2, 0.0, math.atan(1 / 2) + PI / 4]),
        # Cell->goal bearing against the robot->goal bearing (0 here).
        ("goal_bearing", [math.atan(1 / 3), 0.0, math.atan(1 / 2)]),
        # Eq. 2 literally: the robot->cell bearing against the robot->goal bearing.
        ("literal", [PI / 2, 0.0, PI / 4]),
    ],
)
def test_theta2_modes(mode, expected):
    # yaw = pi / 2 so that theta1 differs from the literal theta2.
    res = select_subgoal(TINY, (0.0, 0.0, PI / 2), GOAL, SubgoalParams(distance="euclidean", theta2_mode=mode))
    np.testing.assert_allclose(res.theta2, expected, atol=1e-12)


def test_normalised_cost_by_hand():
    res = select_subgoal(TINY, (0.0, 0.0, PI / 2), GOAL, EU)
    nor_t1 = np.array([4, 2, 1]) / 7.0  # theta1 = pi, pi/2, pi/4
    nor_ds = np.array(DS) / sum(DS)
    # theta2 sums to pi because atan(1/3) + atan(1/2) = pi/4.
    nor_t2 = np.array([math.atan(1 / 3) + PI / 2, 0.0, math.atan(1 / 2) + PI / 4]) / PI
    np.testing.assert_allclose(res.nor_theta1, nor_t1)
    np.testing.assert_allclose(res.nor_ds, nor_ds)
    np.testing.assert_allclose(res.nor_theta2, nor_t2)
    # F = 1.8 nor(theta1) + 4 nor(ds) + 1 nor(theta2): 3.3407, 1.5956, 1.8637.
    np.testing.assert_allclose(res.cost, [3.34071, 1.59561, 1.86369], atol=1e-4)
    assert (res.row, res.col, res.index, res.is_goal) == (1, 2, 1, False)
    assert (res.x, res.y) == (1.0, 0.0)


def test_weights_change_the_winner():
    # beta weighs theta1: with a heavy beta the cell at 45 deg from the heading wins.
    res = select_subgoal(TINY, (0.0, 0.0, PI / 2), GOAL,
                         SubgoalParams(distance="euclidean", alpha=1.0, beta=10.0, omega=0.0))
    # F(1,2) = 10 * 2/7 + 0.2703 = 3.127; F(2,2) = 10 * 1/7 + 0.3022 = 1.731.
    assert (res.row, res.col) == (2, 2)


def test_normalise_zero_sum_is_zero():
    np.testing.assert_array_equal(normalise(np.zeros(3)), np.zeros(3))
    np.testing.assert_allclose(normalise(np.array([1.0, 3.0])), [0.25, 0.75])


def test_zero_sum_terms_in_the_cost():
    # One candidate straight ahead on the way to the goal: theta1 = theta2 = 0 for all.
    grid = grid_of([[O, O, O], [O, F, F], [O, O, O]])
    res = select_subgoal(grid, (0.0, 0.0, 0.0), GOAL, EU)
    assert res.nor_theta1.tolist() == [0.0] and res.nor_theta2.tolist() == [0.0]
    assert res.nor_ds.tolist() == [1.0]
    assert res.cost.tolist() == [4.0]  # alpha * 1


def test_goal_inside_the_square_is_the_subgoal():
    grid = grid_of([[F] * 5] * 5)
    res = select_subgoal(grid, (0.0, 0.0, 0.0), (1.2, 0.9), EU)
    assert res.is_goal and (res.row, res.col) == (3, 3) and (res.x, res.y) == (1.0, 1.0)
    assert res.index == -1  # an interior cell, not a frontier candidate
    on_border = select_subgoal(grid, (0.0, 0.0, 0.0), (2.0, -2.0), EU)
    assert on_border.is_goal and (on_border.row, on_border.col) == (0, 4)
    assert (on_border.rows[on_border.index], on_border.cols[on_border.index]) == (0, 4)


@pytest.mark.parametrize("code", [OCCUPIED, EXPANDED, UNKNOWN])
def test_goal_in_a_non_free_cell_is_not_the_subgoal(code):
    rows = [[F] * 5 for _ in range(5)]
    rows[3][3] = code
    res = select_subgoal(grid_of(rows), (0.0, 0.0, 0.0), (1.0, 1.0), EU)
    assert not res.is_goal
    assert (res.row, res.col) != (3, 3)


def test_goal_in_an_unreachable_free_cell_is_not_the_subgoal():
    rows = [[F] * 5 for _ in range(5)]
    for r, c in [(3, 3), (3, 4), (4, 3)]:
        rows[r][c] = O
    res = select_subgoal(grid_of(rows), (0.0, 0.0, 0.0), (2.0, 2.0))  # cell (4, 4), walled off
    assert not res.is_goal
    assert (res.row, res.col) != (4, 4)


def test_boxed_in_robot_raises_no_subgoal():
    with pytest.raises(NoSubgoal, match="boxed in") as info:
        select_subgoal(grid_of([[O, O, O], [O, F, O], [O, O, O]]), (0.0, 0.0, 0.0), GOAL, EU)
    assert "boxed in" in info.value.reason
    with pytest.raises(NoSubgoal):  # the margin is not a way out either
        select_subgoal(grid_of([[E, E, E], [E, F, E], [E, E, E]]), (0.0, 0.0, 0.0), GOAL, EU)
    with pytest.raises(NoSubgoal, match="not traversable"):
        select_subgoal(grid_of([[F, F, F], [F, O, F], [F, F, F]]), (0.0, 0.0, 0.0), GOAL, EU)


def test_robot_in_the_margin_still_gets_a_subgoal():
    res = select_subgoal(grid_of([[O, O, O], [O, E, F], [O, O, O]]), (0.0, 0.0, 0.0), GOAL, EU)
    assert (res.row, res.col) == (1, 2)


def test_ties_break_by_distance_then_row():
    rows = [[F] * 5 for _ in range(5)]
    rows[2][4] = O
    grid = grid_of(rows)
    only_theta1 = SubgoalParams(distance="euclidean", alpha=0.0, beta=1.0, omega=0.0)
    # (1, 4) and (3, 4) are mirror images: same theta1 and the same distance to (10, 0).
    tie = select_subgoal(grid, (0.0, 0.0, 0.0), (10.0, 0.0), only_theta1)
    assert (tie.row, tie.col) == (1, 4)
    # Moving the goal up makes (3, 4) the closer one.
    closer = select_subgoal(grid, (0.0, 0.0, 0.0), (10.0, 0.5), only_theta1)
    assert (closer.row, closer.col) == (3, 4)


def test_same_input_same_result():
    rng = np.random.default_rng(7)
    cells = rng.choice([F, F, F, O, U], size=(17, 17)).astype(np.int8)
    cells[8, 8] = F
    grid = LocalGrid(cells=cells, resolution=0.1, origin_x=0.0, origin_y=0.0, robot_row=8, robot_col=8)
    a = select_subgoal(grid, (0.8, 0.8, 0.3), (5.0, -2.0), EU)
    b = select_subgoal(grid, (0.8, 0.8, 0.3), (5.0, -2.0), EU)
    assert (a.row, a.col) == (b.row, b.col)
    np.testing.assert_array_equal(a.cost, b.cost)


def test_wrap():
    np.testing.assert_allclose(wrap([PI, -PI, 3 * PI / 2, -3 * PI / 2, 0.1]), [PI, PI, -PI / 2, PI / 2, 0.1])


@pytest.mark.parametrize(
    "kwargs",
    [dict(alpha=-1.0), dict(beta=float("nan")), dict(omega="1"), dict(theta2_mode="text")],
)
def test_params_are_validated(kwargs):
    with pytest.raises(SubgoalError):
        SubgoalParams(**kwargs)


@pytest.mark.parametrize(
    "grid, pose, goal",
    [
        ("grid", (0.0, 0.0, 0.0), GOAL),
        (TINY, (0.0, float("nan"), 0.0), GOAL),
        (TINY, (0.0, 0.0), GOAL),
        (TINY, (0.0, 0.0, 0.0), (1.0,)),
        (TINY, (0.0, 0.0, 0.0), (float("inf"), 0.0)),
    ],
)
def test_malformed_input(grid, pose, goal):
    with pytest.raises(SubgoalError):
        select_subgoal(grid, pose, goal, EU)


def test_subgoal_of_real_scans_is_a_reachable_free_frontier_cell():
    rng = np.random.default_rng(11)
    a0, da = -PI, 2 * PI / 720
    params = PerceptionParams(resolution=0.1, robot_radius=0.1, safety_distance=0.05)
    for _ in range(20):
        # A few obstacle arcs of 10 to 30 degrees at 0.5 to 1.2 m, nothing elsewhere.
        ranges = np.full(720, np.inf, np.float32)
        for _ in range(3):
            start, width = int(rng.integers(720)), int(rng.integers(20, 60))
            ranges[np.arange(start, start + width) % 720] = rng.uniform(0.5, 1.2)
        pose = (float(rng.uniform(-5, 5)), float(rng.uniform(-5, 5)), float(rng.uniform(-PI, PI)))
        goal = (pose[0] + 6.0, pose[1] - 3.0)
        grid = build_grid(ranges, a0, da, 0.05, 1.25, pose, params).grid
        res = select_subgoal(grid, pose, goal, EU)
        reach = reachable(grid.cells == FREE, (grid.robot_row, grid.robot_col))
        assert grid.cells[res.row, res.col] == FREE and reach[res.row, res.col]
        assert not res.is_goal and res.cost[res.index] == res.cost.min()


def test_goal_far_outside_the_square_points_the_way():
    grid = grid_of([[F] * 5] * 5)
    res = select_subgoal(grid, (0.0, 0.0, 0.0), (1e300, 0.0), EU)
    assert not res.is_goal and (res.row, res.col) == (2, 4)  # straight ahead, towards +x
