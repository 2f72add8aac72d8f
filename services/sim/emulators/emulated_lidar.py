"""What the emulated LiDARs share: a spinning device on a pty that streams paced revolutions.

:class:`EmulatedLidar` holds the device loop (host requests, the unplug/replug of the cable),
the packet schedule (one revolution's packets spread evenly over ``1 / scan_rate_hz``) and the
faults a test injects (garbage, corrupt or half packets, unplugging). Each device adds only its
protocol: how it parses requests and answers them (:meth:`EmulatedLidar._receive`), how a
revolution is encoded (:meth:`EmulatedLidar._encode_revolution`) and how a packet is corrupted
(:meth:`EmulatedLidar._corrupt_packet`).

The range source is ``range_source() -> (angles_ccw_rad, ranges_m)``; the simulated world plugs
in there, and the default is :func:`synthetic_room`.
"""
from __future__ import annotations

import queue
import time
from typing import Callable

import numpy as np

from antnav.services.sim.emulators.pty_port import PtyDevice, PtyPort

RangeSource = Callable[[], tuple[np.ndarray, np.ndarray]]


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


class EmulatedLidar(PtyDevice):
    """Base of the LiDAR emulators; :meth:`start` runs the device loop in a daemon thread.

    ``params`` needs ``scan_rate_hz`` and ``max_pending``. A subclass names its ``Params``, may
    set :attr:`poll_s`, and implements the protocol hooks; it starts streaming with
    :meth:`_begin` and stops by setting ``self._mode = None``.
    """

    Params: type  # the device's parameters (a frozen dataclass); Params() when none are given
    poll_s = 0.005  # longest wait for host bytes in one turn of the device loop

    def __init__(
        self,
        params=None,
        range_source: RangeSource | None = None,
        link: str | None = None,
        clock: Callable[[], int] = time.monotonic_ns,
    ) -> None:
        self.params = params if params is not None else self.Params()
        self.range_source = range_source or synthetic_room()
        super().__init__(PtyPort(link, max_pending=self.params.max_pending))
        self._clock = clock
        self._actions: queue.Queue = queue.Queue()
        self._requests = self._request_parser()
        self._mode: str | None = None  # what the device streams; None while idle
        self._packets: list[bytes] = []
        self._packet_times: list[int] = []
        self._next_packet = 0
        self._t_rev = 0
        self._corrupt = 0
        self._partial = 0
        self._replug_at: int | None = None
        self.revolutions_sent = 0
        self.commands: list = []  # the requests received, in order

    @property
    def scanning(self) -> str | None:
        """What the device streams now (its scan mode), None while idle."""
        return self._mode

    # -- protocol hooks -----------------------------------------------------------------
    def _request_parser(self):
        """A fresh parser of the host's requests, in ``self._requests`` (at start, and after an
        unplug: half-read requests are lost)."""
        raise NotImplementedError

    def _receive(self, data: bytes) -> None:
        """Take bytes the host wrote: parse its requests and answer them."""
        raise NotImplementedError

    def _encode_revolution(self, angle_deg: np.ndarray, distance_mm: np.ndarray) -> list[bytes]:
        """One revolution (clockwise degrees sorted along the sweep, mm) as the packets to send."""
        raise NotImplementedError

    def _corrupt_packet(self, pkt: bytes) -> bytes:
        """The packet damaged so that its check fails."""
        raise NotImplementedError

    def _forget_link(self) -> None:
        """What the device loses when its cable is pulled: it comes back idle, requests half read
        are gone."""
        self._mode = None
        self._requests = self._request_parser()

    # -- faults, from other threads -------------------------------------------------------
    def inject_garbage(self, data: bytes) -> None:
        """Write these bytes into the stream between two packets."""
        self._actions.put(("garbage", bytes(data)))

    def corrupt_next(self, count: int = 1) -> None:
        """Damage the next ``count`` packets (their checksum or check bits fail)."""
        self._actions.put(("corrupt", count))

    def send_partial(self, count: int = 1) -> None:
        """Send only the first half of each of the next ``count`` packets."""
        self._actions.put(("partial", count))

    def unplug(self, down_s: float = 0.5) -> None:
        """Pull the cable: the pty disappears now and a new one appears after ``down_s`` seconds."""
        self._actions.put(("unplug", down_s))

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
            wait = self.poll_s
            if self._mode is not None and self._next_packet < len(self._packet_times):
                wait = min(wait, max(0.0, (self._packet_times[self._next_packet] - now) / 1e9))
            if self.port.wait_readable(wait):
                self._receive(self.port.read())
            self._stream(self._clock())
            self.port.flush()

    def _begin(self, mode: str) -> None:
        """Start streaming in this mode, the first revolution from now."""
        self._mode = mode
        self._packets = []
        self._packet_times = []
        self._next_packet = 0
        self._t_rev = self._clock()

    def _next_revolution(self) -> None:
        """Encode the source's next revolution into packets with their send times."""
        angles, ranges = self.range_source()
        if len(angles) == 0 or len(angles) != len(ranges):
            raise ValueError(f"range source gave {len(angles)} angles and {len(ranges)} ranges")
        packets = self._encode_revolution(*to_device_units(angles, ranges))
        period = int(1e9 / self.params.scan_rate_hz)
        n = len(packets)
        self._packets = packets
        self._packet_times = [self._t_rev + (k * period) // n for k in range(n)]
        self._t_rev += period
        self._next_packet = 0
        self.revolutions_sent += 1

    def _stream(self, now: int) -> None:
        """Send the packets that are due, with the faults asked for."""
        if self._mode is None or not self.port.plugged:
            return
        while True:
            if self._next_packet >= len(self._packets):
                self._next_revolution()
            if self._packet_times[self._next_packet] > now:
                return
            pkt = self._packets[self._next_packet]
            self._next_packet += 1
            # one fault per packet: a corrupt packet cut in half would never reach its check (the
            # reader resyncs on the cut first), so a corruption asked for with a cut would be lost
            if self._corrupt > 0:
                self._corrupt -= 1
                pkt = self._corrupt_packet(pkt)
            elif self._partial > 0:
                self._partial -= 1
                pkt = pkt[: len(pkt) // 2]
            self.port.write(pkt)
