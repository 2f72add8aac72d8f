"""The full-map yardstick: expansion as perception does it, A* on the expanded map."""
from __future__ import annotations

import math

import numpy as np
import pytest

from antnav.services.common.grid import path_length
from antnav.gridworld.episode import PAPER40_GOAL, PAPER40_MAP, PAPER40_START, load_occupancy
from antnav.gridworld.fullmap import FullMapError, expand_obstacles, full_map_optimum

SQRT2 = math.sqrt(2.0)


def test_chebyshev_one_is_the_eight_neighbours_and_euclidean_one_the_four():
    occ = np.zeros((7, 7), dtype=bool)
    occ[3, 3] = True
    cheb = expand_obstacles(occ, 1, "chebyshev", border_is_obstacle=False)
    assert cheb.sum() == 9 and cheb[2:5, 2:5].all()
    eucl = expand_obstacles(occ, 1, "euclidean", border_is_obstacle=False)
    assert eucl.sum() == 5 and not eucl[2, 2] and eucl[2, 3] and eucl[3, 4]


def test_border_counts_as_wall():
    occ = np.zeros((5, 6), dtype=bool)
    blocked = expand_obstacles(occ, 1, "chebyshev")
    assert blocked[0].all() and blocked[-1].all() and blocked[:, 0].all() and blocked[:, -1].all()
    assert not blocked[1:-1, 1:-1].any()
    assert not expand_obstacles(occ, 1, "chebyshev", border_is_obstacle=False).any()


def test_open_map_optimum_by_hand():
    # 7x7, no obstacle: the border ring is the margin; (1,1) -> (5,4) is 3 diagonals + 1 straight.
    occ = np.zeros((7, 7), dtype=bool)
    length, cells = full_map_optimum(occ, (1, 1), (5, 4))
    assert length == pytest.approx(3 * SQRT2 + 1)
    assert tuple(cells[0]) == (1, 1) and tuple(cells[-1]) == (5, 4)


def test_wall_detour_by_hand():
    # 9x9, a wall in col 4, rows 0..5. Its margin blocks cols 3..5 up to row 6 and the border's
    # margin blocks row 8, so (1,1) -> (1,7) must cross in row 7: one diagonal (1,1)->(2,2),
    # 5 up to (7,2), 4 across to (7,6), 5 down to (2,6), one diagonal to (1,7). Cutting into
    # row 7 diagonally from (6,2) is not allowed, (6,3) being blocked. Length 14 + 2 sqrt 2.
    occ = np.zeros((9, 9), dtype=bool)
    occ[0:6, 4] = True
    length, cells = full_map_optimum(occ, (1, 1), (1, 7))
    assert length == pytest.approx(14 + 2 * SQRT2)
    blocked = expand_obstacles(occ)
    assert not any(blocked[r, c] for r, c in cells[1:])
    assert length == pytest.approx(_dijkstra(~blocked, (1, 1), (1, 7)))


def _dijkstra(passable, start, goal):
    import heapq

    dist = {start: 0.0}
    heap = [(0.0, start)]
    while heap:
        d, (r, c) = heapq.heappop(heap)
        if (r, c) == goal:
            return d
        if d > dist[(r, c)]:
            continue
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                if dr == dc == 0:
                    continue
                nr, nc = r + dr, c + dc
                if not (0 <= nr < passable.shape[0] and 0 <= nc < passable.shape[1]) or not passable[nr, nc]:
                    continue
                if dr and dc and not (passable[r + dr, c] and passable[r, c + dc]):
                    continue
                nd = d + (SQRT2 if dr and dc else 1.0)
                if nd < dist.get((nr, nc), math.inf):
                    dist[(nr, nc)] = nd
                    heapq.heappush(heap, (nd, (nr, nc)))
    return math.inf


def test_paper_map_optimum_matches_dijkstra_and_bounds():
    occ = load_occupancy(PAPER40_MAP)
    length, cells = full_map_optimum(occ, PAPER40_START, PAPER40_GOAL)
    blocked = expand_obstacles(occ)
    assert length == pytest.approx(_dijkstra(~blocked, PAPER40_START, PAPER40_GOAL))
    assert length == pytest.approx(path_length(cells))
    dr, dc = abs(PAPER40_GOAL[0] - PAPER40_START[0]), abs(PAPER40_GOAL[1] - PAPER40_START[1])
    assert length > SQRT2 * min(dr, dc) + abs(dr - dc)  # the straight line is blocked


def test_start_in_margin_allowed_goal_in_margin_or_unreachable_is_inf():
    occ = np.zeros((7, 7), dtype=bool)
    occ[3, 3] = True
    length, _ = full_map_optimum(occ, (2, 2), (5, 5))  # start in the margin of (3, 3)
    assert math.isfinite(length)
    length, cells = full_map_optimum(occ, (5, 5), (2, 2))  # goal in the margin
    assert length == math.inf and cells.shape == (0, 2)
    wall = np.zeros((7, 7), dtype=bool)
    wall[:, 3] = True
    length, cells = full_map_optimum(wall, (3, 1), (3, 5))
    assert length == math.inf and len(cells) == 0


@pytest.mark.parametrize(
    "occ,start,goal,kwargs",
    [
        (np.zeros((5, 5), dtype=bool), (0, 9), (2, 2), {}),
        (np.zeros((5, 5), dtype=int), (1, 1), (2, 2), {}),
        (np.eye(5, dtype=bool), (1, 1), (2, 3), {}),
        (np.zeros((5, 5), dtype=bool), (1, 1), (2, 2), {"expansion_cells": -1}),
        (np.zeros((5, 5), dtype=bool), (1, 1), (2, 2), {"metric": "manhattan"}),
    ],
)
def test_bad_inputs(occ, start, goal, kwargs):
    with pytest.raises(FullMapError):
        full_map_optimum(occ, start, goal, **kwargs)
