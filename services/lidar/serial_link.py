"""Serial plumbing shared by the RPLIDAR and YDLIDAR backends: open, reconnect, request/reply.

A disappearing port (``SerialException``, ``OSError``, the device file gone) closes
the link, counts a disconnect and raises :class:`LidarDisconnected` once; the next
``read_scan`` calls try to reopen it with exponential backoff (counting each
successful reopen in ``reconnects``) and re-issue the scan start, so the service
sees one clear error and then scans again. The clock and the sleep are injected.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
import serial

from antnav.services.common.serial_port import LINK_ERRORS, SerialDriver, SerialFactory, check_port
from antnav.services.lidar.backends import (
    LidarDisconnected,
    LidarError,
    LidarProtocolError,
    LidarTimeout,
    RawScan,
    raw_scan_from_device,
)

SYNC_A5 = 0xA5
SYNC_5A = 0x5A


@dataclass(frozen=True)
class SerialParams:
    """Port settings and the reconnect policy shared by the serial LiDAR backends."""

    port: str  # a device path or any pyserial URL (a pty path works)
    baudrate: int = 115200
    read_chunk: int = 4096  # most bytes taken per read
    poll_s: float = 0.02  # serial read timeout: how long one read waits for bytes
    reply_timeout_s: float = 1.0  # wait for a response descriptor / payload
    settle_s: float = 0.01  # after "stop", let the device drain before flushing
    backoff_initial_s: float = 0.1
    backoff_max_s: float = 2.0

    def __post_init__(self) -> None:
        check_port(self.port, self.baudrate)
        for name in ("poll_s", "reply_timeout_s", "backoff_initial_s", "backoff_max_s"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        if self.settle_s < 0:
            raise ValueError(f"settle_s must be >= 0, got {self.settle_s}")
        if self.backoff_max_s < self.backoff_initial_s:
            raise ValueError("backoff_max_s must be >= backoff_initial_s")
        if self.read_chunk < 1:
            raise ValueError(f"read_chunk must be >= 1, got {self.read_chunk}")


class SerialLidarLink(SerialDriver):
    """Base class: subclasses implement ``_start_device`` and ``_levels``, and name their stream
    parser with ``_use_parser``."""

    def __init__(
        self,
        params: SerialParams,
        clock: Callable[[], int] = time.monotonic_ns,
        sleep: Callable[[float], None] = time.sleep,
        serial_factory: SerialFactory = serial.serial_for_url,
    ) -> None:
        super().__init__(params, clock, sleep, serial_factory)
        self._next_attempt_ns = 0
        self._backoff_s = params.backoff_initial_s
        self._pending: list[RawScan] = []
        self.health: dict[str, int] = {
            "bytes_discarded": 0,
            "checksum_errors": 0,
            "resyncs": 0,
            "reconnects": 0,
            "reconnect_failures": 0,
            "disconnects": 0,
            "timeouts": 0,
            "revolutions": 0,
            "stale_dropped": 0,
        }

    # -- subclass hooks -------------------------------------------------------------
    def _start_device(self) -> None:
        """Query / configure the device and start its scan on the freshly opened port."""
        raise NotImplementedError

    @staticmethod
    def _levels(rev) -> np.ndarray:
        """A parsed revolution's per-sample quality or intensity (``RawScan.intensities``)."""
        raise NotImplementedError

    def _stop_device(self) -> None:
        """Stop the scan before closing (best effort)."""

    # -- parsing --------------------------------------------------------------------
    def _use_parser(self, parser, counted: tuple[str, ...]) -> None:
        """Parse the device's bytes with ``parser`` (``feed(data, stamp_ns)`` -> revolutions, and
        ``counters``), adding its counters named in ``counted`` to ``health``."""
        self._parser = parser
        self._counted = dict.fromkeys(counted, 0)

    def _parse(self, data: bytes, stamp_ns: int) -> list[RawScan]:
        revs = self._parser.feed(data, stamp_ns)
        for key in self._counted:
            now = self._parser.counters[key]
            self.health[key] += now - self._counted[key]
            self._counted[key] = now
        return [
            raw_scan_from_device(r.angle_deg, r.distance_mm, self._levels(r), r.t_start_ns, r.t_end_ns)
            for r in revs
        ]

    # -- lifecycle ------------------------------------------------------------------
    def open(self) -> None:
        """Open the port and start scanning; raises LidarDisconnected when the port cannot be opened."""
        self._opened = True
        self._connect()

    def close(self) -> None:
        self._opened = False
        if self._ser is not None:
            try:
                self._stop_device()
            except LINK_ERRORS:
                pass
        self._drop_port()

    def _connect(self) -> None:
        self._open_port(self.params.poll_s, LidarDisconnected, setup=self._start_device)
        self._backoff_s = self.params.backoff_initial_s

    def _lost(self, exc: BaseException) -> LidarDisconnected:
        self._drop_port()
        self.health["disconnects"] += 1
        self._next_attempt_ns = self._clock() + int(self._backoff_s * 1e9)
        return LidarDisconnected(f"lost {self.params.port}: {exc}")

    def _try_reconnect(self, deadline_ns: int) -> None:
        """Wait for the next backoff slot (within the deadline) and try to reopen the port once."""
        now = self._clock()
        if self._next_attempt_ns > now:
            wait_ns = min(self._next_attempt_ns, deadline_ns) - now
            if wait_ns > 0:
                self._sleep(wait_ns / 1e9)
            if self._clock() < self._next_attempt_ns:
                raise LidarDisconnected(f"{self.params.port} disconnected; next reopen attempt pending")
        try:
            self._connect()
        except LidarError:
            self.health["reconnect_failures"] += 1
            self._backoff_s = min(self._backoff_s * 2.0, self.params.backoff_max_s)
            self._next_attempt_ns = self._clock() + int(self._backoff_s * 1e9)
            raise
        self.health["reconnects"] += 1

    # -- reading --------------------------------------------------------------------
    def read_scan(self, timeout: float) -> RawScan | None:
        """The newest complete revolution, or None after ``timeout`` seconds without one.

        Raises LidarDisconnected when the port is lost (once per loss) or, while it
        stays lost, when the reopen attempt in this call fails.
        """
        if not self._opened:
            raise LidarDisconnected("backend not opened")
        deadline = self._clock() + int(timeout * 1e9)
        if self._ser is None:
            self._try_reconnect(deadline)
        while not self._pending:
            if self._clock() >= deadline:
                self.health["timeouts"] += 1
                return None
            try:
                # Take what is buffered; when nothing is, wait up to poll_s for one byte.
                waiting = self._ser.in_waiting
                data = self._ser.read(min(waiting, self.params.read_chunk) if waiting else 1)
            except LINK_ERRORS as exc:
                raise self._lost(exc) from exc
            if data:
                self._pending.extend(self._parse(data, self._clock()))
        self.health["revolutions"] += 1
        if len(self._pending) > 1:
            # A caller that fell behind gets the freshest revolution, not a backlog.
            self.health["stale_dropped"] += len(self._pending) - 1
            del self._pending[:-1]
        return self._pending.pop()

    # -- request / reply helpers for subclasses ------------------------------------------
    def _write(self, data: bytes) -> None:
        self._ser.write(data)
        self._ser.flush()

    def _drain(self) -> None:
        """Let a just-stopped device fall silent, then drop whatever it sent."""
        if self.params.settle_s > 0:
            self._sleep(self.params.settle_s)
        self._ser.reset_input_buffer()

    def _read_exact(self, n: int, deadline_ns: int, what: str) -> bytes:
        out = bytearray()
        while len(out) < n:
            if self._clock() >= deadline_ns:
                raise LidarTimeout(f"{what}: got {len(out)} of {n} bytes before the reply timeout")
            out += self._ser.read(n - len(out))
        return bytes(out)

    def _read_descriptor(self, what: str) -> bytes:
        """Read up to and including a 7-byte ``A5 5A`` response descriptor, skipping junk before it."""
        deadline = self._clock() + int(self.params.reply_timeout_s * 1e9)
        prev = -1
        skipped = 0
        while True:
            b = self._read_exact(1, deadline, what)[0]
            if prev == SYNC_A5 and b == SYNC_5A:
                break
            if prev >= 0:
                skipped += 1
            prev = b
        if skipped:
            self.health["bytes_discarded"] += skipped
            self.health["resyncs"] += 1
        return bytes([SYNC_A5, SYNC_5A]) + self._read_exact(5, deadline, what)

    def _expect(self, descriptor: bytes, what: str) -> None:
        got = self._read_descriptor(what)
        if got != descriptor:
            raise LidarProtocolError(f"{what}: expected descriptor {descriptor.hex(' ')}, got {got.hex(' ')}")
