"""An RPLIDAR on a pseudo-terminal: answers the host's requests and streams scans in real time.

Commands answered: stop, reset, scan, force scan, express scan, get-info,
get-health, get-sample-rate, set motor PWM. While scanning, it streams one
revolution per ``1 / scan_rate_hz`` seconds, spread evenly over that period, from
a ``range_source() -> (angles_ccw_rad, ranges_m)`` (the simulated world plugs in
here; the default is :func:`synthetic_room`). Standard scans send the source's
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
that was unplugged lost power: it comes back idle, not scanning.

Run as a program: ``python -m antnav.services.sim.emulators.rplidar_emulator --link /tmp/rplidar``.
"""
from __future__ import annotations

import argparse
import importlib
import queue
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from antnav.services.sim.emulators.pty_port import PtyDevice, PtyPort
from antnav.services.common.protocols import rplidar as rp

RangeSource = Callable[[], tuple[np.ndarray, np.ndarray]]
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


def synthetic_room(
    n_beams: int = 360,
    size: tuple[float, float] = (6.0, 4.0),
    sensor_xy: tuple[float, float] = (-1.0, 0.5),
    pillar: tuple[float, float, float] = (1.0, -0.5, 0.3),
    max_range_m: float = 12.0,
) -> RangeSource:
    """A fixed room: a rectangle centred on the origin with one round pillar, seen from ``sensor_xy``.

    Returns ranges to the nearest wall or pillar along ``n_beams`` CCW beams from
    -pi (exclusive) to pi; beyond ``max_range_m`` is no return (inf).
    """
    angles = -np.pi + (np.arange(n_beams) + 1) * (2.0 * np.pi / n_beams)
    dx, dy = np.cos(angles), np.sin(angles)
    sx, sy = sensor_xy
    hx, hy = size[0] / 2.0, size[1] / 2.0
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(dx > 0, (hx - sx) / dx, np.where(dx < 0, (-hx - sx) / dx, np.inf))
        ty = np.where(dy > 0, (hy - sy) / dy, np.where(dy < 0, (-hy - sy) / dy, np.inf))
    r = np.minimum(tx, ty)
    cx, cy, rad = pillar
    # Ray-circle: |s + t d - c|^2 = rad^2, nearest positive root.
    ox, oy = sx - cx, sy - cy
    b = ox * dx + oy * dy
    disc = b * b - (ox * ox + oy * oy - rad * rad)
    t_hit = np.where(disc >= 0, -b - np.sqrt(np.maximum(disc, 0.0)), np.inf)
    r = np.where((t_hit > 0) & (t_hit < r), t_hit, r)
    r = np.where(r > max_range_m, np.inf, r).astype(np.float32)
    angles = angles.astype(np.float32)

    def source() -> tuple[np.ndarray, np.ndarray]:
        return angles, r

    return source


