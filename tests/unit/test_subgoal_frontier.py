"""Reachability (8-connected, no corner cutting) and the frontier candidates."""
import numpy as np
import pytest

from antnav.services.common.grid import EXPANDED, FREE, OCCUPIED, UNKNOWN
from antnav.services.common.grid import GridError
from antnav.services.common.reach import reachable
from antnav.services.subgoal import frontier


def test_reachable_without_corner_cutting():
    passable = np.array(
        [
            [True, False, True],
            [False, True, True],
            [True, True, True],
        ]
    )
    reach = reachable(passable, (1, 1))
    # (0, 0) is passable and diagonal to the start, but both orthogonal neighbours are blocked.
    assert not reach[0, 0]
    # (0, 2) is also diagonal with (0, 1) blocked, so it is reached straight up from (1, 2).
    assert reach[0, 2]
    assert reach[2, 0] and reach[2, 2]
    assert not reach[0, 1] and not reach[1, 0]


def test_start_counts_even_if_not_passable():
    passable = np.ones((3, 3), dtype=bool)
    passable[1, 1] = False  # e.g. the robot stands in the EXPANDED margin
    reach = reachable(passable, (1, 1))
    assert reach.all()
    assert not passable[1, 1]  # the caller's mask is not modified


def test_disconnected_region_is_not_reachable():
    passable = np.ones((5, 5), dtype=bool)
    passable[:, 2] = False
    reach = reachable(passable, (2, 0))
    assert reach[:, :2].all() and not reach[:, 2:].any()


def test_reachable_input_errors():
    with pytest.raises(GridError):
        reachable(np.ones((3, 3), dtype=np.int8), (1, 1))
    with pytest.raises(GridError):
        reachable(np.ones((3, 3), dtype=bool), (3, 1))
    with pytest.raises(GridError):
        reachable(np.ones(3, dtype=bool), (1,))


def test_frontier_rule():
    F, O, E, U = FREE, OCCUPIED, EXPANDED, UNKNOWN
    cells = np.array(
        [
            [F, F, F, F, F, F, F],
            [F, F, F, F, F, F, F],
            [F, F, F, F, F, E, U],
            [F, F, F, F, F, F, F],
            [O, O, O, O, O, F, F],
            [F, F, F, F, O, F, F],
            [F, U, F, F, O, F, F],
        ],
        dtype=np.int8,
    )
    robot = (2, 2)
    reach = reachable(cells == FREE, robot)
    cand = frontier(cells, reach, robot)
    expected = np.zeros_like(cand)
    # Reachable border cells: the top row and rows 0..3 of columns 0 and 6.
    expected[0, :] = True
    expected[0:4, 0] = True
    expected[0:4, 6] = True
    expected[2, 6] = False  # UNKNOWN itself
    expected[4:7, 6] = True  # reached around the wall's end at (4, 5)
    expected[6, 5] = True
    # Interior cells next to the UNKNOWN cell at (2, 6).
    expected[1, 5] = True
    expected[3, 5] = True
    # The EXPANDED (2, 5) is not a candidate; (5, 0..3) and (6, 0..3) are behind the wall.
    np.testing.assert_array_equal(cand, expected)
    assert not cand[robot]


def test_robot_cell_is_never_a_candidate():
    cells = np.full((3, 3), FREE, dtype=np.int8)
    reach = reachable(cells == FREE, (1, 1))
    cand = frontier(cells, reach, (1, 1))
    assert not cand[1, 1] and np.count_nonzero(cand) == 8
