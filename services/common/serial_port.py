"""A device driver's serial port, shared by the drivers on pyserial (the lidar and motor backends).

:class:`SerialDriver` holds the port (``None`` while closed or lost), the injected clock, sleep
and port factory, opens the port with one clear error when it cannot, and closes it quietly
(a pulled cable makes even ``close`` fail). What a driver does on the open port, and what it
counts, stays the driver's.
"""
from __future__ import annotations

import time
from typing import Callable

import serial

SerialFactory = Callable[..., "serial.SerialBase"]
try:
    from termios import error as _TermiosError  # tcdrain on a vanished pty raises this, not OSError
except ImportError:  # not a POSIX system
    _TermiosError = OSError
# what a port raises when its device is gone or was never there
LINK_ERRORS = (serial.SerialException, OSError, _TermiosError)


def check_port(port: str, baudrate: int) -> None:
    """Refuse an empty port name and a baud rate that is not positive (ValueError)."""
    if not port:
        raise ValueError("port must be a device path or a pyserial URL")
    if baudrate <= 0:
        raise ValueError(f"baudrate must be positive, got {baudrate}")


class SerialDriver:
    """Base of a driver on one serial port; ``params`` has at least ``port`` and ``baudrate``."""

    def __init__(
        self,
        params,
        clock: Callable[[], int] = time.monotonic_ns,
        sleep: Callable[[float], None] = time.sleep,
        serial_factory: SerialFactory = serial.serial_for_url,
    ) -> None:
        self.params = params
        self._clock = clock
        self._sleep = sleep
        self._factory = serial_factory
        self._ser = None
        self._opened = False  # open() was called and close() not yet

    def _open_port(self, timeout: float, error: type[Exception], setup: Callable[[], None] | None = None) -> None:
        """Open the port with this read timeout and run ``setup`` on it. A link error in either
        raises ``error("cannot open ...")``; any error leaves the port closed."""
        port = self.params.port
        try:
            self._ser = self._factory(port, baudrate=self.params.baudrate, timeout=timeout)
            if setup is not None:
                setup()
        except LINK_ERRORS as exc:
            self._drop_port()
            raise error(f"cannot open {port}: {exc}") from exc
        except Exception:
            self._drop_port()
            raise

    def _drop_port(self) -> None:
        """Close the port, quietly (it may be gone already), and forget it."""
        if self._ser is not None:
            try:
                self._ser.close()
            except LINK_ERRORS:
                pass
        self._ser = None
