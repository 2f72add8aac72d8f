"""RPLIDAR backend over pyserial: get-info, get-health, motor start, standard or express scan
(express, dense or ultra capsules, whichever the device answers).

Implements :class:`antnav.services.lidar.backends.LidarBackend`. Reconnection and the
request/reply helpers live in :mod:`antnav.services.lidar.serial_link`.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
import serial

from antnav.services.common.protocols import rplidar as rp
from antnav.services.lidar.backends import LidarDeviceError, LidarProtocolError
from antnav.services.lidar.serial_link import SerialFactory, SerialLidarLink, SerialParams

MOTOR_CONTROLS = ("dtr", "pwm", "none")


@dataclass(frozen=True)
class RplidarParams:
    """RPLIDAR options. ``motor``: ``dtr`` (A1: motor on while DTR is cleared), ``pwm``
    (A2/A3 accessory board, ``motor_pwm`` duty 0..1023) or ``none`` (always spinning)."""

    serial: SerialParams
    scan_mode: str = "standard"  # "standard" (5-byte nodes) or "express" (84-byte capsules)
    # the express scan's working mode: 0 the legacy express capsules; other modes (their ids per
    # model in Slamtec's documents) may be answered with dense or ultra capsules, read as well
    express_mode: int = 0
    motor: str = "dtr"
    motor_pwm: int = 660  # the SDK's default duty for the A2
    fail_on_warning: bool = False  # health "warning" is reported in health; only "error" stops

    def __post_init__(self) -> None:
        if self.scan_mode not in ("standard", "express"):
            raise ValueError(f"scan_mode must be 'standard' or 'express', got {self.scan_mode!r}")
        if not 0 <= self.express_mode <= 255:
            raise ValueError(f"express_mode must be in 0..255, got {self.express_mode}")
        if self.motor not in MOTOR_CONTROLS:
            raise ValueError(f"motor must be one of {MOTOR_CONTROLS}, got {self.motor!r}")
        if not 0 <= self.motor_pwm <= 1023:
            raise ValueError(f"motor_pwm must be in 0..1023, got {self.motor_pwm}")


# the answers to an express scan, and how to parse what follows each
CAPSULE_ANSWERS = {rp.EXPRESS_DESCRIPTOR.encode(): "express", rp.DENSE_DESCRIPTOR.encode(): "dense",
                   rp.ULTRA_DESCRIPTOR.encode(): "ultra"}


class RplidarBackend(SerialLidarLink):
    """Slamtec RPLIDAR (A1, A2, A3, C1) as a LidarBackend."""

    def __init__(
        self,
        params: RplidarParams,
        clock: Callable[[], int] = time.monotonic_ns,
        sleep: Callable[[float], None] = time.sleep,
        serial_factory: SerialFactory = serial.serial_for_url,
    ) -> None:
        super().__init__(params.serial, clock=clock, sleep=sleep, serial_factory=serial_factory)
        self.rp_params = params
        self._use_parser(rp.ScanParser(params.scan_mode),
                         ("bytes_discarded", "checksum_errors", "resyncs", "false_starts"))
        self.info: rp.DeviceInfo | None = None
        self.device_health: rp.Health | None = None
        self.health.update({"health_warnings": 0, "motor_control_unsupported": 0, "false_starts": 0})

    @property
    def stream(self) -> str:
        """What the device streams: "standard" nodes, or "express", "dense" or "ultra" capsules."""
        return self._parser.mode

    # -- device start / stop --------------------------------------------------------
    def _request(self, cmd: int, descriptor: rp.Descriptor, what: str) -> bytes:
        self._write(rp.encode_request(cmd))
        self._expect(descriptor.encode(), what)
        deadline = self._clock() + int(self.params.reply_timeout_s * 1e9)
        return self._read_exact(descriptor.length, deadline, what)

    def _set_motor(self, on: bool) -> None:
        mode = self.rp_params.motor
        try:
            if mode == "dtr":
                self._ser.dtr = not on  # the A1's motor runs while DTR is cleared
            elif mode == "pwm":
                self._write(rp.motor_pwm_request(self.rp_params.motor_pwm if on else 0))
        except OSError:
            # A pseudo-terminal or a USB adapter without modem lines refuses DTR.
            self.health["motor_control_unsupported"] += 1

    def _start_device(self) -> None:
        self._write(rp.encode_request(rp.CMD_STOP))
        self._drain()
        self.info = rp.DeviceInfo.decode(self._request(rp.CMD_GET_INFO, rp.INFO_DESCRIPTOR, "get-info"))
        self.device_health = rp.Health.decode(
            self._request(rp.CMD_GET_HEALTH, rp.HEALTH_DESCRIPTOR, "get-health")
        )
        status = self.device_health.status
        if status == rp.HEALTH_ERROR or (status == rp.HEALTH_WARNING and self.rp_params.fail_on_warning):
            raise LidarDeviceError(
                f"RPLIDAR reports health status {status}, error code 0x{self.device_health.error_code:04X}"
                " (reset or power-cycle the device)"
            )
        if status == rp.HEALTH_WARNING:
            self.health["health_warnings"] += 1
        self._set_motor(True)
        self._parser.reset()
        if self.rp_params.scan_mode == "express":
            self._write(rp.express_scan_request(self.rp_params.express_mode))
            answer = self._read_descriptor("express-scan")
            if answer not in CAPSULE_ANSWERS:
                expected = " or ".join(d.hex(" ") for d in CAPSULE_ANSWERS)
                raise LidarProtocolError(f"express-scan: expected descriptor {expected}, got {answer.hex(' ')}")
            self._parser.reset(CAPSULE_ANSWERS[answer])
        else:
            self._write(rp.encode_request(rp.CMD_SCAN))
            self._expect(rp.SCAN_DESCRIPTOR.encode(), "scan")

    def _stop_device(self) -> None:
        self._write(rp.encode_request(rp.CMD_STOP))
        self._set_motor(False)

    # -- parsing --------------------------------------------------------------------
    @staticmethod
    def _levels(rev) -> np.ndarray:
        return rev.quality


__all__ = ["RplidarBackend", "RplidarParams", "SerialParams"]
