"""`antnav launch PROFILE.yaml [--host robot|laptop|all]`: every service of a profile as its own process.

The launcher runs a Zenoh router (in this process, no separate binary) at the profile's router
endpoint; each service is started as a new program (never a fork of this process, which has a
session open) that connects to it in peer mode and listens on its own port, so services link
to each other directly. The launcher shows a live table (service, host, pid, alive, message
rates), restarts a service that dies (exponential backoff, reset after a stable run), and on
Ctrl-C or SIGTERM stops everything: SIGTERM, then SIGKILL after a grace period. Services also
stop by themselves if the launcher disappears (ANTNAV_PARENT_PID), so none is orphaned.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field

from antnav.messages import Health, MessageError
from antnav.services.runtime.config import ConfigError, ServiceConfig
from antnav.services.runtime.transport import ZenohTransport

from .check import check_profile
from .profile import Profile, ServiceEntry, parse_profile


@dataclass
class Child:
    entry: ServiceEntry
    argv: list[str]
    log_path: str
    proc: subprocess.Popen | None = None
    started: float = 0.0
    restarts: int = 0
    next_start: float = 0.0
    backoff: float = 0.0
    gave_up: bool = False
    exit_codes: list[int] = field(default_factory=list)


def service_argv(profile: Profile, entry: ServiceEntry) -> list[str]:
    target = entry.cls or entry.name
    argv = [sys.executable, "-m", "antnav.launch.registry", target,
            "--robot", profile.robot, "--mode", "peer", "--connect", profile.router,
            "--multicast", "on" if profile.multicast else "off", "--profile", profile.path]
    if profile.listen:
        argv += ["--listen", profile.listen]
    if profile.zenoh_config:
        argv += ["--config", profile.zenoh_config]
    return argv + list(entry.args)


class Launcher:
    def __init__(self, profile: Profile, host: str, log_dir: str, out=sys.stdout, table_period_s: float = 1.0):
        self.profile = profile
        self.host = host
        self.log_dir = log_dir
        self.out = out
        self.table_period_s = table_period_s
        self.children = [
            Child(e, service_argv(profile, e), os.path.join(log_dir, f"{e.name}.log"))
            for e in profile.for_host(host)
        ]
        self.alive: set[str] = set()
        self.health: dict[str, Health] = {}
        self._rates: dict[str, dict[str, float]] = {}
        self._stop = threading.Event()
        self._lock = threading.Lock()

    # ------------------------------------------------------------------ processes
    def _spawn(self, child: Child) -> None:
        env = dict(os.environ, ANTNAV_PARENT_PID=str(os.getpid()), PYTHONUNBUFFERED="1")
        log = open(child.log_path, "ab")
        try:
            child.proc = subprocess.Popen(child.argv, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                                          env=env, close_fds=True)
        finally:
            log.close()
        child.started = time.monotonic()

    def _supervise(self) -> None:
        policy = self.profile.restart
        now = time.monotonic()
        for child in self.children:
            proc = child.proc
            if proc is not None and proc.poll() is not None:
                child.exit_codes.append(proc.returncode)
                child.proc = None
                if now - child.started >= policy.stable_s:
                    child.backoff = 0.0
                if not (policy.enabled and child.entry.restart) or child.restarts >= policy.max_restarts:
                    child.gave_up = True
                    self._say(f"{child.entry.name} exited with {proc.returncode}; not restarting "
                              f"(log: {child.log_path})")
                    continue
                child.backoff = policy.backoff_s if child.backoff == 0 else min(child.backoff * 2, policy.max_backoff_s)
                child.next_start = now + child.backoff
                self._say(f"{child.entry.name} exited with {proc.returncode}; restarting in {child.backoff:.1f} s")
            if child.proc is None and not child.gave_up and now >= child.next_start:
                if child.started:
                    child.restarts += 1
                self._spawn(child)

    def stop_all(self, grace_s: float = 3.0) -> None:
        for child in self.children:
            if child.proc is not None and child.proc.poll() is None:
                child.proc.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + grace_s
        for child in self.children:
            if child.proc is None:
                continue
            try:
                child.proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                child.proc.kill()
                child.proc.wait(timeout=2.0)

    # ------------------------------------------------------------------ network view
    def _on_alive(self, key: str, alive: bool) -> None:
        name = key.rsplit("/", 1)[-1]
        with self._lock:
            (self.alive.add if alive else self.alive.discard)(name)

    def _poll_health(self, transport: ZenohTransport, dt: float) -> None:
        replies = transport.query(f"antnav/{self.profile.robot}/status/*", timeout_s=0.5)
        for key, payload in replies:
            try:
                h = Health.decode(payload)
            except MessageError:
                continue
            prev = self.health.get(h.service)
            if prev is not None and dt > 0:
                self._rates[h.service] = {
                    t: (n - prev.msgs_out.get(t, 0)) / dt for t, n in h.msgs_out.items()
                }
            self.health[h.service] = h

    def table(self) -> str:
        rows = [("service", "host", "pid", "alive", "restarts", "out (msg/s)", "in", "errors")]
        for child in self.children:
            name = child.entry.name
            h = self.health.get(name)
            rates = self._rates.get(name, {})
            out = " ".join(f"{t}:{r:.0f}" for t, r in sorted(rates.items())) or "-"
            ins = " ".join(f"{t}:{n}" for t, n in sorted(h.msgs_in.items())) if h else "-"
            errs = f"{h.decode_errors}/{h.stale_drops}" if h else "-"
            pid = str(child.proc.pid) if child.proc is not None else ("gave up" if child.gave_up else "-")
            rows.append((name, child.entry.host, pid, "yes" if name in self.alive else "no",
                         str(child.restarts), out, ins, errs))
        widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
        lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths)) for r in rows]
        return "\n".join(lines)

    def _say(self, text: str) -> None:
        print(f"[launch] {text}", file=self.out, flush=True)

    # ------------------------------------------------------------------ main loop
    def run(self, duration_s: float | None = None) -> int:
        cfg = ServiceConfig(service="launcher", robot=self.profile.robot, mode="router",
                            listen=(self.profile.router,), multicast=self.profile.multicast,
                            zenoh_config=self.profile.zenoh_config)
        tty = hasattr(self.out, "isatty") and self.out.isatty()
        with ZenohTransport(cfg) as transport:
            transport.watch_alive(f"antnav/{self.profile.robot}/alive/*", self._on_alive)
            self._say(f"robot {self.profile.robot}: {len(self.children)} services for host {self.host}; "
                      f"router {self.profile.router}; logs in {self.log_dir}")
            t_end = None if duration_s is None else time.monotonic() + duration_s
            last_table = time.monotonic()
            try:
                while not self._stop.is_set():
                    self._supervise()
                    now = time.monotonic()
                    if t_end is not None and now >= t_end:
                        break
                    if self.table_period_s > 0 and now - last_table >= self.table_period_s:
                        self._poll_health(transport, now - last_table)
                        last_table = now
                        text = self.table()
                        print(("\x1b[H\x1b[2J" if tty else "") + text + ("" if tty else "\n"), file=self.out, flush=True)
                    self._stop.wait(0.1)
            finally:
                self._say("stopping every service")
                self.stop_all()
        return 0

    def stop(self) -> None:
        self._stop.set()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="antnav launch", description=__doc__.split("\n\n")[0])
    parser.add_argument("profile", help="launch profile (YAML), e.g. deploy/demo.yaml")
    parser.add_argument("--host", default="all", choices=("robot", "laptop", "all"))
    parser.add_argument("--log-dir", default=None, help="where each service's output goes (default: a temp dir)")
    parser.add_argument("--table-period", type=float, default=1.0, help="seconds between table refreshes (0: none)")
    parser.add_argument("--duration", type=float, default=None, help="stop after this many seconds")
    parser.add_argument("--dry-run", action="store_true", help="print the commands and exit")
    args = parser.parse_args(argv)
    try:
        profile = parse_profile(args.profile)
        check_profile(profile, args.host)  # everything checked before anything starts
    except ConfigError as exc:
        print(f"antnav launch: {exc}", file=sys.stderr)
        return 2
    log_dir = args.log_dir or tempfile.mkdtemp(prefix="antnav-launch-")
    os.makedirs(log_dir, exist_ok=True)
    launcher = Launcher(profile, args.host, log_dir, table_period_s=args.table_period)
    if args.dry_run:
        for child in launcher.children:
            print(json.dumps(child.argv))
        return 0

    def on_signal(_sig, _frame):
        launcher.stop()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    return launcher.run(duration_s=args.duration)


if __name__ == "__main__":
    sys.exit(main())
