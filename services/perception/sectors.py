"""The paper's sector clustering (section 3.1).

The scan circle is divided into ``N_m`` equal sectors with ids ``1..N_m``; every valid return
falls into one, and a sector without returns is collision-free. Sectors are laid out in the
robot frame, counter-clockwise from the robot's +x axis (its heading): sector ``k`` holds the
robot-frame bearings ``[(k - 1) * w, k * w)`` with ``w = 2 pi / N_m``, after wrapping into
``[0, 2 pi)``. A bearing exactly on a boundary belongs to the sector that starts there.
Bearings within ``1e-9`` of a sector width below a boundary are snapped onto it, so that
angles like ``-pi/2`` (which is ``3 pi / 2`` only up to rounding) land in the sector a hand
computation gives.

For ``angle_convention="cw"`` the scan angle ``theta`` is clockwise; its robot-frame
counter-clockwise bearing is ``-theta``, so the sector layout is the same physical one for
both conventions.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from antnav.services.perception.errors import PerceptionError
from antnav.services.perception.points import check_convention

# Fraction of a sector width under which a bearing counts as on the next boundary.
_BOUNDARY_SNAP = 1e-9


@dataclass(frozen=True)
class SectorStats:
    """Per-sector summary of one scan; index ``k - 1`` holds sector id ``k``."""

    counts: np.ndarray  # (N_m,) int64: valid returns in the sector
    nearest: np.ndarray  # (N_m,) float64: smallest return range in the sector, inf if none

    @property
    def n_sectors(self) -> int:
        return int(self.counts.shape[0])

    @property
    def width(self) -> float:
        """Angular width of one sector, radians."""
        return 2.0 * np.pi / self.n_sectors

    @property
    def collision_free(self) -> np.ndarray:
        """(N_m,) bool: the sectors with no return (the paper's collision-free space)."""
        return self.counts == 0

    def ids(self) -> np.ndarray:
        """The sector ids ``1..N_m`` aligned with ``counts`` and ``nearest``."""
        return np.arange(1, self.n_sectors + 1, dtype=np.int64)


def check_n_sectors(n_sectors) -> int:
    if isinstance(n_sectors, (bool, np.bool_)) or not isinstance(n_sectors, (int, np.integer)):
        raise PerceptionError(f"n_sectors must be an integer, got {n_sectors!r}")
    if n_sectors < 1:
        raise PerceptionError(f"n_sectors must be >= 1, got {n_sectors}")
    return int(n_sectors)


def sector_ids(theta, n_sectors: int, angle_convention: str = "ccw") -> np.ndarray:
    """Sector id (1..N_m, int64) of each scan angle ``theta`` (radians, any real value)."""
    n = check_n_sectors(n_sectors)
    sign = check_convention(angle_convention)
    th = np.asarray(theta, dtype=np.float64)
    if not np.all(np.isfinite(th)):
        raise PerceptionError("sector angles must be finite")
    # Bearing in units of sector widths, wrapped into [0, n); dividing first keeps multiples
    # of pi exact where a hand computation expects them to be.
    s = np.mod(sign * th / (2.0 * np.pi / n), n)
    idx = np.floor(s + _BOUNDARY_SNAP).astype(np.int64) % n
    return idx + 1


def sector_stats(ranges, theta, n_sectors: int, angle_convention: str = "ccw") -> SectorStats:
    """Count and nearest range per sector for the valid returns ``ranges`` at angles ``theta``.

    Pass only valid returns (``readings.classify`` == ``VALID``); the arrays must have one
    length.
    """
    n = check_n_sectors(n_sectors)
    d = np.asarray(ranges, dtype=np.float64)
    th = np.asarray(theta, dtype=np.float64)
    if d.ndim != 1 or th.ndim != 1 or d.shape != th.shape:
        raise PerceptionError(
            f"ranges and angles must be 1-D arrays of one length, got shapes {d.shape} and {th.shape}"
        )
    idx = sector_ids(th, n, angle_convention) - 1
    counts = np.bincount(idx, minlength=n).astype(np.int64)
    return SectorStats(counts=counts, nearest=_nearest(idx, d, np.full(n, np.inf, dtype=np.float64)))


@njit(cache=True)
def _nearest(idx, d, nearest):
    """``np.minimum.at(nearest, idx, d)`` in one pass (a NaN range wins its sector, as there)."""
    for k in range(idx.shape[0]):
        v = d[k]
        if v < nearest[idx[k]] or v != v:
            nearest[idx[k]] = v
    return nearest
