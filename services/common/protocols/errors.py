"""The errors of the LiDAR wire codecs, shared by the drivers and the emulators.

The lidar service catches ``LidarError`` for everything a device or its codec raises; its
backends add their own subclasses (timeouts, device faults, disconnection).
"""
from __future__ import annotations


class LidarError(Exception):
    """Base of every error a LiDAR backend or codec raises."""


class LidarProtocolError(LidarError):
    """The device answered with bytes that do not follow the protocol."""


class LidarChecksumError(LidarProtocolError):
    """A packet whose checksum does not match its content."""
