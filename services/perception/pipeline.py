"""Scan plus pose to the local grid of the paper (section 3.1), in one call.

``build_grid`` chains the steps of the other modules:

1. classify every reading (``readings``: valid return, no return, invalid);
2. Eq. 1, the valid returns as world points (``points``);
3. the sector clustering of the returns (``sectors``);
4. the snapped square grid and its FREE / OCCUPIED / UNKNOWN states (``local_grid``);
5. the obstacle expansion (``expansion``).

It never reads a clock and holds no state, so the same scan and pose always give the same grid.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from antnav.services.common.grid import LocalGrid
from antnav.services.perception.errors import GridTooLarge, PerceptionError
from antnav.services.perception.expansion import expand_obstacles, radius_cells
from antnav.services.perception.local_grid import grid_frame, grid_radius, grid_size, rasterise
from antnav.services.perception.params import PerceptionParams
from antnav.services.perception.points import check_angles, check_convention, check_pose, to_world
from antnav.services.perception.readings import INVALID, NO_RETURN, VALID, as_ranges, check_scan_limits, classify
from antnav.services.perception.sectors import SectorStats, sector_stats

# Largest |x| / resolution accepted: far below 2**53, so cell indices and offsets stay exact.
_MAX_LATTICE_INDEX = 1e12


@dataclass(frozen=True)
class PerceptionResult:
    """The local grid of one scan and what went into it.

    ``points`` are the valid returns in the world frame (Eq. 1), including those whose cell lies
    outside the square; ``radius`` is the scan radius R that was used; ``n_valid``,
    ``n_no_return`` and ``n_invalid`` count the beams of each reading class.
    """

    grid: LocalGrid
    points: np.ndarray  # (k, 2) float64
    sectors: SectorStats
    radius: float
    n_valid: int
    n_no_return: int
    n_invalid: int


def build_grid(
    ranges,
    angle_min: float,
    angle_increment: float,
    range_min: float,
    range_max: float,
    pose=(0.0, 0.0, 0.0),
    params: PerceptionParams = PerceptionParams(),
) -> PerceptionResult:
    """The expanded local grid of one scan taken at ``pose`` = (x, y, yaw) in the world frame.

    ``ranges`` is the scan's 1-D array (float32 on the wire); beam i points at
    ``angle_min + i * angle_increment`` in the convention of ``params.angle_convention``.
    Raises ``PerceptionError`` for a malformed scan, pose or parameter; any values inside a
    well-formed ranges array (NaN, infinities, negatives, huge numbers) are readings, not
    errors.
    """
    if not isinstance(params, PerceptionParams):
        raise PerceptionError(f"params must be a PerceptionParams, got {type(params).__name__}")
    d = as_ranges(ranges)
    a0, da = check_angles(angle_min, angle_increment)
    rmin, rmax = check_scan_limits(range_min, range_max)
    x, y, yaw = check_pose(pose)
    sign = check_convention(params.angle_convention)
    if params.max_range is None:  # the range follows the grid size: no wider than max_grid_cells
        radius = min(rmax, grid_radius(params.max_grid_cells, params.resolution))
    else:
        radius = min(rmax, float(params.max_range))
    if radius <= rmin:
        raise PerceptionError(f"scan radius {radius} must exceed range_min {rmin}")
    # Lattice indices must stay exact integers in float64 and fit the kernels' int64.
    if max(abs(x), abs(y)) / params.resolution > _MAX_LATTICE_INDEX:
        raise PerceptionError(f"pose {(x, y)} is too far from the origin for a {params.resolution} m lattice")
    if d.size and not math.isfinite(a0 + (d.size - 1) * da):
        raise PerceptionError("the scan's last beam angle is not finite")

    codes = classify(d, rmin, radius)
    # Free length of every beam: up to its return, up to R without one, none if invalid; the end
    # of each used beam in the world frame by Eq. 1.
    free_range, used_range, used_theta, is_return, valid_d, valid_theta = _split_beams(d, codes, a0, da, radius)
    ends = to_world(used_range, used_theta, (x, y, yaw), params.angle_convention)
    points = np.ascontiguousarray(ends[is_return])

    sectors = sector_stats(valid_d, valid_theta, params.n_sectors, params.angle_convention)

    n = grid_size(radius, params.resolution, params.grid_cells)
    if n > params.max_grid_cells:
        raise GridTooLarge(f"a {n}x{n} grid (radius {radius:g} m at {params.resolution:g} m) exceeds max_grid_cells "
                           f"{params.max_grid_cells}")
    origin_x, origin_y, centre = grid_frame(x, y, params.resolution, n)
    cells, hit_rc = rasterise(
        n, params.resolution, origin_x, origin_y, (x, y, yaw), ends, is_return, free_range,
        a0, da, sign, params.gap_fill_cells, params.return_nudge_cells,
    )
    r_cells = radius_cells(params.robot_radius, params.safety_distance, params.resolution)
    cells = expand_obstacles(cells, r_cells, params.expansion_metric, sources=hit_rc)

    grid = LocalGrid(
        cells=cells,
        resolution=float(params.resolution),
        origin_x=origin_x,
        origin_y=origin_y,
        robot_row=centre,
        robot_col=centre,
    )
    n_valid = int(valid_d.shape[0])
    n_no_return = int(is_return.shape[0]) - n_valid
    return PerceptionResult(
        grid=grid,
        points=points,
        sectors=sectors,
        radius=radius,
        n_valid=n_valid,
        n_no_return=n_no_return,
        n_invalid=int(d.size) - n_valid - n_no_return,
    )


@njit(cache=True)
def _split_beams(d, codes, a0, da, radius):
    """The beams sorted by class in one pass: the free range of every beam (the return, R for a
    no-return beam, -1 for an invalid one), the used beams' free ranges, scan angles
    ``a0 + i da`` (``points.beam_angles``) and which are returns, and the valid returns' ranges
    and angles, each in beam order."""
    n = d.shape[0]
    n_used = 0
    n_valid = 0
    for i in range(n):
        if codes[i] != INVALID:
            n_used += 1
            if codes[i] == VALID:
                n_valid += 1
    free_range = np.empty(n)
    used_range = np.empty(n_used)
    used_theta = np.empty(n_used)
    is_return = np.empty(n_used, dtype=np.bool_)
    valid_d = np.empty(n_valid)
    valid_theta = np.empty(n_valid)
    u = 0
    v = 0
    for i in range(n):
        theta = a0 + i * da
        code = codes[i]
        if code == VALID:
            free_range[i] = d[i]
            valid_d[v] = d[i]
            valid_theta[v] = theta
            v += 1
        elif code == NO_RETURN:
            free_range[i] = radius
        else:
            free_range[i] = -1.0
            continue
        used_range[u] = free_range[i]
        used_theta[u] = theta
        is_return[u] = code == VALID
        u += 1
    return free_range, used_range, used_theta, is_return, valid_d, valid_theta


def warmup() -> None:
    """Compile (or load from the numba cache) every perception kernel on a tiny scan.

    A service calls this once at start-up so that the first real scan meets the latency budget.
    """
    ranges = np.array([1.0, np.inf, np.nan, 0.5], dtype=np.float32)
    build_grid(ranges, -np.pi, np.pi / 2, 0.05, 2.0, (0.0, 0.0, 0.0), PerceptionParams())
