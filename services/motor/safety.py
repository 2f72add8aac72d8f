"""The motor service's safety stop, velocity limits and differential-drive kinematics.

Pure: the caller passes the time (ns). The motor service calls
``Deadman.command`` for every fresh ``cmd_vel`` and sends ``Deadman.output`` to the
wheels at its own rate, so a planner that stops publishing (crash, network
loss) stops the robot within ``deadline_s``. The controller's own auto-stop
(2 s in the ROSArduinoBridge firmware) is only the last resort.
"""
from __future__ import annotations

import math
from dataclasses import dataclass


class SafetyError(Exception):
    """Base of the errors of this module."""


class InvalidCommand(SafetyError):
    """A velocity command that is not a finite number."""


class Deadman:
    """Zero output unless a command arrived within the last ``deadline_s`` seconds."""

    def __init__(self, deadline_s: float) -> None:
        if not (math.isfinite(deadline_s) and deadline_s > 0):
            raise ValueError(f"deadline_s must be a positive number of seconds, got {deadline_s}")
        self.deadline_ns = int(round(deadline_s * 1e9))
        self._v = 0.0
        self._omega = 0.0
        self._stamp_ns: int | None = None

    def command(self, v: float, omega: float, now_ns: int) -> None:
        """Record a fresh command; a non-finite one raises InvalidCommand and is not recorded."""
        if not (math.isfinite(v) and math.isfinite(omega)):
            raise InvalidCommand(f"velocity command must be finite, got v={v}, omega={omega}")
        self._v, self._omega, self._stamp_ns = float(v), float(omega), int(now_ns)

    def output(self, now_ns: int) -> tuple[float, float, bool]:
        """``(v, omega, expired)``: the last command while fresh, else ``(0, 0, True)``.

        A command stamped in the future (a clock step back) counts as fresh only up to
        the deadline measured from now, so a bad stamp cannot keep the robot moving.
        """
        if self._stamp_ns is None:
            return 0.0, 0.0, True
        age = int(now_ns) - self._stamp_ns
        if age > self.deadline_ns or age < -self.deadline_ns:
            return 0.0, 0.0, True
        return self._v, self._omega, False

    def stop(self) -> None:
        """Forget the last command (an explicit stop request)."""
        self._stamp_ns = None


@dataclass(frozen=True)
class VelocityLimits:
    """Limits on the commanded body velocity (m/s, rad/s)."""

    max_forward: float = 0.5
    max_reverse: float = 0.2
    max_omega: float = 1.5

    def __post_init__(self) -> None:
        for name in ("max_forward", "max_reverse", "max_omega"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v}")


def clamp_cmd(v: float, omega: float, limits: VelocityLimits) -> tuple[float, float]:
    """Clamp each component to its limit (independently: the follower's curvature is not kept
    when both saturate; scaling both would slow straight driving on a sharp turn)."""
    if not (math.isfinite(v) and math.isfinite(omega)):
        raise InvalidCommand(f"velocity command must be finite, got v={v}, omega={omega}")
    v = min(max(v, -limits.max_reverse), limits.max_forward)
    omega = min(max(omega, -limits.max_omega), limits.max_omega)
    return float(v), float(omega)


def diff_drive_wheels(v: float, omega: float, wheel_radius: float, wheel_base: float) -> tuple[float, float]:
    """Body velocity -> (left, right) wheel angular speeds, rad/s.

    Wheel rim speeds are ``v -/+ omega * wheel_base / 2`` (left / right, +omega
    turning counter-clockwise), divided by the wheel radius.
    """
    if not (wheel_radius > 0 and wheel_base > 0):
        raise ValueError(f"wheel_radius and wheel_base must be positive, got {wheel_radius}, {wheel_base}")
    half = 0.5 * wheel_base * omega
    return (v - half) / wheel_radius, (v + half) / wheel_radius
