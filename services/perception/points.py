"""Eq. 1 of the paper: scan readings plus the robot pose give obstacle points in the world frame.

The paper writes ``x_i = x_r + d_i cos(psi_r - theta_i)``, ``y_i = y_r + d_i sin(psi_r - theta_i)``
because its LiDAR measures beam angles clockwise. Our ``Scan`` message carries angles
counter-clockwise from the robot's +x axis (docs/conventions.md), for which the same
transform reads ``psi_r + theta_i``. ``angle_convention`` selects the form:

* ``"ccw"`` (default, for ``Scan``): world bearing of beam i = ``psi_r + theta_i``;
* ``"cw"`` (the paper's literal Eq. 1): world bearing = ``psi_r - theta_i``.

The LiDAR is taken to sit at the robot's reference point, as in the paper.
"""
from __future__ import annotations

import math

import numpy as np

from antnav.services.perception.errors import PerceptionError

ANGLE_CONVENTIONS = ("ccw", "cw")


def check_convention(angle_convention: str) -> int:
    """+1 for ``"ccw"``, -1 for ``"cw"``; the sign that multiplies theta in Eq. 1."""
    if angle_convention == "ccw":
        return 1
    if angle_convention == "cw":
        return -1
    raise PerceptionError(
        f"angle_convention must be one of {ANGLE_CONVENTIONS}, got {angle_convention!r}"
    )


def check_pose(pose) -> tuple[float, float, float]:
    """``(x, y, yaw)`` as finite floats, or ``PerceptionError``."""
    try:
        x, y, yaw = (float(v) for v in pose)
    except (TypeError, ValueError):
        raise PerceptionError(f"pose must be (x, y, yaw), got {pose!r}") from None
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(yaw)):
        raise PerceptionError(f"pose must be finite, got {(x, y, yaw)}")
    return x, y, yaw


def check_angles(angle_min: float, angle_increment: float) -> tuple[float, float]:
    """Validate the scan's angle layout: finite ``angle_min``, finite non-zero increment."""
    try:
        a0, da = float(angle_min), float(angle_increment)
    except (TypeError, ValueError):
        raise PerceptionError(
            f"angle_min and angle_increment must be numbers, got {angle_min!r}, {angle_increment!r}"
        ) from None
    if not (math.isfinite(a0) and math.isfinite(da)) or da == 0.0:
        raise PerceptionError(
            f"angle_min must be finite and angle_increment finite and non-zero, got {a0}, {da}"
        )
    return a0, da


def beam_angles(n_beams: int, angle_min: float, angle_increment: float) -> np.ndarray:
    """Scan-frame angles ``theta_i = angle_min + i * angle_increment`` (float64, radians)."""
    a0, da = check_angles(angle_min, angle_increment)
    return a0 + np.arange(int(n_beams), dtype=np.float64) * da


def world_bearings(theta, yaw: float, angle_convention: str = "ccw") -> np.ndarray:
    """World-frame bearing of each beam, ``psi_r + theta`` (ccw) or ``psi_r - theta`` (cw)."""
    sign = check_convention(angle_convention)
    return float(yaw) + sign * np.asarray(theta, dtype=np.float64)


def to_world(ranges, theta, pose, angle_convention: str = "ccw") -> np.ndarray:
    """Eq. 1: points ``(k, 2)`` float64 of readings ``ranges`` at scan angles ``theta``.

    No reading is filtered here; pass only the valid returns (``readings.classify``). The two
    arrays must have the same length.
    """
    d = np.asarray(ranges, dtype=np.float64)
    th = np.asarray(theta, dtype=np.float64)
    if d.ndim != 1 or th.ndim != 1 or d.shape != th.shape:
        raise PerceptionError(
            f"ranges and angles must be 1-D arrays of one length, got shapes {d.shape} and {th.shape}"
        )
    x, y, yaw = check_pose(pose)
    bearing = world_bearings(th, yaw, angle_convention)
    out = np.empty((d.size, 2), dtype=np.float64)
    out[:, 0] = x + d * np.cos(bearing)
    out[:, 1] = y + d * np.sin(bearing)
    return out
