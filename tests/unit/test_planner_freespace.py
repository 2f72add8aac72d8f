"""The freespace reference: shortest paths with unknown cells assumed free, walked down the field."""
from __future__ import annotations

import numpy as np

from antnav.services.common.grid import EXPANDED, FREE, OCCUPIED, UNKNOWN, path_length
from antnav.services.planner.astar import astar
from antnav.services.planner.base import PlanStatus
from antnav.services.planner.freespace import FreespacePlanner
from antnav.services.planner.registry import make_planner

RNG = np.random.default_rng(0)


def test_it_is_registered_with_the_map_scope():
    planner = make_planner("freespace")
    assert isinstance(planner, FreespacePlanner) and planner.scope == "map"


def test_unknown_cells_are_assumed_free():
    cells = np.full((5, 9), UNKNOWN, dtype=np.int8)
    cells[2, 0] = FREE
    r = FreespacePlanner().plan(cells, (2, 0), (2, 8), RNG)
    assert r.ok and r.cells.tolist() == [[2, c] for c in range(9)]


def test_paths_are_shortest_on_random_maps():
    rng = np.random.default_rng(11)
    for _ in range(80):
        cells = rng.choice([FREE, UNKNOWN, OCCUPIED, EXPANDED], size=(15, 15), p=[0.4, 0.35, 0.15, 0.1]).astype(np.int8)
        cells[0, 0] = FREE
        cells[14, 14] = UNKNOWN
        r = FreespacePlanner().plan(cells, (0, 0), (14, 14), rng)
        passable = (cells == FREE) | (cells == UNKNOWN)
        best = astar(passable, (0, 0), (14, 14))
        if best is None:
            assert r.status is PlanStatus.NO_PATH and r.reason
            continue
        assert r.ok and abs(r.length - path_length(best)) < 1e-9
        steps = np.diff(r.cells, axis=0)
        assert np.all(np.abs(steps).max(axis=1) == 1)
        assert passable[r.cells[1:, 0], r.cells[1:, 1]].all()
        for (r0, c0), (dr, dc) in zip(r.cells[:-1], steps):
            if dr and dc:
                assert passable[r0 + dr, c0] and passable[r0, c0 + dc]


def test_ties_go_to_the_first_move_east_then_counter_clockwise():
    cells = np.zeros((5, 5), dtype=np.int8)
    r = FreespacePlanner().plan(cells, (0, 0), (2, 4), RNG)
    # two diagonals and two straight moves in any order are shortest: east comes first
    assert r.cells.tolist() == [[0, 0], [0, 1], [0, 2], [1, 3], [2, 4]]


def test_a_replan_on_an_unchanged_map_continues_the_same_path():
    rng = np.random.default_rng(5)
    cells = rng.choice([FREE, UNKNOWN, OCCUPIED], size=(20, 20), p=[0.5, 0.35, 0.15]).astype(np.int8)
    cells[0, 0], cells[19, 19] = FREE, FREE
    first = FreespacePlanner().plan(cells, (0, 0), (19, 19), rng)
    if first.ok:
        again = FreespacePlanner().plan(cells, tuple(first.cells[1]), (19, 19), rng)
        assert again.cells.tolist() == first.cells[1:].tolist()


def test_start_in_the_margin_may_be_left_and_blocked_goals_are_refused():
    cells = np.zeros((5, 5), dtype=np.int8)
    cells[2, 2] = EXPANDED
    assert FreespacePlanner().plan(cells, (2, 2), (4, 4), RNG).ok
    cells[4, 4] = EXPANDED
    assert FreespacePlanner().plan(cells, (2, 2), (4, 4), RNG).status is PlanStatus.GOAL_BLOCKED
    assert FreespacePlanner().plan(cells, (2, 2), (9, 9), RNG).status is PlanStatus.GOAL_BLOCKED
