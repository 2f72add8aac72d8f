"""The local grid shared by perception, sub-goal selection and every planner.

Pure numpy; no transport imports. Conventions (docs/conventions.md):

* World frame: x forward-east, y left-north, yaw counter-clockwise from +x, radians.
* ``cells[row, col]``: ``col`` grows along +x, ``row`` along +y (row 0 has the lowest y).
* Cell ``(r, c)`` has its centre at ``(origin_x + c * resolution, origin_y + r * resolution)``.
* The grid is axis-aligned with the world and snapped to a global lattice of pitch
  ``resolution``, so consecutive grids agree cell for cell.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Cell codes (int8). Only FREE cells are traversable; a planner may leave a
# start cell that is EXPANDED (a robot that drifted into the safety margin must
# be able to get out), never one that is OCCUPIED.
FREE = 0
OCCUPIED = 1
EXPANDED = 2
UNKNOWN = 3

CELL_NAMES = {FREE: "free", OCCUPIED: "occupied", EXPANDED: "expanded", UNKNOWN: "unknown"}


class GridError(ValueError):
    """A grid, mask or cell that the grid functions cannot use (wrong shape or dtype, outside)."""

# 8-connected moves as (drow, dcol), in counter-clockwise order starting east.
MOVES = np.array(
    [(0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1)], dtype=np.int64
)
# The same moves as two arrays, row and column steps, for the compiled kernels: move d is
# (MOVE_DR[d], MOVE_DC[d]); even d are straight, odd d diagonal.
MOVE_DR = np.ascontiguousarray(MOVES[:, 0])
MOVE_DC = np.ascontiguousarray(MOVES[:, 1])


@dataclass(frozen=True)
class LocalGrid:
    """A square grid centred on the robot's cell."""

    cells: np.ndarray  # (n, n) int8 of the codes above
    resolution: float  # metres per cell
    origin_x: float  # world x of the centre of cell (0, 0)
    origin_y: float  # world y of the centre of cell (0, 0)
    robot_row: int
    robot_col: int

    @property
    def shape(self) -> tuple[int, int]:
        return self.cells.shape  # type: ignore[return-value]

    def cell_center(self, row, col):
        """World coordinates of cell centres (scalars or arrays)."""
        return (
            self.origin_x + np.asarray(col) * self.resolution,
            self.origin_y + np.asarray(row) * self.resolution,
        )

    def cell_of(self, x: float, y: float) -> tuple[int, int] | None:
        """The cell (row, col) whose centre is nearest the world point, or None outside the grid.
        Rounded in floats first, so that a point far outside never overflows an integer."""
        col = float(np.rint((float(x) - self.origin_x) / self.resolution))
        row = float(np.rint((float(y) - self.origin_y) / self.resolution))
        n_rows, n_cols = self.cells.shape
        if 0 <= row < n_rows and 0 <= col < n_cols:
            return int(row), int(col)
        return None

    def inside(self, row, col) -> bool:
        n_rows, n_cols = self.cells.shape
        return 0 <= row < n_rows and 0 <= col < n_cols


def path_length(cells: np.ndarray, resolution: float = 1.0) -> float:
    """Length of a cell path (k, 2) in metres: 1 per straight move, sqrt 2 per diagonal."""
    cells = np.asarray(cells)
    if len(cells) < 2:
        return 0.0
    d = np.abs(np.diff(cells, axis=0))
    return float(np.sum(np.where((d[:, 0] > 0) & (d[:, 1] > 0), np.sqrt(2.0), 1.0)) * resolution)


def count_corners(cells: np.ndarray) -> int:
    """Number of heading changes along a cell path (the paper's T_k)."""
    cells = np.asarray(cells)
    if len(cells) < 3:
        return 0
    d = np.diff(cells, axis=0)
    return int(np.sum(np.any(d[1:] != d[:-1], axis=1)))


def local_grid(msg) -> LocalGrid:
    """The ``LocalGrid`` of a ``Grid`` message (or anything with its cells, resolution, origin and
    robot cell)."""
    return LocalGrid(cells=msg.cells, resolution=msg.resolution, origin_x=msg.origin_x, origin_y=msg.origin_y,
                     robot_row=msg.robot_row, robot_col=msg.robot_col)
