"""An RPLIDAR on a pseudo-terminal: answers the host's requests and streams scans in real time.

Commands answered: stop, reset, scan, force scan, express scan, get-info,
get-health, get-sample-rate, set motor PWM. While scanning, it streams one
revolution per ``1 / scan_rate_hz`` seconds, spread evenly over that period, from
a ``range_source() -> (angles_ccw_rad, ranges_m)`` (the simulated world plugs in
here; the default is :func:`~antnav.services.sim.emulators.emulated_lidar.synthetic_room`). Standard scans send the source's
beams as they are (converted to clockwise degrees, sorted along the sweep);
express scans resample the source onto ``express_samples`` uniform angles (nearest
beam) because a capsule's samples are evenly spread between capsule start angles. An express
scan is answered with express capsules (type 0x82), or with dense capsules (type 0x85, 40
whole-mm distances each) when ``express_answer`` is ``"dense"``, or with ultra capsules (type
0x84, 96 samples each) when it is ``"ultra"``, as some models do in some modes.

Faults on command, for testing a driver's robustness: :meth:`inject_garbage`,
:meth:`corrupt_next` (a wrong express checksum, or failed check bits of a
standard node), :meth:`send_partial` (the next packet cut in half), and
:meth:`unplug` (the pty disappears, and comes back after ``down_s``). A device
that was unplugged lost power: it comes back idle, not scanning. The device loop, the pacing
and the faults are :class:`~antnav.services.sim.emulators.emulated_lidar.EmulatedLidar`'s; this
module holds the RPLIDAR's requests, answers and packet encodings.

Run as a program: ``python -m antnav.services.sim.emulators.rplidar_emulator --link /tmp/rplidar``.
"""
from __future__ import annotations

import argparse
import importlib
from dataclasses import dataclass

import numpy as np

from antnav.services.common.protocols import rplidar as rp
from antnav.services.sim.emulators.emulated_lidar import EmulatedLidar, RangeSource, synthetic_room

# what an express scan is answered with: (stream mode, samples per capsule, descriptor)
EXPRESS_ANSWERS = {
    "capsule": ("express", rp.SAMPLES_PER_CAPSULE, rp.EXPRESS_DESCRIPTOR),
    "dense": ("dense", rp.SAMPLES_PER_DENSE_CAPSULE, rp.DENSE_DESCRIPTOR),
    "ultra": ("ultra", rp.SAMPLES_PER_ULTRA_CAPSULE, rp.ULTRA_DESCRIPTOR),
}
# An ultra sample's angle is its sweep angle less a distance-dependent optical offset of about
# 7.5 degrees (rp.ultra_angle_offset_q16); the emulated sweep runs this much ahead of the source.
ULTRA_SWEEP_AHEAD_DEG = 7.5
# per capsule kind: samples per capsule, its encoder, the longest distance it holds (mm)
CAPSULE_KINDS = {
    "express": (rp.SAMPLES_PER_CAPSULE, rp.encode_capsule, rp.MAX_DISTANCE_MM_EXPRESS),
    "dense": (rp.SAMPLES_PER_DENSE_CAPSULE, rp.encode_dense_capsule, rp.MAX_DISTANCE_MM_DENSE),
}


@dataclass(frozen=True)
class RplidarEmulatorParams:
    """What the emulated device reports and how fast it scans."""

    scan_rate_hz: float = 10.0
    express_samples: int = 640  # samples per revolution in express mode (a multiple of 32, or of 40 if dense)
    express_answer: str = "capsule"  # what an express scan streams: "capsule" (0x82), "dense" (0x85), "ultra" (0x84)
    model: int = 0x18  # an A1M8
    firmware: tuple[int, int] = (1, 29)
    hardware: int = 7
    serial_number: bytes = bytes(range(16))
    health_status: int = rp.HEALTH_OK
    health_error_code: int = 0
    quality: int = 47
    max_pending: int = 1 << 16  # output bytes held for a host that does not read

    def __post_init__(self) -> None:
        if self.scan_rate_hz <= 0:
            raise ValueError(f"scan_rate_hz must be positive, got {self.scan_rate_hz}")
        if self.express_answer not in EXPRESS_ANSWERS:
            raise ValueError(f"express_answer must be one of {tuple(EXPRESS_ANSWERS)}, got {self.express_answer!r}")
        per = EXPRESS_ANSWERS[self.express_answer][1]
        if self.express_samples < 2 * per or self.express_samples % per:
            raise ValueError(
                f"express_samples must be a multiple of {per} and >= {2 * per}, got {self.express_samples}"
            )
        if len(self.serial_number) != 16:
            raise ValueError("serial_number must be 16 bytes")
        if self.health_status not in (rp.HEALTH_OK, rp.HEALTH_WARNING, rp.HEALTH_ERROR):
            raise ValueError(f"health_status must be 0, 1 or 2, got {self.health_status}")
        if not 0 <= self.quality <= 63:
            raise ValueError(f"quality must be in 0..63, got {self.quality}")


