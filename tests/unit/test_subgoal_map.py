"""The sub-goal with ``distance: map``: ds from the local path and the memory's field, the angle
terms only among the least-ds candidates, candidates with no way on dropped, unreachable goals."""
from __future__ import annotations

import math

import numpy as np
import pytest

from antnav.services.common.field import field_on_map, octile
from antnav.services.common.grid import FREE, OCCUPIED, LocalGrid
from antnav.services.subgoal import GoalUnreachable, SubgoalError, SubgoalParams, select_subgoal

MAP = SubgoalParams()
EU = SubgoalParams(distance="euclidean")


def open_grid(n: int = 9, res: float = 1.0) -> LocalGrid:
    """An n x n free grid with the robot in the centre at the world origin."""
    half = n // 2
    return LocalGrid(cells=np.full((n, n), FREE, dtype=np.int8), resolution=res, origin_x=-half * res,
                     origin_y=-half * res, robot_row=half, robot_col=half)


def wall_map(goal, gap_north: bool = True):
    """A 60 x 60 m map (1 m cells, cell (r, c) at (c - 30, r - 30)) with a wall across x = 8
    that leaves a gap in the north (or nowhere)."""
    blocked = np.zeros((60, 60), dtype=bool)
    blocked[:, 38] = True
    if gap_north:
        blocked[36:, 38] = False  # open above y = 6
    return field_on_map(blocked, -30.0, -30.0, 1.0, goal, keep=(26, 35, 26, 35))


def test_without_a_map_ds_is_the_local_path_plus_the_free_space_distance():
    grid = open_grid()
    res = select_subgoal(grid, (0.0, 0.0, 0.0), (20.0, 3.0), MAP)
    xs, ys = grid.cell_center(res.rows, res.cols)
    local = octile(res.rows - 4, res.cols - 4)
    np.testing.assert_allclose(res.ds, local + octile(3.0 - ys, 20.0 - xs))
    # every sub-goal candidate the choice considers is on a shortest way: ds = octile(3, 20)
    assert res.ds[res.index] == pytest.approx(20 + 3 * (math.sqrt(2) - 1))


def test_the_map_sends_the_robot_round_a_wall_it_saw_before():
    goal = (20.0, 0.0)
    grid = open_grid()
    field = wall_map(goal)
    by_map = select_subgoal(grid, (0.0, 0.0, 0.0), goal, MAP, field)
    paper = select_subgoal(grid, (0.0, 0.0, 0.0), goal, EU)
    assert (paper.row, paper.col) == (4, 8)  # the straight line, into the wall's pocket
    least = field.value([0.0], [0.0])[0]
    assert np.min(by_map.ds) == pytest.approx(least) and by_map.ds[by_map.index] == pytest.approx(least)
    on_the_line = np.flatnonzero((by_map.rows == 4) & (by_map.cols == 8))[0]
    assert by_map.ds[on_the_line] > least + 1.0  # the map knows that way is longer
    # every shortest way starts east or north-east (towards the gap above the wall); straight first
    assert (by_map.row, by_map.col) == (4, 5)
    frontier = select_subgoal(grid, (0.0, 0.0, 0.0), goal, SubgoalParams(map_candidates="frontier"), field)
    assert frontier.row > 4 and frontier.ds[frontier.index] == pytest.approx(least)  # north of the line


def test_candidates_with_no_way_on_are_dropped_and_a_walled_off_goal_is_reported():
    goal = (20.0, 0.0)
    with pytest.raises(GoalUnreachable, match="walled off"):
        select_subgoal(open_grid(), (0.0, 0.0, 0.0), goal, MAP, wall_map(goal, gap_north=False))
    blocked = np.zeros((60, 60), dtype=bool)
    blocked[30, 50] = True  # the goal's own cell
    field = field_on_map(blocked, -30.0, -30.0, 1.0, goal, keep=(26, 35, 26, 35))
    with pytest.raises(GoalUnreachable, match="margin") as err:
        select_subgoal(open_grid(), (0.0, 0.0, 0.0), goal, MAP, field)
    assert err.value.reason.startswith("the goal (20.00, 0.00)")


def test_only_the_least_ds_candidates_compete_on_the_angles():
    # A heavy theta1 weight: with slack 0 the robot still takes a shortest way (east or north, to
    # the gap above the wall) although it faces south; with a slack of many cells the heading wins.
    goal = (20.0, 0.0)
    field = wall_map(goal)
    south = -math.pi / 2
    heavy = dict(alpha=0.1, beta=20.0, omega=0.0)
    tight = select_subgoal(open_grid(), (0.0, 0.0, south), goal, SubgoalParams(**heavy), field)
    loose = select_subgoal(open_grid(), (0.0, 0.0, south), goal, SubgoalParams(map_slack_cells=50, **heavy), field)
    assert tight.row >= 4 and tight.ds[tight.index] == pytest.approx(np.min(tight.ds))
    assert loose.row < 4 and loose.ds[loose.index] > np.min(loose.ds) + 1.0  # south: off every shortest way


def test_theta2_is_the_turn_onto_the_fields_way_down():
    goal = (20.0, 0.0)
    field = wall_map(goal)
    res = select_subgoal(open_grid(), (0.0, 0.0, 0.0), goal, MAP, field)
    xs, ys = open_grid().cell_center(res.rows, res.cols)
    np.testing.assert_allclose(res.theta2, field.descent_turn(xs, ys, np.arctan2(ys, xs)))
    paper = select_subgoal(open_grid(), (0.0, 0.0, 0.0), goal, SubgoalParams(theta2_mode="cell_to_goal"), field)
    assert not np.allclose(paper.theta2, res.theta2)


def test_a_goal_in_the_square_is_still_the_subgoal():
    grid = open_grid()
    grid.cells[3, 6] = OCCUPIED
    res = select_subgoal(grid, (0.0, 0.0, 0.0), (2.0, 2.0), MAP, wall_map((2.0, 2.0)))
    assert res.is_goal and (res.row, res.col) == (6, 6)


@pytest.mark.parametrize("kwargs", [
    {"distance": "manhattan"}, {"theta2_mode": "field", "distance": "euclidean"}, {"map_slack_cells": -1.0},
    {"map_slack_cells": math.inf},
])
def test_params_are_validated(kwargs):
    with pytest.raises(SubgoalError):
        SubgoalParams(**kwargs)


def test_theta2_default_follows_the_distance():
    assert SubgoalParams().theta2 == "field" and SubgoalParams(distance="euclidean").theta2 == "cell_to_goal"
    assert SubgoalParams(theta2_mode="literal").theta2 == "literal"
