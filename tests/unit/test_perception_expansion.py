"""Obstacle expansion: the paper's eight neighbours, the disc radius, and which states change."""
import math

import numpy as np
import pytest

from antnav.services.common.grid import EXPANDED, FREE, OCCUPIED, UNKNOWN
from antnav.services.perception import PerceptionError, PerceptionParams, build_grid
from antnav.services.perception.expansion import disc_offsets, expand_obstacles, radius_cells


def free_grid(n, obstacles=()):
    cells = np.full((n, n), FREE, dtype=np.int8)
    for r, c in obstacles:
        cells[r, c] = OCCUPIED
    return cells


def test_chebyshev_radius_one_is_the_papers_eight_neighbours():
    out = expand_obstacles(free_grid(5, [(2, 2)]), 1, "chebyshev")
    expected = free_grid(5, [(2, 2)])
    expected[1:4, 1:4] = EXPANDED
    expected[2, 2] = OCCUPIED
    np.testing.assert_array_equal(out, expected)


def test_euclidean_radius_one_is_the_four_edge_neighbours():
    out = expand_obstacles(free_grid(5, [(2, 2)]), 1)
    assert sorted(map(tuple, np.argwhere(out == EXPANDED))) == [(1, 2), (2, 1), (2, 3), (3, 2)]


def test_euclidean_disc_of_radius_two():
    out = expand_obstacles(free_grid(7, [(3, 3)]), 2, "euclidean")
    expanded = {tuple(rc) for rc in np.argwhere(out == EXPANDED)}
    # dr^2 + dc^2 <= 4 without the centre: 4 edge, 4 diagonal, 4 at distance two.
    expected = {(3 + dr, 3 + dc) for dr in range(-2, 3) for dc in range(-2, 3)
                if 0 < dr * dr + dc * dc <= 4}
    assert expanded == expected and len(expanded) == 12
    assert len(disc_offsets(2, "chebyshev")) == 24


def test_expansion_keeps_unknown_and_occupied_cells():
    cells = free_grid(5, [(2, 2), (2, 3)])
    cells[1, :] = UNKNOWN
    out = expand_obstacles(cells, 1, "chebyshev")
    assert np.all(out[1, :] == UNKNOWN)  # unknown stays unknown
    assert out[2, 2] == OCCUPIED and out[2, 3] == OCCUPIED  # obstacles are not downgraded
    assert out[3, 2] == EXPANDED and out[3, 4] == EXPANDED
    assert out[0, 0] == FREE and out[4, 0] == FREE  # out of reach
    assert cells[3, 2] == FREE  # the input is not modified


def test_sources_outside_the_grid_expand_into_the_border():
    out = expand_obstacles(free_grid(5), 1, "chebyshev", sources=np.array([[-1, 2], [9, 9]]))
    assert sorted(map(tuple, np.argwhere(out == EXPANDED))) == [(0, 1), (0, 2), (0, 3)]


def test_radius_zero_changes_nothing():
    cells = free_grid(5, [(2, 2)])
    np.testing.assert_array_equal(expand_obstacles(cells, 0), cells)


@pytest.mark.parametrize(
    "robot_radius, safety, resolution, expected",
    [
        (0.203, 0.2, 0.1, 5),  # the paper's experiment 1 at 0.1 m: 4.03 cells -> 5
        (0.2, 0.1, 0.1, 3),  # 3.0000000000000004 in floating point, still 3
        (0.0, 0.0, 0.1, 0),
        (0.5, 0.4, 1.5, 1),  # the paper's simulation cells of 1.5 m: one ring
        (0.15, 0.0, 0.05, 3),
    ],
)
def test_radius_cells(robot_radius, safety, resolution, expected):
    assert radius_cells(robot_radius, safety, resolution) == expected


def test_expansion_input_errors():
    with pytest.raises(PerceptionError):
        disc_offsets(1, "manhattan")
    with pytest.raises(PerceptionError):
        disc_offsets(-1)
    with pytest.raises(PerceptionError):
        expand_obstacles(np.zeros(5, np.int8), 1)
    with pytest.raises(PerceptionError):
        radius_cells(-1.0, 0.0, 0.1)


def test_build_grid_expands_returns_with_the_configured_margin():
    # One return 2.3 m ahead at resolution 1 m; margin 1 m -> one ring of cells.
    ranges = np.full(720, np.inf, np.float32)
    ranges[360] = 2.3  # theta = 0
    a0, da = -math.pi, 2 * math.pi / 720
    params = PerceptionParams(resolution=1.0, robot_radius=0.6, safety_distance=0.4,
                              expansion_metric="chebyshev")
    cells = build_grid(ranges, a0, da, 0.05, 5.0, (0.0, 0.0, 0.0), params).grid.cells
    c = 3
    assert cells[c, c + 2] == OCCUPIED
    ring = [(c + dr, c + 2 + dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if (dr, dc) != (0, 0)]
    # A single return shadows almost nothing: its neighbours' beams see the whole ring as free,
    # so all eight ring cells are EXPANDED and nothing else is.
    assert sorted(map(tuple, np.argwhere(cells == EXPANDED))) == sorted(ring)
    assert cells[c, c - 1] == FREE and cells[c + 2, c + 2] == FREE
