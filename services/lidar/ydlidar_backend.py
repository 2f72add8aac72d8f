"""YDLIDAR backend over pyserial: stop, optional health / info query, scan start, point packets.

Implements :class:`antnav.services.lidar.backends.LidarBackend` on the shared
:mod:`antnav.services.lidar.serial_link` plumbing (reconnect with backoff, typed errors).
Single-channel models (X2) stream from power-on and never answer a command: set
``single_channel=True`` and no command is sent.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
import serial

from antnav.services.common.protocols import ydlidar as yd
from antnav.services.lidar.backends import LidarDeviceError
from antnav.services.lidar.serial_link import SerialFactory, SerialLidarLink, SerialParams


@dataclass(frozen=True)
class YdlidarParams:
    """YDLIDAR options (X4: 128000 baud, G4: 230400, X2: 115200 and single-channel)."""

    serial: SerialParams
    single_channel: bool = False
    query_health: bool = True
    correct_angles: bool = True  # apply the triangulation angle correction
    intensity: bool = False  # the model sends 3-byte samples with intensity (the vendor SDK's setting)

    def __post_init__(self) -> None:
        if self.single_channel and self.query_health:
            raise ValueError("a single-channel YDLIDAR never answers: set query_health=False")


class YdlidarBackend(SerialLidarLink):
    """EAI YDLIDAR as a LidarBackend."""

    def __init__(
        self,
        params: YdlidarParams,
        clock: Callable[[], int] = time.monotonic_ns,
        sleep: Callable[[float], None] = time.sleep,
        serial_factory: SerialFactory = serial.serial_for_url,
    ) -> None:
        super().__init__(params.serial, clock=clock, sleep=sleep, serial_factory=serial_factory)
        self.yd_params = params
        self._use_parser(yd.PacketParser(params.correct_angles, params.intensity),
                         ("bytes_discarded", "checksum_errors", "resyncs"))
        self.device_health: tuple[int, int] | None = None

    def _start_device(self) -> None:
        self._parser.reset()
        if self.yd_params.single_channel:
            return
        self._write(yd.CMD_STOP)
        self._drain()
        if self.yd_params.query_health:
            self._write(yd.CMD_HEALTH)
            self._expect(yd.HEALTH_DESCRIPTOR, "health")
            deadline = self._clock() + int(self.params.reply_timeout_s * 1e9)
            payload = self._read_exact(3, deadline, "health")
            status, code = payload[0], payload[1] | (payload[2] << 8)
            self.device_health = (status, code)
            if status == 2:
                raise LidarDeviceError(f"YDLIDAR reports health status 2, error code 0x{code:04X}")
        self._write(yd.CMD_SCAN)
        self._expect(yd.SCAN_DESCRIPTOR, "scan")

    def _stop_device(self) -> None:
        if not self.yd_params.single_channel:
            self._write(yd.CMD_STOP)

    @staticmethod
    def _levels(rev) -> np.ndarray:
        return rev.intensity

