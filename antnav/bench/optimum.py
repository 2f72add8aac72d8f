"""The yardstick of a continuous scenario: the shortest way for the robot's centre to its goal.

The benchmark divides a run's driven length by it. For a scenario of shapes (and maps) the
optimum is not in any file, so it is computed here, once per scenario:

1. The static obstacles (the simulator's own geometry, ``World.static``; moving obstacles are
   left out) are sampled on a square grid over the scene's bounding box, padded by the robot's
   radius and two cells; a cell is free when the robot disc centred on it touches nothing
   (``signed_distance >= radius``). The cell side is 5 cm, coarser only for large scenes (at
   most about 250 000 cells).
2. A* (``antnav.services.planner.astar.astar``, 8-connected, no corner cutting) gives the
   shortest grid path from the start cell to the goal cell.
3. The grid path is shortened by line of sight in the continuous world (a vertex is dropped
   while the straight segment past it keeps the disc clear), which removes the grid's 45-degree
   staircase: the result is within a few centimetres of the true shortest path.
4. The run ends when the robot is within the goal's tolerance, so the tolerance is subtracted.

Pure numpy and numba; no transport imports.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from antnav.services.planner.astar import astar
from antnav.services.sim.raycast import signed_distance
from antnav.services.sim.scenario import Scenario
from antnav.services.sim.world import World

FINE_CELL_M = 0.05
MAX_CELLS = 250_000


@njit(cache=True)
def _free_cells(x0, y0, res, nx, ny, segments, seg_poly, n_polys, circles, radius):
    free = np.zeros((ny, nx), np.bool_)
    for r in range(ny):
        for c in range(nx):
            free[r, c] = signed_distance(x0 + c * res, y0 + r * res, segments, seg_poly, n_polys, circles) >= radius
    return free


@njit(cache=True)
def _clear_segment(ax, ay, bx, by, step, segments, seg_poly, n_polys, circles, radius):
    n = max(1, int(math.ceil(math.hypot(bx - ax, by - ay) / step)))
    for k in range(n + 1):
        t = k / n
        if signed_distance(ax + t * (bx - ax), ay + t * (by - ay), segments, seg_poly, n_polys, circles) < radius:
            return False
    return True


def _shortcut(points: np.ndarray, step: float, geometry, radius: float) -> np.ndarray:
    """Greedy line-of-sight shortening: from each kept vertex, jump to the farthest one in sight."""
    g = geometry
    keep = [0]
    i, n = 0, len(points)
    while i < n - 1:
        j = i + 1
        while j + 1 < n and _clear_segment(points[i, 0], points[i, 1], points[j + 1, 0], points[j + 1, 1], step,
                                           g.segments, g.seg_poly, g.n_polys, g.circles, radius):
            j += 1
        keep.append(j)
        i = j
    return points[keep]


def scenario_optimum(scenario: Scenario) -> float | None:
    """Shortest length (m) from the start to the goal's tolerance circle; None if no way exists."""
    world = World(scenario, seed=0)
    g = world.static
    radius = scenario.robot.radius
    start = np.array([scenario.start.x, scenario.start.y])
    goal = np.array([scenario.goal.x, scenario.goal.y])
    pts = [start, goal]
    if g.segments.shape[0]:
        pts += [g.segments[:, :2], g.segments[:, 2:]]
    if g.circles.shape[0]:
        pts += [g.circles[:, :2] - g.circles[:, 2:], g.circles[:, :2] + g.circles[:, 2:]]
    allp = np.vstack([np.reshape(p, (-1, 2)) for p in pts])
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    span = hi - lo + 2 * radius
    res = max(FINE_CELL_M, math.sqrt(float(np.prod(span + 4 * FINE_CELL_M)) / MAX_CELLS))
    lo = lo - radius - 2 * res
    nx, ny = (int(math.ceil(v)) + 1 for v in (hi - lo + radius + 2 * res) / res)
    free = _free_cells(float(lo[0]), float(lo[1]), res, nx, ny, g.segments, g.seg_poly, g.n_polys, g.circles,
                       radius)

    def cell(p):
        return (int(round((p[1] - lo[1]) / res)), int(round((p[0] - lo[0]) / res)))

    s, t = cell(start), cell(goal)
    free[s] = free[t] = True
    path = astar(free, s, t)
    if path is None:
        return None
    xy = np.column_stack([lo[0] + path[:, 1] * res, lo[1] + path[:, 0] * res])
    xy[0], xy[-1] = start, goal
    short = _shortcut(xy, res / 2, g, radius - 1e-6)
    length = float(np.sum(np.hypot(*np.diff(short, axis=0).T)))
    return max(0.0, length - scenario.goal.tolerance)
