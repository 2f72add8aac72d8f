"""A pseudo-terminal that plays the device end of a serial cable, with a stable path and unplugging.

The host side opens ``path`` with pyserial like a real port. ``path`` is a symbolic
link (like a udev rule's ``/dev/rplidar``) to the current pty slave, so that after
:meth:`unplug` and :meth:`plug` the host reopens the same name and reaches the new
pty. Unplugging closes both ends: the host's reads and writes fail with EIO and its
reopen fails until the link is back, as with a USB adapter pulled out.
"""
from __future__ import annotations

import errno
import os
import threading
import select
import tempfile
import time
import tty


class PtyPort:
    """Device end of a pty: non-blocking reads, buffered non-blocking writes."""

    def __init__(self, link: str | None = None, max_pending: int = 1 << 16) -> None:
        if link is None:
            self._tmpdir = tempfile.mkdtemp(prefix="antnav-pty-")
            link = os.path.join(self._tmpdir, "tty")
        else:
            self._tmpdir = None
        self.link = link
        self.max_pending = max_pending
        self._master: int | None = None
        self._slave: int | None = None
        self._pending = bytearray()
        self.bytes_dropped = 0  # output lost because the host did not read (a UART overrun)
        self.plug()

    @property
    def path(self) -> str:
        return self.link

    @property
    def plugged(self) -> bool:
        return self._master is not None

    def plug(self) -> None:
        """Create a fresh pty and point the link at it."""
        if self._master is not None:
            return
        master, slave = os.openpty()
        # Raw mode on the slave before the host opens it: no echo, no CR/LF mapping.
        tty.setraw(slave)
        os.set_blocking(master, False)
        self._master, self._slave = master, slave
        tmp = self.link + ".new"
        if os.path.lexists(tmp):
            os.unlink(tmp)
        os.symlink(os.ttyname(slave), tmp)
        os.replace(tmp, self.link)
        self._pending.clear()

    def unplug(self) -> None:
        """Remove the link and close both ends of the pty."""
        if os.path.lexists(self.link):
            os.unlink(self.link)
        for fd in (self._master, self._slave):
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._master = self._slave = None
        self._pending.clear()

    def close(self) -> None:
        self.unplug()
        if self._tmpdir is not None:
            try:
                os.rmdir(self._tmpdir)
            except OSError:
                pass

    def wait_readable(self, timeout: float) -> bool:
        """Wait up to ``timeout`` s for host bytes (sleeps the timeout while unplugged)."""
        fd = self._master
        if fd is None:
            time.sleep(max(timeout, 0.0))
            return False
        try:
            r, _, _ = select.select([fd], [], [], max(timeout, 0.0))
        except (OSError, ValueError):
            return False  # unplugged from another thread meanwhile
        return bool(r)

    def read(self) -> bytes:
        """Bytes the host wrote, b"" when none (or when unplugged)."""
        if self._master is None:
            return b""
        try:
            return os.read(self._master, 4096)
        except BlockingIOError:
            return b""
        except OSError as exc:
            # EIO: no host has the slave open (before the first open, or after it closed).
            if exc.errno == errno.EIO:
                return b""
            raise

    def write(self, data: bytes) -> None:
        """Queue bytes for the host and push as many as the pty takes now."""
        if self._master is None:
            return
        self._pending += data
        overflow = len(self._pending) - self.max_pending
        if overflow > 0:
            del self._pending[:overflow]
            self.bytes_dropped += overflow
        self.flush()

    def flush(self) -> None:
        while self._pending and self._master is not None:
            try:
                n = os.write(self._master, self._pending)
            except (BlockingIOError, InterruptedError):
                return
            except OSError as exc:
                if exc.errno == errno.EIO:
                    return
                raise
            del self._pending[:n]

    @property
    def pending(self) -> int:
        return len(self._pending)


class PtyDevice:
    """A device emulator behind a :class:`PtyPort`, served by one daemon thread.

    Subclasses set ``self.port`` (through ``__init__``) and implement ``_run``, which loops while
    ``self._running`` is set.
    """

    thread_name = "device-emulator"

    def __init__(self, port: "PtyPort") -> None:
        self.port = port
        self._running = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def path(self) -> str:
        return self.port.path

    def start(self):
        self._running.set()
        self._thread = threading.Thread(target=self._run, name=self.thread_name, daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._running.clear()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self.port.close()

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def _run(self) -> None:
        raise NotImplementedError

    def serve_forever(self, label: str) -> int:
        """Run as a program until Ctrl-C or SIGTERM (a launcher stopping it); the pty link is removed."""
        import signal
        import sys
        import time

        signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
        self.start()
        print(f"{label} on {self.path}", flush=True)
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass
        finally:
            self.stop()
        return 0
