"""The interface every motor backend offers to the motor service.

The serial ROSArduinoBridge backend (``rosarduino_backend``) and the simulator
backend implement it; the service owns the safety stop (``safety.Deadman``) and
calls ``set_wheel_speeds`` with zero when it expires.
"""
from __future__ import annotations

from typing import Protocol

from antnav.services.common.protocols.rosarduino import MotorDisconnected, MotorError, MotorProtocolError, MotorTimeout

__all__ = ["MotorBackend", "MotorError", "MotorProtocolError", "MotorTimeout", "MotorDisconnected"]


class MotorBackend(Protocol):
    """Wheel speeds in, cumulative encoder ticks out."""

    health: dict[str, int]

    def open(self) -> None: ...

    def close(self) -> None: ...

    def set_wheel_speeds(self, left_rad_s: float, right_rad_s: float) -> None:
        """Target angular speeds of the wheels, rad/s, positive driving the robot forward."""
        ...

    def read_encoders(self) -> tuple[int, int]:
        """Cumulative (left, right) ticks as the controller counts them (may wrap at 32 bits)."""
        ...

    def reset_encoders(self) -> None: ...
