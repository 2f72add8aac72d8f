"""Perception parameters, parsed once into a frozen, validated dataclass (STYLE.md 6)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from antnav.services.perception.errors import PerceptionError
from antnav.services.perception.expansion import EXPANSION_METRICS
from antnav.services.perception.points import ANGLE_CONVENTIONS


def _positive(name: str, value) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise PerceptionError(f"{name} must be a number, got {value!r}")
    if not (math.isfinite(value) and value > 0):
        raise PerceptionError(f"{name} must be finite and > 0, got {value}")


def _non_negative(name: str, value) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise PerceptionError(f"{name} must be a number, got {value!r}")
    if not (math.isfinite(value) and value >= 0):
        raise PerceptionError(f"{name} must be finite and >= 0, got {value}")


@dataclass(frozen=True)
class PerceptionParams:
    """How a scan becomes the local grid.

    resolution: cell side, metres. The paper does not give the value of its real experiments;
        0.1 m with the 1.2 m scan radius of experiment 1 gives a 15 x 15 grid.
    n_sectors: N_m, the number of equal sectors of the paper's clustering.
    robot_radius, safety_distance: metres; their sum, in whole cells rounded up, is the
        expansion radius (the defaults are the paper's experiment 1: 0.203 m and 0.2 m).
    angle_convention: "ccw" for ``Scan`` angles (Eq. 1 with psi + theta), "cw" for the
        paper's literal psi - theta.
    grid_cells: odd side of the grid in cells (>= 3); None sizes it to the largest odd number
        of cells inside the scan circle's inscribed square.
    expansion_metric: "euclidean" (a disc, default) or "chebyshev" (a square; radius 1 is the
        paper's eight neighbours).
    max_range: the scan radius R in metres when it should be smaller than the sensor's
        ``range_max`` (the paper used a 1.2 m radius). None: the radius is ``range_max``, but no
        more than the radius whose grid is ``max_grid_cells`` wide, so that a long-range sensor
        (a 50 m laser) still gives a grid of bounded size: the range follows the grid size.
    max_grid_cells: the largest grid side perception builds, in cells (odd). With an explicit
        ``max_range`` or ``grid_cells`` whose grid would be wider, each scan is refused with
        ``GridTooLarge`` (counted as ``grid_too_large`` in the service's health).
    return_nudge_cells: each return is moved this fraction of a cell further along its beam
        before its cell is found, so that a surface lying on a cell wall (maps whose cells align
        with the grid, as in the paper's simulation) falls in the cell behind it despite small
        pose errors; 0.05 of a 0.1 m cell is 5 mm.
    gap_fill_cells: a cell that no beam touches is still made free when it lies between two
        adjacent valid beams that both pass it and are at most this many cells apart at its
        distance; 0 turns the gap pass off.
    """

    resolution: float = 0.1
    n_sectors: int = 36
    robot_radius: float = 0.203
    safety_distance: float = 0.2
    angle_convention: str = "ccw"
    grid_cells: int | None = None
    expansion_metric: str = "euclidean"
    max_range: float | None = None
    max_grid_cells: int = 101
    gap_fill_cells: float = 2.0
    return_nudge_cells: float = 0.05

    def __post_init__(self) -> None:
        _positive("resolution", self.resolution)
        if (
            isinstance(self.n_sectors, (bool, np.bool_))
            or not isinstance(self.n_sectors, (int, np.integer))
            or self.n_sectors < 1
        ):
            raise PerceptionError(f"n_sectors must be an integer >= 1, got {self.n_sectors!r}")
        _non_negative("robot_radius", self.robot_radius)
        _non_negative("safety_distance", self.safety_distance)
        if self.angle_convention not in ANGLE_CONVENTIONS:
            raise PerceptionError(
                f"angle_convention must be one of {ANGLE_CONVENTIONS}, got {self.angle_convention!r}"
            )
        if self.grid_cells is not None and (
            isinstance(self.grid_cells, (bool, np.bool_))
            or not isinstance(self.grid_cells, (int, np.integer))
            or self.grid_cells < 3
            or self.grid_cells % 2 == 0
        ):
            raise PerceptionError(f"grid_cells must be None or an odd integer >= 3, got {self.grid_cells!r}")
        if self.expansion_metric not in EXPANSION_METRICS:
            raise PerceptionError(
                f"expansion_metric must be one of {EXPANSION_METRICS}, got {self.expansion_metric!r}"
            )
        if self.max_range is not None:
            _positive("max_range", self.max_range)
        if (isinstance(self.max_grid_cells, (bool, np.bool_)) or not isinstance(self.max_grid_cells, (int, np.integer))
                or self.max_grid_cells < 3 or self.max_grid_cells % 2 == 0):
            raise PerceptionError(f"max_grid_cells must be an odd integer >= 3, got {self.max_grid_cells!r}")
        _non_negative("gap_fill_cells", self.gap_fill_cells)
        _non_negative("return_nudge_cells", self.return_nudge_cells)
        if self.return_nudge_cells >= 0.5:
            raise PerceptionError(f"return_nudge_cells must be < 0.5, got {self.return_nudge_cells}")