def resample_nearest(angle_deg: np.ndarray, distance_mm: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Resample a sorted revolution onto ``n`` uniform clockwise angles ``k * 360 / n`` (nearest beam)."""
    target = np.arange(n) * (360.0 / n)
    a = np.asarray(angle_deg, dtype=np.float64)
    # Circular nearest neighbour: search in the source extended by one turn on both sides.
    ext_a = np.concatenate([a - 360.0, a, a + 360.0])
    ext_d = np.concatenate([distance_mm] * 3)
    j = np.clip(np.searchsorted(ext_a, target), 1, len(ext_a) - 1)
    left_closer = (target - ext_a[j - 1]) <= (ext_a[j] - target)
    pick = np.where(left_closer, j - 1, j)
    return target, np.asarray(ext_d)[pick]


class RplidarEmulator(EmulatedLidar):
    """The emulated device; :meth:`start` runs it in a daemon thread, :meth:`stop` ends it."""

    thread_name = "rplidar-emulator"
    Params = RplidarEmulatorParams
    motor_pwm = 0  # the last set-motor-PWM value
    _first_capsule = False  # the next capsule starts a scan

    # -- protocol -----------------------------------------------------------------------
    def _request_parser(self) -> rp.RequestParser:
        return rp.RequestParser()

    def _receive(self, data: bytes) -> None:
        for cmd, payload in self._requests.feed(data):
            self._handle(cmd, payload)

    def _handle(self, cmd: int, payload: bytes) -> None:
        self.commands.append(cmd)
        p = self.params
        if cmd == rp.CMD_STOP:
            self._mode = None
        elif cmd == rp.CMD_RESET:
            self._mode = None
            self.port.write(b"RP LIDAR System.\r\nFirmware Ver %d.%02d - rtm, HW Ver %d\r\n" % (
                p.firmware[0], p.firmware[1], p.hardware))
        elif cmd in (rp.CMD_SCAN, rp.CMD_FORCE_SCAN):
            self.port.write(rp.SCAN_DESCRIPTOR.encode())
            self._begin("standard")
        elif cmd == rp.CMD_EXPRESS_SCAN:
            mode, _per, descriptor = EXPRESS_ANSWERS[p.express_answer]
            self.port.write(descriptor.encode())
            self._begin(mode)
        elif cmd == rp.CMD_GET_INFO:
            info = rp.DeviceInfo(p.model, p.firmware[0], p.firmware[1], p.hardware, p.serial_number)
            self.port.write(rp.INFO_DESCRIPTOR.encode() + info.encode())
        elif cmd == rp.CMD_GET_HEALTH:
            health = rp.Health(p.health_status, p.health_error_code)
            self.port.write(rp.HEALTH_DESCRIPTOR.encode() + health.encode())
        elif cmd == rp.CMD_GET_SAMPLERATE:
            us = int(1e6 / (p.scan_rate_hz * p.express_samples))
            desc = rp.Descriptor(4, rp.SEND_MODE_SINGLE, rp.RESP_SAMPLERATE)
            self.port.write(desc.encode() + bytes([us & 0xFF, us >> 8, us & 0xFF, us >> 8]))
        elif cmd == rp.CMD_SET_MOTOR_PWM and len(payload) == 2:
            self.motor_pwm = payload[0] | (payload[1] << 8)

    def _begin(self, mode: str) -> None:
        super()._begin(mode)
        self._first_capsule = mode != "standard"

    def _encode_revolution(self, deg: np.ndarray, mm: np.ndarray) -> list[bytes]:
        p = self.params
        if self._mode == "ultra":
            deg, mm = resample_nearest(deg, mm, p.express_samples)
            per = rp.SAMPLES_PER_ULTRA_CAPSULE
            packets = rp.encode_ultra_capsules(deg[::per] + ULTRA_SWEEP_AHEAD_DEG, self._first_capsule, mm,
                                               next_first_mm=mm[0])  # the next revolution's, alike
            self._first_capsule = False
        elif self._mode in ("express", "dense"):
            deg, mm = resample_nearest(deg, mm, p.express_samples)
            per, encode, top = CAPSULE_KINDS[self._mode]
            mm = np.clip(mm, 0, top)
            packets = []
            for k in range(0, p.express_samples, per):
                packets.append(encode(deg[k], self._first_capsule, mm[k : k + per]))
                self._first_capsule = False
        else:
            mm = np.clip(mm, 0, rp.MAX_DISTANCE_MM_STANDARD)
            packets = [rp.encode_node(k == 0, p.quality, deg[k], mm[k]) for k in range(len(deg))]
        return packets

    def _corrupt_packet(self, pkt: bytes) -> bytes:
        pkt = bytearray(pkt)
        if self._mode != "standard":
            pkt[10] ^= 0x5A  # payload change without a matching checksum
        else:
            pkt[1] &= 0xFE  # clear the angle check bit
        return bytes(pkt)


def _load_source(spec: str) -> RangeSource:
    """``room`` or ``package.module:factory`` (a callable returning a range source)."""
    if spec == "room":
        return synthetic_room()
    module, _, name = spec.partition(":")
    if not name:
        raise SystemExit(f"--range-source must be 'room' or 'module:factory', got {spec!r}")
    return getattr(importlib.import_module(module), name)()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="RPLIDAR emulator on a pseudo-terminal")
    ap.add_argument("--link", default="/tmp/antnav-rplidar", help="path of the port's symlink")
    ap.add_argument("--range-source", default="room", help="'room' or 'module:factory'")
    ap.add_argument("--rate", type=float, default=10.0, help="revolutions per second")
    ap.add_argument("--express-samples", type=int, default=640)
    ap.add_argument("--express-answer", choices=tuple(EXPRESS_ANSWERS), default="capsule",
                    help="express scans stream express (0x82), dense (0x85) or ultra (0x84) capsules")
    args = ap.parse_args(argv)
    params = RplidarEmulatorParams(scan_rate_hz=args.rate, express_samples=args.express_samples,
                                   express_answer=args.express_answer)
    emu = RplidarEmulator(params, _load_source(args.range_source), link=args.link)
    return emu.serve_forever("RPLIDAR emulator")


if __name__ == "__main__":
    raise SystemExit(main())
