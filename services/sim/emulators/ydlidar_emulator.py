"""A YDLIDAR (X4-like, two-byte samples; or three-byte samples with intensity) on a pseudo-terminal.

Answers scan (``A5 60``), stop (``A5 65``, ``A5 00``), health (``A5 92``) and
device info (``A5 90``), and while scanning streams one revolution per
``1 / scan_rate_hz`` seconds from ``range_source() -> (angles_ccw_rad, ranges_m)``:
a start packet, then packets of ``samples_per_packet`` samples.

The packets carry the source's angles as the sweep angles, without the
triangulation offset a real unit has; a host reading this emulator should turn
the angle correction off (``YdlidarParams(correct_angles=False)``) to get the
source's beams back.

Faults on command: :meth:`inject_garbage`, :meth:`corrupt_next` (a wrong CS),
:meth:`send_partial`, :meth:`unplug`; the device loop, the pacing and the faults are
:class:`~antnav.services.sim.emulators.emulated_lidar.EmulatedLidar`'s.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from antnav.services.sim.emulators.emulated_lidar import EmulatedLidar
from antnav.services.common.protocols import ydlidar as yd


@dataclass(frozen=True)
class YdlidarEmulatorParams:
    scan_rate_hz: float = 7.0
    samples_per_packet: int = 40
    health_status: int = 0
    health_error_code: int = 0
    model: int = 6  # X4
    max_pending: int = 1 << 16
    intensity: bool = False  # 3-byte samples with an intensity (see emulated_intensity)

    def __post_init__(self) -> None:
        if self.scan_rate_hz <= 0:
            raise ValueError(f"scan_rate_hz must be positive, got {self.scan_rate_hz}")
        if not 1 <= self.samples_per_packet <= yd.MAX_SAMPLES:
            raise ValueError(f"samples_per_packet must be in 1..{yd.MAX_SAMPLES}")


def emulated_intensity(distance_mm: np.ndarray) -> np.ndarray:
    """The intensity the emulator reports (0..1023): a stand-in that falls with distance, 0 for
    no return. Real intensity depends on the surface; this only gives the field known values."""
    d = np.asarray(distance_mm, dtype=np.float64)
    return np.where(d > 0, np.clip(1023.0 - d / 16.0, 0.0, 1023.0), 0.0).round()


class YdlidarEmulator(EmulatedLidar):
    """The emulated device; :meth:`start` runs it in a daemon thread."""

    thread_name = "ydlidar-emulator"
    Params = YdlidarEmulatorParams
    poll_s = 0.003

    # -- protocol -----------------------------------------------------------------------
    def _request_parser(self) -> bytearray:
        return bytearray()  # requests are two bytes, A5 and the command

    def _receive(self, data: bytes) -> None:
        buf = self._requests
        buf += data
        while len(buf) >= 2:
            if buf[0] != 0xA5:
                del buf[0]
                continue
            cmd = bytes(buf[:2])
            del buf[:2]
            self.commands.append(cmd)
            p = self.params
            if cmd == yd.CMD_SCAN:
                self.port.write(yd.SCAN_DESCRIPTOR)
                self._begin("scan")
            elif cmd in (yd.CMD_STOP, yd.CMD_FORCE_STOP, yd.CMD_RESET):
                self._mode = None
            elif cmd == yd.CMD_HEALTH:
                self.port.write(yd.HEALTH_DESCRIPTOR + bytes(
                    [p.health_status, p.health_error_code & 0xFF, p.health_error_code >> 8]))
            elif cmd == yd.CMD_DEVICE_INFO:
                self.port.write(yd.INFO_DESCRIPTOR + bytes([p.model, 1, 0x0A, 1]) + bytes(16))

    def _encode_revolution(self, deg: np.ndarray, mm: np.ndarray) -> list[bytes]:
        p = self.params
        level = emulated_intensity(np.rint(mm)) if p.intensity else None
        data = yd.encode_revolution(deg, mm, p.samples_per_packet, p.scan_rate_hz, intensity=level)
        # Split the encoded stream back at packet boundaries to pace it.
        packets, i = [], 0
        while i < len(data):
            n = yd.HEADER_LEN + yd.SAMPLE_BYTES[p.intensity] * data[i + 3]
            packets.append(data[i : i + n])
            i += n
        return packets

    def _corrupt_packet(self, pkt: bytes) -> bytes:
        return pkt[:8] + bytes([pkt[8] ^ 0x01]) + pkt[9:]  # a wrong CS
