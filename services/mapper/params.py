"""Mapper parameters, parsed once into a frozen, validated dataclass (STYLE.md 6)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from antnav.services.common.expansion import EXPANSION_METRICS
from antnav.services.mapper.errors import MapperError


def _number(name: str, value, minimum: float, strict: bool) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise MapperError(f"{name} must be a number, got {value!r}")
    if not math.isfinite(value) or value < minimum or (strict and value == minimum):
        raise MapperError(f"{name} must be finite and {'>' if strict else '>='} {minimum}, got {value}")


def _integer(name: str, value, lo: int, hi: int) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not lo <= value <= hi:
        raise MapperError(f"{name} must be an integer in [{lo}, {hi}], got {value!r}")


@dataclass(frozen=True)
class MapperParams:
    """How scans accumulate into the memory (docs/mapper.md).

    resolution: cell side, m; the same as perception's, so that map and local grid share a lattice.
    size_cells: side of the square window that follows the robot, cells (400 at 0.1 m: 40 m).
    recentre_margin_cells: when the robot comes this close to the window's edge, the window is
        moved to centre on it (what falls off is forgotten); None: a quarter of the side.
    hit, miss: evidence a return adds to its cell, and a beam passing through removes, once per
        scan (a cell both passed and hit in one scan counts as hit).
    evidence_limit: evidence is clamped to [-limit, +limit], so that a cell occupied for a long
        time is cleared after ``limit / miss + 1`` scans that see through it.
    robot_radius, safety_distance, expansion_metric: the margin around known obstacles, as
        perception's (``ceil((robot_radius + safety_distance) / resolution)`` cells).
    max_range: the radius out to which a scan is used, m (None: the scan's ``range_max``).
    return_nudge_cells: each return is moved this fraction of a cell further along its beam (as
        perception does), so that a surface on a cell wall falls in the cell behind it.
    """

    resolution: float = 0.1
    size_cells: int = 400
    recentre_margin_cells: int | None = None
    hit: int = 2
    miss: int = 1
    evidence_limit: int = 8
    robot_radius: float = 0.203
    safety_distance: float = 0.2
    expansion_metric: str = "euclidean"
    max_range: float | None = None
    return_nudge_cells: float = 0.05

    def __post_init__(self) -> None:
        _number("resolution", self.resolution, 0.0, strict=True)
        _integer("size_cells", self.size_cells, 8, 4096)
        if self.recentre_margin_cells is not None:
            _integer("recentre_margin_cells", self.recentre_margin_cells, 1, self.size_cells // 2 - 1)
        _integer("evidence_limit", self.evidence_limit, 1, 127)
        _integer("hit", self.hit, 1, self.evidence_limit)
        _integer("miss", self.miss, 1, self.evidence_limit)
        _number("robot_radius", self.robot_radius, 0.0, strict=False)
        _number("safety_distance", self.safety_distance, 0.0, strict=False)
        if self.expansion_metric not in EXPANSION_METRICS:
            raise MapperError(f"expansion_metric must be one of {EXPANSION_METRICS}, got {self.expansion_metric!r}")
        if self.max_range is not None:
            _number("max_range", self.max_range, 0.0, strict=True)
        _number("return_nudge_cells", self.return_nudge_cells, 0.0, strict=False)
        if self.return_nudge_cells >= 0.5:
            raise MapperError(f"return_nudge_cells must be < 0.5, got {self.return_nudge_cells}")

    @property
    def margin_cells(self) -> int:
        """The window recentres when the robot is closer than this to its edge."""
        return self.recentre_margin_cells if self.recentre_margin_cells is not None else self.size_cells // 4
