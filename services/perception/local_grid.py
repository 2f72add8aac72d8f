"""The paper's local grid (section 3.1): the largest square inside the scan circle, in cells.

Geometry. The scan circle has radius R (``range_max``, or a smaller configured radius). Its
largest inscribed square has side ``R * sqrt(2)``; it is divided into ``n x n`` cells of side
``resolution`` with ``n`` the largest odd number such that ``n * resolution <= side`` (at
least 3), unless ``n`` is configured explicitly. The square is axis-aligned with the world and
snapped to the global lattice (docs/conventions.md): the robot's cell is
``(round(x_r / res), round(y_r / res))`` on the lattice, it sits at ``(n // 2, n // 2)`` in the
grid, and ``origin_x = (round(x_r / res) - n // 2) * res`` (likewise y). Consecutive grids
therefore agree cell for cell.

Cell states from one scan:

* ``OCCUPIED``: the cell contains a valid return.
* ``FREE``: a valid beam passes through the cell before its return (or anywhere along it, up to
  R, for a no-return beam); the robot's own cell, unless a return lies in it.
* ``UNKNOWN``: everything else, in particular cells hidden behind an obstacle, cells only
  reached by invalid beams, and cells beyond R.

Traversal. Each beam is walked exactly with the Amanatides-Woo grid traversal (every cell the
segment touches, not samples of it), in a numba kernel shared with the mapper
(``antnav.services.common.raytrace``). A beam ends in the cell of its return,
which is not marked free (it is occupied).

Gaps between beams. Far from the robot, adjacent beams can be more than a cell apart, so a cell
in the middle of free space may be touched by no beam. A second pass looks at every cell still
unknown, finds the two beams whose angles bracket the bearing of its centre, and marks it free
when both are valid, both travel at least half a cell diagonal beyond the cell centre, and their
arc at that distance is at most ``gap_fill_cells`` cells. Cells in the shadow of a return stay
unknown because the beam that hit has a free range shorter than the cell's distance. The
second pass never touches a cell a beam has already classified.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from antnav.services.common.grid import FREE, OCCUPIED, UNKNOWN
from antnav.services.common.raytrace import nudge_returns, trace_beams
from antnav.services.perception.errors import PerceptionError

# A cell centre plus half its diagonal bounds every point of the cell.
_HALF_DIAGONAL = math.sqrt(2.0) / 2.0
# Slack for the float rounding of n * resolution against the side of the square.
_SIZE_SLACK = 1e-9


def grid_size(radius: float, resolution: float, grid_cells: int | None = None) -> int:
    """Number of cells per side: explicit ``grid_cells``, else the largest odd fit in ``R sqrt 2``."""
    if grid_cells is not None:
        if isinstance(grid_cells, (bool, np.bool_)) or not isinstance(grid_cells, (int, np.integer)):
            raise PerceptionError(f"grid_cells must be an integer, got {grid_cells!r}")
        if grid_cells < 3 or grid_cells % 2 == 0:
            raise PerceptionError(f"grid_cells must be odd and >= 3, got {grid_cells}")
        return int(grid_cells)
    if not (math.isfinite(radius) and radius > 0 and math.isfinite(resolution) and resolution > 0):
        raise PerceptionError(f"radius and resolution must be positive, got {radius}, {resolution}")
    n = int(math.floor(radius * math.sqrt(2.0) / resolution + _SIZE_SLACK))
    if n % 2 == 0:
        n -= 1
    return max(3, n)


def grid_radius(n: int, resolution: float) -> float:
    """The scan radius whose grid (``grid_size``) is ``n`` cells wide: the inverse of ``grid_size``."""
    return n * resolution / math.sqrt(2.0)


def grid_frame(x: float, y: float, resolution: float, n: int) -> tuple[float, float, int]:
    """``(origin_x, origin_y, centre)`` of the snapped n x n grid around the robot at (x, y).

    ``centre = n // 2`` is both the robot's row and column.
    """
    half = n // 2
    origin_x = (float(np.rint(x / resolution)) - half) * resolution
    origin_y = (float(np.rint(y / resolution)) - half) * resolution
    return origin_x, origin_y, half


@njit(cache=True)
def _fill_between_beams(cells, u0, v0, free_cells, yaw, sign, angle_min, increment, wraps, max_arc):
    """Mark FREE the UNKNOWN cells lying between two adjacent beams that are free past them.

    ``free_cells[i]`` is how far beam i is free, in cells (the return range, or R for a
    no-return beam), negative for an invalid beam. ``sign`` is +1 for counter-clockwise scan
    angles and -1 for clockwise. ``wraps`` says whether the last beam is adjacent to the
    first (a full turn).
    """
    n = cells.shape[0]
    n_beams = free_cells.shape[0]
    inc = abs(increment)
    period = 2.0 * math.pi / inc  # beam-index units per full turn
    for r in range(n):
        for c in range(n):
            if cells[r, c] != UNKNOWN:
                continue
            du = c + 0.5 - u0
            dv = r + 0.5 - v0
            rho = math.sqrt(du * du + dv * dv)
            if rho * inc > max_arc:
                continue
            theta = sign * (math.atan2(dv, du) - yaw)
            k = (theta - angle_min) / increment
            k = k - period * math.floor(k / period)
            i = int(math.floor(k))
            if i >= n_beams:
                continue  # outside the field of view
            j = i + 1
            if j == n_beams:
                if not wraps:
                    continue
                j = 0
            need = rho + _HALF_DIAGONAL
            if free_cells[i] >= need and free_cells[j] >= need:
                cells[r, c] = FREE


@njit(cache=True)
def _cell_coords(ends, origin_x, origin_y, resolution):
    """The end points in cell coordinates, ``(e - origin) / resolution + 0.5`` per axis."""
    k = ends.shape[0]
    ue = np.empty(k)
    ve = np.empty(k)
    for i in range(k):
        ue[i] = (ends[i, 0] - origin_x) / resolution + 0.5
        ve[i] = (ends[i, 1] - origin_y) / resolution + 0.5
    return ue, ve


@njit(cache=True)
def _states(crossed, hit_rc, centre):
    """Cell states from one traversal: crossed cells FREE, the robot's cell FREE, the cells of
    returns inside the square OCCUPIED, the rest UNKNOWN."""
    n = crossed.shape[0]
    cells = np.full((n, n), UNKNOWN, dtype=np.int8)
    for r in range(n):
        for c in range(n):
            if crossed[r, c] != 0:
                cells[r, c] = FREE
    cells[centre, centre] = FREE
    for k in range(hit_rc.shape[0]):
        r = hit_rc[k, 0]
        c = hit_rc[k, 1]
        if 0 <= r < n and 0 <= c < n:
            cells[r, c] = OCCUPIED
    return cells


def rasterise(
    n: int,
    resolution: float,
    origin_x: float,
    origin_y: float,
    pose: tuple[float, float, float],
    ends: np.ndarray,
    is_return: np.ndarray,
    free_range: np.ndarray,
    angle_min: float,
    angle_increment: float,
    sign: int,
    gap_fill_cells: float,
    nudge_cells: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Cell states of the local grid and the cells of every return.

    ``ends`` (k, 2) holds the world end point of every non-invalid beam (the return, or the point
    at R for a no-return beam) and ``is_return`` which of them are returns. ``free_range`` has
    one entry per beam of the scan (metres free along it, negative if invalid) and drives the
    gap pass. Returns ``(cells, hit_rc)``: the (n, n) int8 states (no expansion yet) and the
    (h, 2) int64 ``(row, col)`` of every return, which may lie outside the grid.
    """
    x, y, yaw = pose
    centre = n // 2
    # Sensor in cell coordinates, kept inside the robot's cell: the lattice snap uses rint,
    # whose tie rule can put a robot exactly on a cell wall on the far side of it.
    u0 = min(max((x - origin_x) / resolution + 0.5, centre), math.nextafter(centre + 1.0, 0.0))
    v0 = min(max((y - origin_y) / resolution + 0.5, centre), math.nextafter(centre + 1.0, 0.0))
    ends = nudge_returns(ends, (x, y), is_return, nudge_cells * resolution)
    ue, ve = _cell_coords(ends, origin_x, origin_y, resolution)
    crossed = np.zeros((n, n), dtype=np.uint8)
    hit_rc = np.empty((ue.shape[0], 2), dtype=np.int64)
    touched = np.empty(n * n, dtype=np.int64)
    n_hits, _ = trace_beams(u0, v0, ue, ve, np.ascontiguousarray(is_return), n, crossed, hit_rc, touched)
    hit_rc = hit_rc[:n_hits]
    cells = _states(crossed, hit_rc, centre)

    n_beams = free_range.shape[0]
    if gap_fill_cells > 0.0 and n_beams >= 2:
        inc = abs(angle_increment)
        wraps = n_beams * inc >= 2.0 * math.pi - 0.5 * inc
        _fill_between_beams(
            cells, u0, v0, np.ascontiguousarray(free_range / resolution), yaw, sign,
            angle_min, angle_increment, wraps, gap_fill_cells,
        )
    return cells, hit_rc
