"""Obstacle expansion (section 3.1): cells near an obstacle leave the collision-free space.

Shared by perception (the local grid), the mapper (the memory's map) and the grid-world runner,
so that every stage excludes exactly the same cells for the same radius and metric.

The paper excludes the eight neighbours of every occupied cell. Here the margin is a disc of
``r = ceil((robot_radius + safety_distance) / resolution)`` cells around each obstacle cell,
measured either

* ``"euclidean"`` (default): offsets with ``dr^2 + dc^2 <= r^2``, a round margin that matches
  the robot's round footprint (note that ``r = 1`` gives only the four edge neighbours), or
* ``"chebyshev"``: offsets with ``max(|dr|, |dc|) <= r``, a square margin; ``r = 1`` is exactly
  the paper's eight neighbours.

Only FREE cells become EXPANDED. OCCUPIED cells stay OCCUPIED, and UNKNOWN cells stay UNKNOWN:
neither is traversable, and keeping UNKNOWN visible lets the sub-goal stage find the frontier.
With ``into_unknown`` (the memory's map) UNKNOWN cells within the margin become EXPANDED too:
there unknown space counts as traversable, and the margin of a known obstacle must not.
Expansion sources may lie outside the grid (returns just beyond the square), so that a border
cell next to an obstacle outside the square is also kept out of the free space.
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numba import njit

from antnav.services.common.grid import EXPANDED, FREE, OCCUPIED, UNKNOWN

EXPANSION_METRICS = ("euclidean", "chebyshev")


class ExpansionError(ValueError):
    """A radius, metric, grid or source array the expansion cannot use."""

# (0.2 + 0.1) / 0.1 is 3.0000000000000004 in floating point; a margin that is a whole number
# of cells up to rounding must not grow by one cell.
_CEIL_SLACK = 1e-9


def radius_cells(robot_radius: float, safety_distance: float, resolution: float) -> int:
    """``ceil((robot_radius + safety_distance) / resolution)``, the expansion radius in cells."""
    margin = float(robot_radius) + float(safety_distance)
    if not (math.isfinite(margin) and margin >= 0.0):
        raise ExpansionError(f"robot_radius + safety_distance must be finite and >= 0, got {margin}")
    if not (math.isfinite(resolution) and resolution > 0.0):
        raise ExpansionError(f"resolution must be positive, got {resolution}")
    return max(0, int(math.ceil(margin / resolution - _CEIL_SLACK)))


def disc_offsets(radius: int, metric: str = "euclidean") -> np.ndarray:
    """(k, 2) int64 ``(drow, dcol)`` offsets of the margin, the centre (0, 0) excluded.

    The array is shared between calls (one per radius and metric) and read-only.
    """
    if metric not in EXPANSION_METRICS:
        raise ExpansionError(f"expansion_metric must be one of {EXPANSION_METRICS}, got {metric!r}")
    if isinstance(radius, (bool, np.bool_)) or not isinstance(radius, (int, np.integer)) or radius < 0:
        raise ExpansionError(f"expansion radius must be an integer >= 0, got {radius!r}")
    return _offsets(int(radius), metric)


@lru_cache(maxsize=32)
def _offsets(radius: int, metric: str) -> np.ndarray:
    span = np.arange(-radius, radius + 1, dtype=np.int64)
    dr, dc = np.meshgrid(span, span, indexing="ij")
    if metric == "euclidean":
        keep = dr * dr + dc * dc <= radius * radius
    else:
        keep = np.maximum(np.abs(dr), np.abs(dc)) <= radius
    keep &= (dr != 0) | (dc != 0)
    out = np.ascontiguousarray(np.stack([dr[keep], dc[keep]], axis=1))
    out.setflags(write=False)
    return out


@njit(cache=True)
def _expand(cells, sources, offsets, radius, into_unknown):
    """Mark FREE (and with ``into_unknown`` UNKNOWN) cells within ``offsets`` of every source
    EXPANDED, each source cell once."""
    n_rows, n_cols = cells.shape
    # Sources farther than the radius from the grid cannot reach it; the rest are de-duplicated
    # on a lattice padded by the radius (many returns share a cell).
    seen = np.zeros((n_rows + 2 * radius, n_cols + 2 * radius), dtype=np.bool_)
    for s in range(sources.shape[0]):
        r0 = sources[s, 0]
        c0 = sources[s, 1]
        if r0 < -radius or r0 >= n_rows + radius or c0 < -radius or c0 >= n_cols + radius:
            continue
        if seen[r0 + radius, c0 + radius]:
            continue
        seen[r0 + radius, c0 + radius] = True
        for k in range(offsets.shape[0]):
            r = r0 + offsets[k, 0]
            c = c0 + offsets[k, 1]
            if 0 <= r < n_rows and 0 <= c < n_cols:
                code = cells[r, c]
                if code == FREE or (into_unknown and code == UNKNOWN):
                    cells[r, c] = EXPANDED


def expand_obstacles(
    cells: np.ndarray,
    radius: int,
    metric: str = "euclidean",
    sources: np.ndarray | None = None,
    into_unknown: bool = False,
) -> np.ndarray:
    """A copy of ``cells`` with the FREE cells within ``radius`` of an obstacle made EXPANDED.

    ``sources`` (k, 2) int ``(row, col)`` are the obstacle cells to expand from, possibly outside
    the grid; by default the grid's OCCUPIED cells. ``into_unknown`` expands over UNKNOWN cells
    as well (the memory's map, where unknown is traversable).
    """
    grid = np.asarray(cells)
    if grid.ndim != 2 or not np.issubdtype(grid.dtype, np.integer):
        raise ExpansionError(f"cells must be a 2-D integer array, got {grid.dtype} {grid.shape}")
    offsets = disc_offsets(radius, metric)
    out = np.array(grid, dtype=np.int8, copy=True)
    if sources is None:
        src = np.argwhere(out == OCCUPIED).astype(np.int64)
    else:
        src = np.asarray(sources, dtype=np.int64)
        if src.ndim != 2 or src.shape[1] != 2:
            raise ExpansionError(f"sources must be a (k, 2) array of cells, got shape {src.shape}")
    if offsets.shape[0] and src.shape[0]:
        _expand(out, np.ascontiguousarray(src), offsets, int(radius), bool(into_unknown))
    return out
