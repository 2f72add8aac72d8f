"""The full-map yardstick: the shortest path a planner that knew the whole map could take.

The local planners only ever see the robot's scanned square, so the length of
their executed trajectory is compared with the optimum on the *known* map,
with the obstacles expanded the way perception expands them (paper section
3.1: "if a grid unit is occupied by an obstacle, its adjacent eight grid units
are not included in the collision-free space", i.e. a Chebyshev radius of one
cell). The optimum is A* (``antnav.services.planner.astar.astar``) on that expanded
map. It is used only as the yardstick of the paper's tables, never to drive
the robot.

Cells outside the map count as obstacles, so the map's border is expanded as
well, exactly as the grid-world runner (``antnav.gridworld.episode``) treats
the outside of the map as walls. The start cell is traversable even when it
lies in the expanded margin (the planners' rule, ``antnav.services.planner.base``).

Pure numpy; no transport imports.
"""
from __future__ import annotations

import math

import numpy as np

from antnav.services.common.grid import FREE, OCCUPIED, path_length
from antnav.services.perception.expansion import EXPANSION_METRICS
from antnav.services.perception.expansion import expand_obstacles as perception_expand
from antnav.services.planner.astar import astar
from antnav.services.planner.base import PlannerError


class FullMapError(PlannerError, ValueError):
    """A malformed call to the yardstick (bad map, endpoints or expansion)."""


def expand_obstacles(occupancy: np.ndarray, expansion_cells: int = 1, metric: str = "chebyshev",
                     border_is_obstacle: bool = True) -> np.ndarray:
    """Boolean map of the cells that are obstacles or within the expansion margin of one.

    The margin is perception's (``antnav.services.perception.expansion``, same offsets
    for the same radius and metric), so the yardstick excludes exactly the cells
    the robot's own grid would. With ``border_is_obstacle`` the map is treated as
    surrounded by walls, so the cells along its edge are excluded too.
    """
    occ = np.asarray(occupancy, dtype=bool)
    if isinstance(expansion_cells, bool) or not isinstance(expansion_cells, (int, np.integer)) \
            or expansion_cells < 0:
        raise FullMapError(f"expansion_cells must be an integer >= 0, got {expansion_cells!r}")
    if metric not in EXPANSION_METRICS:
        raise FullMapError(f"metric must be one of {EXPANSION_METRICS}, got {metric!r}")
    r = int(expansion_cells)
    codes = np.where(occ, OCCUPIED, FREE).astype(np.int8)
    sources = np.argwhere(occ)
    if border_is_obstacle and r > 0:
        # The ring of outside cells within r of the map: walls that expand inward.
        ring = np.ones((occ.shape[0] + 2 * r, occ.shape[1] + 2 * r), dtype=bool)
        ring[r:-r, r:-r] = False
        sources = np.concatenate([sources, np.argwhere(ring) - r])
    expanded = perception_expand(codes, r, metric, sources=sources.astype(np.int64))
    return expanded != FREE


def _cell(point, shape, what: str) -> tuple[int, int]:
    try:
        row, col = (int(v) for v in point)
    except (TypeError, ValueError):
        raise FullMapError(f"{what} must be a (row, col) pair of integers, got {point!r}") from None
    if not (0 <= row < shape[0] and 0 <= col < shape[1]):
        raise FullMapError(f"{what} {(row, col)} is outside the {shape[0]}x{shape[1]} map")
    return row, col


def full_map_optimum(
    occupancy: np.ndarray,
    start: tuple[int, int],
    goal: tuple[int, int],
    expansion_cells: int = 1,
    metric: str = "chebyshev",
) -> tuple[float, np.ndarray]:
    """Shortest path on the whole expanded map: ``(length in cells, (k, 2) cells)``.

    ``occupancy`` is the known map, ``True`` = obstacle, indexed ``[row, col]``.
    Multiply the length by the cell size for metres. When the goal is not
    reachable (or lies in the expanded margin) the result is
    ``(math.inf, empty (0, 2) array)``. The start and the goal must not be
    obstacles (``FullMapError``).
    """
    occ = np.asarray(occupancy)
    if occ.ndim != 2 or occ.size == 0 or occ.dtype != np.bool_:
        raise FullMapError(f"occupancy must be a non-empty 2-D bool array, got {occ.dtype} {occ.shape}")
    start = _cell(start, occ.shape, "start")
    goal = _cell(goal, occ.shape, "goal")
    for what, (r, c) in (("start", start), ("goal", goal)):
        if occ[r, c]:
            raise FullMapError(f"{what} {(r, c)} is an obstacle")
    passable = ~expand_obstacles(occ, expansion_cells, metric)
    passable[start] = True
    if not passable[goal]:
        return math.inf, np.zeros((0, 2), dtype=np.int64)
    path = astar(passable, start, goal)
    if path is None:
        return math.inf, np.zeros((0, 2), dtype=np.int64)
    return path_length(path), path
