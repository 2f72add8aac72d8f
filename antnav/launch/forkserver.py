"""Services started warm, from a fork server.

A service started as a new program spends 1.5-2 s of CPU before it can handle its first input:
the interpreter, numpy, numba and the numba cache of its kernels, nearly all of it the same in
every service. After a crash the robot's pipeline is down for that long, and a laptop starting
eight services pays it eight times. So the launcher starts its services from a fork server
(`multiprocessing`'s "forkserver" context): a fresh interpreter, started once per launcher
process, that imports every registered service and loads the stages' compiled kernels
(`Service.prepare`), then forks one child per start. A child is a copy of that prepared process,
never of the launcher (which has a Zenoh session open): it opens its own session, as a program
started from scratch would. The code a child runs is the code the fork server imported: after
editing antnav, restart the launcher.

A child's output goes to its log file, its environment and working directory are the
launcher's at the time of the start, and `/proc/PID/comm` names it (`ps -o pid,comm`,
`top`: "planner").
"""
from __future__ import annotations

import multiprocessing
import os
import signal
import subprocess
import sys
import threading

PROGRAM = [sys.executable, "-m", "antnav.launch.registry"]  # how a service runs as a program of its own
PRELOAD = ["antnav.launch.forkserver_preload"]

_context = multiprocessing.get_context("forkserver")
_context.set_forkserver_preload(PRELOAD)


def warm_up() -> None:
    """Start the fork server now (it prepares itself in the background), so that the first
    service start does not wait for all of it."""
    from multiprocessing import forkserver

    forkserver.ensure_running()


class ServiceProcess:
    """A service started from the fork server, with the part of `subprocess.Popen` the launcher
    and the tests use: pid, returncode, poll, wait, send_signal, kill. One thread waits for the
    exit (multiprocessing's exit status may be read by one reader only)."""

    def __init__(self, args: list[str], log_path: str, env: dict[str, str]):
        self.args = PROGRAM + list(args)
        self._process = _context.Process(target=_child, args=(list(args), log_path, env, os.getcwd()),
                                         name=f"antnav-{args[0] if args else 'service'}", daemon=True)
        self._process.start()
        self.pid = self._process.pid
        self.returncode: int | None = None
        self._exited = threading.Event()
        threading.Thread(target=self._reap, name=f"reap-{self.pid}", daemon=True).start()

    def _reap(self) -> None:
        self._process.join()
        self.returncode = self._process.exitcode
        self._exited.set()

    def poll(self) -> int | None:
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        if not self._exited.wait(timeout):
            raise subprocess.TimeoutExpired(self.args, timeout)
        return self.returncode

    def send_signal(self, sig: int) -> None:
        if self.returncode is None:
            try:
                os.kill(self.pid, sig)
            except ProcessLookupError:  # exited a moment ago; the reaper is about to say so
                pass

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)


def _child(args: list[str], log_path: str, env: dict[str, str], cwd: str) -> None:
    """In the forked child: become the service program (`python -m antnav.launch.registry ARGS`)."""
    fd = os.open(log_path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)
    for stream in (sys.stdout, sys.stderr):  # a line reaches the log at once, as with PYTHONUNBUFFERED
        if stream is not None:
            stream.reconfigure(line_buffering=True)
    os.environ.clear()
    os.environ.update(env)
    os.chdir(cwd)
    try:
        with open("/proc/self/comm", "w") as comm:
            comm.write((args[0] if args else "service")[:15])
    except OSError:  # not Linux
        pass
    from antnav.launch import registry

    sys.argv = [registry.__file__] + list(args)
    registry.program_main(args)