def to_device_units(angles_ccw: np.ndarray, ranges_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """CCW radians and metres -> clockwise degrees in [0, 360) sorted along the sweep, and mm (0 = none)."""
    cw = np.mod(-np.rad2deg(np.asarray(angles_ccw, dtype=np.float64)), 360.0)
    r = np.asarray(ranges_m, dtype=np.float64)
    mm = np.where(np.isfinite(r) & (r > 0), r * 1000.0, 0.0)
    order = np.argsort(cw, kind="stable")
    return cw[order], mm[order]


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


class LidarFaults:
    """Faults a test can inject into a LiDAR emulator's stream; its device loop applies them in order
    from ``self._actions`` (a queue), between packets."""

    def inject_garbage(self, data: bytes) -> None:
        """Write these bytes into the stream between two packets."""
        self._actions.put(("garbage", bytes(data)))

    def corrupt_next(self, count: int = 1) -> None:
        """Damage the next ``count`` packets (express: checksum; standard: check bits)."""
        self._actions.put(("corrupt", count))

    def send_partial(self, count: int = 1) -> None:
        """Send only the first half of each of the next ``count`` packets."""
        self._actions.put(("partial", count))

    def unplug(self, down_s: float = 0.5) -> None:
        """Pull the cable: the pty disappears now and a new one appears after ``down_s`` seconds."""
        self._actions.put(("unplug", down_s))

    def _forget_link(self) -> None:
        """What the device loses when its cable is pulled (scanning state, half-read requests)."""
        raise NotImplementedError

    def _apply_actions(self) -> None:
        """Apply the queued faults, in order (called by the device loop between packets)."""
        while True:
            try:
                kind, arg = self._actions.get_nowait()
            except queue.Empty:
                return
            if kind == "garbage":
                self.port.write(arg)
            elif kind == "corrupt":
                self._corrupt += arg
            elif kind == "partial":
                self._partial += arg
            elif kind == "unplug":
                self.port.unplug()
                self._forget_link()
                self._replug_at = self._clock() + int(arg * 1e9)


class RplidarEmulator(PtyDevice, LidarFaults):
    """The emulated device; :meth:`start` runs it in a daemon thread, :meth:`stop` ends it."""

    thread_name = "rplidar-emulator"

    def __init__(
        self,
        params: RplidarEmulatorParams = RplidarEmulatorParams(),
        range_source: RangeSource | None = None,
        link: str | None = None,
        clock: Callable[[], int] = time.monotonic_ns,
    ) -> None:
        self.params = params
        self.range_source = range_source or synthetic_room()
        super().__init__(PtyPort(link, max_pending=params.max_pending))
        self._clock = clock
        self._requests = rp.RequestParser()
        self._actions: queue.Queue = queue.Queue()
        self._mode: str | None = None  # None (idle), "standard", "express" or "dense"
        self._packets: list[bytes] = []
        self._packet_times: list[int] = []
        self._next_packet = 0
        self._t_rev = 0
        self._first_capsule = False
        self._corrupt = 0
        self._partial = 0
        self._replug_at: int | None = None
        self.motor_pwm = 0
        self.revolutions_sent = 0
        self.commands: list[int] = []  # command bytes received, in order


    @property
    def scanning(self) -> str | None:
        return self._mode

    # -- control from other threads -----------------------------------------------------

    # -- device loop --------------------------------------------------------------------
    def _run(self) -> None:
        while self._running.is_set():
            self._apply_actions()
            now = self._clock()
            if self._replug_at is not None:
                if now >= self._replug_at:
                    self._replug_at = None
                    self.port.plug()
                else:
                    time.sleep(0.005)
                    continue
            wait = 0.005
            if self._mode is not None and self._next_packet < len(self._packet_times):
                wait = min(wait, max(0.0, (self._packet_times[self._next_packet] - now) / 1e9))
            if self.port.wait_readable(wait):
                data = self.port.read()
                for cmd, payload in self._requests.feed(data):
                    self._handle(cmd, payload)
            self._stream(self._clock())
            self.port.flush()

    def _forget_link(self) -> None:
        self._mode = None
        self._requests = rp.RequestParser()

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
        self._mode = mode
        self._first_capsule = mode != "standard"
        self._packets = []
        self._packet_times = []
        self._next_packet = 0
        self._t_rev = self._clock()

    def _next_revolution(self) -> None:
        """Encode the source's next revolution into packets with their send times."""
        angles, ranges = self.range_source()
        if len(angles) == 0 or len(angles) != len(ranges):
            raise ValueError(f"range source gave {len(angles)} angles and {len(ranges)} ranges")
        deg, mm = to_device_units(angles, ranges)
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
        period = int(1e9 / p.scan_rate_hz)
        n = len(packets)
        self._packets = packets
        self._packet_times = [self._t_rev + (k * period) // n for k in range(n)]
        self._t_rev += period
        self._next_packet = 0
        self.revolutions_sent += 1

    def _stream(self, now: int) -> None:
        if self._mode is None or not self.port.plugged:
            return
        while True:
            if self._next_packet >= len(self._packets):
                self._next_revolution()
            if self._packet_times[self._next_packet] > now:
                return
            pkt = self._packets[self._next_packet]
            self._next_packet += 1
            if self._corrupt > 0:
                self._corrupt -= 1
                pkt = bytearray(pkt)
                if self._mode != "standard":
                    pkt[10] ^= 0x5A  # payload change without a matching checksum
                else:
                    pkt[1] &= 0xFE  # clear the angle check bit
                pkt = bytes(pkt)
            if self._partial > 0:
                self._partial -= 1
                pkt = pkt[: len(pkt) // 2]
            self.port.write(pkt)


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
