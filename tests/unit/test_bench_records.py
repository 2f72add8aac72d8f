"""The figures a record keeps: corners of a continuous path, grid clearance, ACO convergence, the optimum."""
from __future__ import annotations

import math

import numpy as np
import pytest

from antnav.bench import records
from antnav.bench.optimum import scenario_optimum
from antnav.services.sim.scenario import scenario_from_dict


def test_corners_of_a_continuous_path():
    line = np.column_stack([np.linspace(0, 5, 200), np.zeros(200)])
    assert records.polyline_corners(line, 0.1) == 0
    rng = np.random.default_rng(0)
    wobble = line + np.column_stack([np.zeros(200), rng.uniform(-0.03, 0.03, 200)])
    assert records.polyline_corners(wobble, 0.1) == 0  # within one cell: no corner
    ell = np.vstack([line, np.column_stack([np.full(100, 5.0), np.linspace(0, 3, 100)])])
    assert records.polyline_corners(ell, 0.1) == 1
    zigzag = np.array([[0, 0], [1, 1], [2, 0], [3, 1], [4, 0]], float)
    assert records.polyline_corners(zigzag, 0.1) == 3
    assert records.polyline_corners(np.zeros((5, 2)), 0.1) == 0  # standing still


def test_grid_clearance():
    occ = np.zeros((10, 10), bool)
    occ[5, 5] = True
    assert records.grid_clearance(occ, np.array([[5, 3]])) == pytest.approx(1.5)
    assert records.grid_clearance(occ, np.array([[3, 3]])) == pytest.approx(math.hypot(1.5, 1.5))
    assert records.grid_clearance(occ, np.array([[0, 2]])) == pytest.approx(0.5)  # the map's edge
    assert records.grid_clearance(occ, np.array([[5, 3], [5, 4]])) == pytest.approx(0.5)


def test_convergence_pools_exactly():
    infos = [{"best_score_history": [np.inf, 4.0, 2.0, 2.0]}, {"best_score_history": [3.0, 3.0, 3.0, 3.0]},
             {"iterations": 3}, {"best_score_history": [np.inf] * 4}]  # last: no path at all
    c = records.convergence(infos)
    assert c["plans"] == 3 and c["found"] == [1, 2, 2, 2]
    assert c["ratio_sum"] == [1.0, 3.0, 2.0, 2.0]
    assert c["iterations_to_best"] == pytest.approx((3 + 1) / 2)
    assert records.convergence([{}]) is None
    pooled = records.pooled_convergence([c, c, None])
    assert pooled["plans"] == 6
    np.testing.assert_allclose(pooled["ratio"], [1.0, 1.5, 1.0, 1.0])
    np.testing.assert_allclose(pooled["found_share"], [1 / 3, 2 / 3, 2 / 3, 2 / 3])


def test_optimum_goes_round_an_obstacle_to_the_tolerance():
    base = {"name": "o", "start": {"x": 0.0, "y": 0.0}, "goal": {"x": 6.0, "y": 0.0, "tolerance": 0.25},
            "robot": {"radius": 0.2}}
    free = scenario_optimum(scenario_from_dict(base))
    assert free == pytest.approx(6.0 - 0.25, abs=0.02)
    wall = scenario_from_dict({**base, "obstacles": [{"type": "box", "center": [3.0, 0.0], "size": [0.2, 2.0]}]})
    # round the wall's end: two straight legs to the corner inflated by the radius
    leg = math.hypot(2.9, 1.0 + 0.2)
    expected = 2 * leg + 0.2 - 0.25
    assert scenario_optimum(wall) == pytest.approx(expected, rel=0.03)
    ring = [{"type": "wall", "from": a, "to": b, "thickness": 0.1}
            for a, b in (([5, -1], [7, -1]), ([7, -1], [7, 1]), ([7, 1], [5, 1]), ([5, 1], [5, -1]))]
    assert scenario_optimum(scenario_from_dict({**base, "obstacles": ring})) is None  # the goal walled in
