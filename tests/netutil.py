"""Helpers for tests that run services as separate processes over Zenoh on 127.0.0.1, and that
install packages into temporary environments."""
from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time

from antnav.services.runtime.config import ServiceConfig
from antnav.services.runtime.transport import ZenohTransport


def free_port() -> int:
    with contextlib.closing(socket.socket(socket.AF_INET, socket.SOCK_STREAM)) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def endpoint(port: int) -> str:
    return f"tcp/127.0.0.1:{port}"


def router(port: int, robot: str = "test") -> ZenohTransport:
    """A Zenoh router session on 127.0.0.1:port, multicast scouting off (the test's view of the network)."""
    return ZenohTransport(ServiceConfig(service="test", robot=robot, mode="router", listen=(endpoint(port),),
                                        multicast=False))


def service_cmd(name: str, port: int, robot: str = "test", *extra: str) -> list[str]:
    return [sys.executable, "-m", "antnav.launch.registry", name, "--robot", robot, "--mode", "peer",
            "--connect", endpoint(port), "--listen", "tcp/127.0.0.1:0", "--multicast", "off", *extra]


def spawn(cmd: list[str], log_path: str | None = None, **kw) -> subprocess.Popen:
    out = open(log_path, "ab") if log_path else subprocess.DEVNULL
    try:
        return subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT, **kw)
    finally:
        if log_path:
            out.close()


def stop(proc: subprocess.Popen, timeout: float = 5.0) -> int:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)
    return proc.returncode


def wait_for(predicate, timeout: float, period: float = 0.05):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(period)
    return predicate()


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie still answers kill(0); read its state
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


def health_of(port: int, robot: str, service: str):
    """The service's Health report over a client session to 127.0.0.1:port (None if it does not answer)."""
    from antnav.messages import Health, MessageError

    cfg = ServiceConfig(service="test-query", robot=robot, mode="client", connect=(endpoint(port),), multicast=False)
    with ZenohTransport(cfg) as net:
        for _key, payload in net.query(f"antnav/{robot}/status/{service}", timeout_s=2.0):
            try:
                return Health.decode(payload)
            except MessageError:
                return None
    return None


def wait_received(port: int, robot: str, count: int, timeout: float = 120.0) -> bool:
    """Poll the recorder's Health until it has received `count` messages (or the deadline passes)."""
    def enough():
        health = health_of(port, robot, "recorder")
        return health is not None and int(health.extra.get("received", 0)) >= count

    return bool(wait_for(enough, timeout, period=0.2))


def client_of_launcher(port: int, robot: str = "test", timeout: float = 30.0) -> ZenohTransport:
    """A client session to a launcher's router on 127.0.0.1:port, once it listens (a launcher takes a
    while to start on a loaded host)."""
    cfg = ServiceConfig(service="probe", robot=robot, mode="client", connect=(endpoint(port),), multicast=False)

    def attempt():
        try:
            return ZenohTransport(cfg)
        except Exception:
            return None

    net = wait_for(attempt, timeout=timeout, period=0.2)
    assert net is not None, f"no launcher router on port {port} within {timeout} s"
    return net


def antnav_sim(tmp_path, *args, timeout=400):
    """Run `antnav sim ... --json` as a user would; returns (exit code, summary). Its working folder
    (profile and logs, kept for the user after a run) goes under tmp_path, not the system's /tmp."""
    cmd = [sys.executable, "-m", "antnav.cli", "sim", "--json", "--quiet", *args]
    out = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=timeout,
                         env=dict(os.environ, TMPDIR=str(tmp_path)))
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("{")]
    assert lines, f"no JSON summary; stdout={out.stdout!r} stderr={out.stderr[-3000:]!r}"
    return out.returncode, json.loads(lines[-1])


def build_backend_here() -> bool:
    """setuptools >= 68 and wheel importable (the test extras install them): a package builds
    without an isolated build environment, so nothing is fetched from the package index."""
    try:
        import setuptools
        import wheel  # noqa: F401
    except ImportError:
        return False
    return int(setuptools.__version__.split(".")[0]) >= 68


def pip_install(*args: str, into=None) -> list[str]:
    """The command that installs with this interpreter's pip (into the environment of the
    interpreter ``into`` when given: a venv made without pip of its own), quietly, with no
    dependencies and, where the build backend is here, without build isolation."""
    cmd = [sys.executable, "-m", "pip"] + (["--python", str(into)] if into else [])
    cmd += ["install", "--no-deps", "--no-input", "--quiet"]
    if build_backend_here():
        cmd.append("--no-build-isolation")
    return cmd + list(args)
