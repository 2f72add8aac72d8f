"""The interface every LiDAR backend offers to the lidar service, and its scan type.

Pure: numpy only. The serial backends (``rplidar_backend``, ``ydlidar_backend``) and
the simulator / replay backends all return :class:`RawScan` from ``read_scan``.

Conventions (docs/conventions.md): angles counter-clockwise from the robot's +x axis,
radians, wrapped to (-pi, pi]; ranges float32 metres, ``inf`` for no return (a
protocol distance of 0), ``nan`` for invalid.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

# The codecs' errors are part of the backend interface too: every backend raises them.
from antnav.services.common.protocols.errors import LidarChecksumError, LidarError, LidarProtocolError  # noqa: F401


class LidarTimeout(LidarError):
    """The device did not answer a request within the reply timeout."""


class LidarDeviceError(LidarError):
    """The device reports a fault (health status "error")."""


class LidarDisconnected(LidarError):
    """The serial port went away (unplugged, closed, or cannot be opened)."""


@dataclass(frozen=True)
class RawScan:
    """One full 360-degree revolution as measured, in measurement order.

    ``angles`` are not necessarily sorted or uniformly spaced (a spinning LiDAR
    measures at its own pace); :func:`bin_uniform` resamples them onto the
    ``angle_min + i * angle_increment`` lattice of the ``Scan`` message.
    """

    angles: np.ndarray  # float32 rad, CCW from +x, wrapped to (-pi, pi]
    ranges: np.ndarray  # float32 m, inf = no return
    intensities: np.ndarray  # float32, device units (RPLIDAR quality 0..63)
    t_start_ns: int  # injected clock when the revolution's first sample arrived
    t_end_ns: int  # injected clock when its last sample arrived

    def __post_init__(self) -> None:
        n = len(self.angles)
        if len(self.ranges) != n or len(self.intensities) != n:
            raise ValueError(
                f"RawScan arrays differ in length: angles {n}, ranges {len(self.ranges)}, "
                f"intensities {len(self.intensities)}"
            )
        if self.t_end_ns < self.t_start_ns:
            raise ValueError(f"RawScan ends ({self.t_end_ns}) before it starts ({self.t_start_ns})")

    def __len__(self) -> int:
        return len(self.angles)


class LidarBackend(Protocol):
    """What the lidar service needs from a backend."""

    health: dict[str, int]

    def open(self) -> None: ...

    def close(self) -> None: ...

    def read_scan(self, timeout: float) -> RawScan | None:
        """One full revolution, or None when none completed within ``timeout`` seconds."""
        ...


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap radians to (-pi, pi]."""
    w = np.mod(np.asarray(a, dtype=np.float64) + np.pi, 2.0 * np.pi) - np.pi
    return np.where(w == -np.pi, np.pi, w)


def cw_degrees_to_ccw_radians(angles_deg_cw: np.ndarray) -> np.ndarray:
    """RPLIDAR and YDLIDAR angles grow clockwise seen from above; ours grow CCW."""
    return wrap_angle(-np.deg2rad(np.asarray(angles_deg_cw, dtype=np.float64)))


def raw_scan_from_device(
    angles_deg_cw: np.ndarray,
    distances_mm: np.ndarray,
    intensities: np.ndarray,
    t_start_ns: int,
    t_end_ns: int,
) -> RawScan:
    """Build a :class:`RawScan` from device units (clockwise degrees, millimetres, 0 = no return)."""
    d = np.asarray(distances_mm, dtype=np.float64)
    ranges = np.where(d > 0.0, d / 1000.0, np.inf).astype(np.float32)
    return RawScan(
        angles=cw_degrees_to_ccw_radians(angles_deg_cw).astype(np.float32),
        ranges=ranges,
        intensities=np.asarray(intensities, dtype=np.float32),
        t_start_ns=int(t_start_ns),
        t_end_ns=int(t_end_ns),
    )


def bin_uniform(scan: RawScan, n_beams: int) -> tuple[float, float, np.ndarray, np.ndarray]:
    """Resample a revolution onto ``n_beams`` uniform beams covering the full circle.

    Returns ``(angle_min, angle_increment, ranges, intensities)`` with
    ``angle_min = -pi + increment`` so that the last beam sits at +pi, matching the
    (-pi, pi] wrap. Each sample goes to its nearest beam; a beam keeps the closest
    finite range among its samples (the conservative choice for obstacle
    avoidance), ``inf`` when its samples are all no-return, ``nan`` when no sample
    fell into it (no information).
    """
    if n_beams < 1:
        raise ValueError(f"n_beams must be >= 1, got {n_beams}")
    inc = 2.0 * np.pi / n_beams
    angle_min = -np.pi + inc
    idx = np.rint((scan.angles.astype(np.float64) - angle_min) / inc).astype(np.int64) % n_beams
    ranges = np.full(n_beams, np.nan, dtype=np.float32)
    intens = np.zeros(n_beams, dtype=np.float32)
    r = scan.ranges
    # Write invalid samples first, then no-returns, then finite ranges far to near,
    # so that the last write into a beam (the one that stays) is its best sample.
    rank = np.where(np.isnan(r), 0, np.where(np.isinf(r), 1, 2))
    order = np.lexsort((-np.nan_to_num(r, nan=0.0, posinf=0.0), rank))
    ranges[idx[order]] = r[order]
    intens[idx[order]] = scan.intensities[order]
    return float(angle_min), float(inc), ranges, intens
