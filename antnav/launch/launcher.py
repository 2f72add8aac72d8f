"""`antnav launch PROFILE [--host robot|laptop|all] [--set KEY=VALUE ...] [--insecure]`: every service of a
profile as its own process.

The launcher runs this host's Zenoh router in its own process (no separate binary) on the profile's
loopback endpoint (`zenoh.router`); each service is a fork of the launcher's fork server (a fresh
interpreter with the stages' kernels loaded, never a fork of this process, which has a session open:
antnav/launch/forkserver.py) that connects to it in peer mode and listens on loopback only, so the
services of a host link to each other directly and nothing of them faces the network. On
the robot the router also listens on `zenoh.network` (TLS with mutual authentication and the
profile's access control, see antnav/launch/network.py); on a laptop it links to the robot's
router at `zenoh.robot_endpoint` and reconnects by itself after a loss of the link.

PROFILE is a YAML file or the name of a shipped profile (demo, robot, robot-ydlidar, sim); `--set`
overrides a value by its dotted path (`--set services.lidar.params.port=/dev/ttyUSB1`).

The launcher shows a live table (service, host, pid, alive, message rates), restarts a service
that dies (exponential backoff, reset after a stable run), answers `antnav status` for itself
(`antnav/<robot>/status/launch-<host>`: host, link, restarts), says when a topic it sends to the
other host is not received there (e.g. a cmd_vel the robot's access control denies), and on
Ctrl-C or SIGTERM stops everything: SIGTERM, then SIGKILL after a grace period, the recorders once
the others have stopped (so the recording ends with what they sent while stopping). Services also stop
by themselves if the launcher disappears (ANTNAV_PARENT_PID), so none is orphaned.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field

from antnav.messages import Health, MessageError
from antnav.messages.keys import status_key
from antnav.services.runtime.config import ConfigError, ServiceConfig
from antnav.services.runtime.transport import ZenohTransport

from .check import check_profile
from .forkserver import PROGRAM, ServiceProcess, warm_up
from .network import LinkError, check_reachable, check_secure, diagnose_tls, plaintext, router_settings, zenoh_conf
from .profile import Profile, ServiceEntry, dump_profile, parse_profile
from .status import delivery_problems
from .registry import SERVICES

SERIAL_BACKENDS = ("rplidar", "ydlidar", "serial")
HEALTH_PERIOD_S = 2.0  # how often the services' health is read when no table is shown


@dataclass
class Child:
    entry: ServiceEntry
    argv: list[str]
    log_path: str
    proc: ServiceProcess | None = None
    started: float = 0.0
    restarts: int = 0
    next_start: float = 0.0
    backoff: float = 0.0
    gave_up: bool = False
    exit_codes: list[int] = field(default_factory=list)


def service_argv(profile: Profile, entry: ServiceEntry, profile_path: str | None = None) -> list[str]:
    """A service's command line: a peer of this host's router, listening on loopback only."""
    target = entry.cls or entry.name
    argv = PROGRAM + [target, "--robot", profile.robot, "--mode", "peer", "--connect", profile.router,
                      "--listen", profile.listen, "--multicast", "off", "--profile", profile_path or profile.path]
    return argv + list(entry.args)


def is_recorder(entry: ServiceEntry) -> bool:
    target = entry.cls or entry.name
    return SERVICES.get(target, target) == SERVICES["recorder"]


def missing_ports(profile: Profile, host: str) -> list[str]:
    """The serial ports this host's services name that do not exist (ports a simulator of the profile
    emulates, under its device_dir, appear when it starts)."""
    emulated = [str(e.params.get("device_dir")) for e in profile.services
                if e.params.get("emulate_devices") and e.params.get("device_dir")]
    out = []
    for e in profile.for_host(host):
        port = e.params.get("port")
        if e.params.get("backend") not in SERIAL_BACKENDS or not isinstance(port, str) or not port:
            continue
        if any(os.path.abspath(port).startswith(os.path.abspath(d) + os.sep) for d in emulated):
            continue
        if not os.path.exists(port):
            out.append(f"services.{e.name}.params.port: {port} does not exist (is the device plugged in? "
                       f"`ls /dev/serial/by-id/`; another port: --set services.{e.name}.params.port=PATH)")
    return out


def link_summary(profile: Profile, host: str, insecure: bool) -> str:
    """One line saying what faces the network, for the launcher's start and `antnav status`."""
    robot_side = host in ("robot", "all")
    if robot_side and profile.network:
        if insecure:
            return (f"PLAINTEXT network endpoint {plaintext(profile.network)} (--insecure): anyone who reaches it "
                    "can drive the robot")
        who = ", ".join(profile.access.commanders) or "nobody"
        return (f"network endpoint {profile.network}: TLS with mutual authentication; goal and cmd_vel only "
                f"from {who}")
    if not robot_side and profile.robot_endpoint:
        if insecure:
            return f"PLAINTEXT link to the robot at {plaintext(profile.robot_endpoint)} (--insecure)"
        return (f"linked to the robot's router at {profile.robot_endpoint} over TLS as "
                f"{profile.tls.name('laptop')!r}")
    return "loopback only: nothing faces the network"


class Launcher:
    def __init__(self, profile: Profile, host: str, log_dir: str, out=sys.stdout, table_period_s: float = 1.0,
                 insecure: bool = False, profile_path: str | None = None):
        self.profile = profile
        self.host = host
        self.log_dir = log_dir
        self.out = out
        self.table_period_s = table_period_s
        self.insecure = insecure
        if profile_path is None:  # the services read their parameters from the profile as overridden
            profile_path = os.path.join(log_dir, "profile.yaml")
            dump_profile(profile.data, profile_path)
        self.profile_path = profile_path
        self.children = [
            Child(e, service_argv(profile, e, profile_path), os.path.join(log_dir, f"{e.name}.log"))
            for e in profile.for_host(host)
        ]
        self.name = f"launch-{host}"
        self.link = link_summary(profile, host, insecure)
        self.alive: set[str] = set()
        self.health: dict[str, Health] = {}
        self._rates: dict[str, dict[str, float]] = {}
        self._said: set[str] = set()
        self._stop = threading.Event()
        self._wake = threading.Event()  # set by stop() and by a child's exit: the loop looks at once
        self._supervising = threading.Lock()  # the loop and the exit waiters both supervise
        self._lock = threading.Lock()
        self._t0 = time.monotonic()
        self._session = None

    # ------------------------------------------------------------------ processes
    def _spawn(self, child: Child) -> None:
        env = dict(os.environ, ANTNAV_PARENT_PID=str(os.getpid()))
        child.proc = ServiceProcess(child.argv[len(PROGRAM):], child.log_path, env)
        child.started = time.monotonic()
        # the loop sleeps until something is due; a child's exit is such a thing (respawn at once)
        threading.Thread(target=self._await_exit, args=(child.proc,), name=f"wait-{child.entry.name}",
                         daemon=True).start()

    def _await_exit(self, proc: ServiceProcess) -> None:
        """Restart a child as soon as it dies (the main loop may be busy reading health)."""
        proc.wait()
        self._supervise()
        self._wake.set()

    def _supervise(self) -> None:
        with self._supervising:
            if not self._stop.is_set():  # (no restart once stop_all has begun)
                self._supervise_children()

    def _supervise_children(self) -> None:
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
                # The first death after a stable run is restarted at once (the robot's pipeline is
                # down until then); one that dies again within stable_s waits backoff_s, doubling.
                delay = child.backoff
                child.backoff = policy.backoff_s if child.backoff == 0 else min(child.backoff * 2, policy.max_backoff_s)
                child.next_start = now + delay
                self._say(f"{child.entry.name} exited with {proc.returncode}; restarting "
                          + (f"in {delay:.1f} s" if delay else "now"))
            if child.proc is None and not child.gave_up and now >= child.next_start:
                if child.started:
                    child.restarts += 1
                self._spawn(child)

    def stop_all(self, grace_s: float = 3.0) -> None:
        """SIGTERM to every child, the recorders last: what the others send while they stop (the
        motor's last zero above all) is still recorded."""
        recorders = [c for c in self.children if is_recorder(c.entry)]
        self._stop_children([c for c in self.children if c not in recorders], grace_s)
        self._stop_children(recorders, grace_s)

    @staticmethod
    def _stop_children(children: list[Child], grace_s: float) -> None:
        for child in children:
            if child.proc is not None and child.proc.poll() is None:
                child.proc.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + grace_s
        for child in children:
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

    def report(self) -> Health:
        """The launcher's own status: its host, what faces the network, and each child's state."""
        extra: dict = {"host": self.host, "hostname": socket.gethostname(), "link": self.link,
                       "insecure": self.insecure}
        if self._session is not None:
            info = self._session.info
            extra.update({"routers": len(info.routers_zid()), "peers": len(info.peers_zid())})
        for child in self.children:
            name = child.entry.name
            state = ("running" if child.proc is not None else "gave up" if child.gave_up else "restarting")
            extra.update({f"state.{name}": state, f"restarts.{name}": child.restarts, f"host.{name}": child.entry.host})
            if child.exit_codes:
                extra[f"exit.{name}"] = child.exit_codes[-1]
        return Health(stamp=time.time_ns(), service=self.name, robot=self.profile.robot, pid=os.getpid(),
                      uptime_s=time.monotonic() - self._t0, msgs_in={}, msgs_out={}, decode_errors=0,
                      stale_drops=0, last_proc_ms=0.0, state="ok", extra=extra)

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
        mine = {c.entry.name for c in self.children}
        for text in delivery_problems(list(self.health.values()), senders=mine):
            which = text.split(":", 1)[0]  # "<topic> to <receiver>": said once, not at every poll
            if which not in self._said:
                self._said.add(which)
                self._say(text)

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

    def open_router(self) -> ZenohTransport:
        """This host's router (LinkError with one line when it cannot be opened)."""
        import zenoh

        settings = router_settings(self.profile, self.host, self.insecure)
        with open(os.path.join(self.log_dir, "zenoh-router.json"), "w", encoding="utf-8") as fh:
            json.dump({"base": self.profile.zenoh_config, "settings": settings}, fh, indent=2)
        conf = zenoh_conf(settings, self.profile.zenoh_config)
        zenoh.try_init_log_from_env()
        try:
            session = zenoh.open(conf)
        except Exception as exc:
            raise LinkError(f"the router cannot listen on {', '.join(settings['listen/endpoints'])} ({exc}); is "
                            f"another launcher running here? another port: --set zenoh.router=tcp/127.0.0.1:PORT") from None
        self._session = session
        cfg = ServiceConfig(service="launcher", robot=self.profile.robot, mode="router", multicast=False)
        return ZenohTransport(cfg, session=session)

    def check_robot_link(self) -> None:
        """On a laptop: say at once whether the robot's router answers (a certificate it refuses is fatal)."""
        ep = self.profile.robot_endpoint
        if self.host != "laptop" or not ep:
            return
        target = plaintext(ep) if self.insecure else ep
        try:
            check_reachable(target, timeout_s=2.0)
        except LinkError as exc:
            self._say(f"{exc}; the services start, and link to the robot when it answers")
            return
        if target.startswith("tls/"):
            reason = diagnose_tls(target, self.profile.tls, self.profile.tls.name("laptop"))
            if reason is not None:
                raise LinkError(f"the robot's router at {target}: {reason}")

    # ------------------------------------------------------------------ main loop
    def run(self, duration_s: float | None = None) -> int:
        tty = hasattr(self.out, "isatty") and self.out.isatty()
        warm_up()  # the fork server prepares itself while the router opens
        with self.open_router() as transport:
            transport.watch_alive(f"antnav/{self.profile.robot}/alive/*", self._on_alive)
            transport.queryable(status_key(self.profile.robot, self.name), lambda _k: self.report().encode())
            self._say(f"robot {self.profile.robot}: {len(self.children)} services for host {self.host}; "
                      f"router {self.profile.router}; logs in {self.log_dir}")
            self._say(self.link)
            t_end = None if duration_s is None else time.monotonic() + duration_s
            last_poll = time.monotonic()
            # the services' health is read for the table, and without one for the delivery check
            poll_period = self.table_period_s if self.table_period_s > 0 else HEALTH_PERIOD_S
            try:
                while not self._stop.is_set():
                    self._wake.clear()  # (before looking: an exit from here on wakes the next wait)
                    self._supervise()
                    now = time.monotonic()
                    if t_end is not None and now >= t_end:
                        break
                    if now - last_poll >= poll_period:
                        self._poll_health(transport, now - last_poll)
                        last_poll = now
                        if self.table_period_s > 0:
                            text = self.table()
                            print(("\x1b[H\x1b[2J" if tty else "") + text + ("" if tty else "\n"), file=self.out,
                                  flush=True)
                    self._wake.wait(self._idle_s(time.monotonic(), t_end, last_poll + poll_period))
            finally:
                self._say("stopping every service")
                with self._supervising:
                    self._stop.set()
                self.stop_all()
                self._session = None
        return 0

    def _idle_s(self, now: float, t_end: float | None, next_poll: float) -> float:
        """How long the loop may sleep: until the next poll, restart or end (a child's exit and
        stop() wake it sooner)."""
        due = [next_poll] + [c.next_start for c in self.children if c.proc is None and not c.gave_up]
        if t_end is not None:
            due.append(t_end)
        return min(1.0, max(0.0, min(due) - now))

    def stop(self) -> None:
        self._stop.set()
        self._wake.set()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="antnav launch", description=__doc__.split("\n\n")[0])
    parser.add_argument("profile", help="a launch profile: a YAML file, or a shipped one by name (robot, sim, demo, ...)")
    parser.add_argument("--host", default="all", choices=("robot", "laptop", "all"))
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a profile value by its dotted path, e.g. services.lidar.params.port=/dev/ttyUSB1")
    parser.add_argument("--insecure", action="store_true",
                        help="plaintext TCP towards the network, no authentication, no access control (a trusted LAN)")
    parser.add_argument("--log-dir", default=None, help="where each service's output goes (default: a temp dir)")
    parser.add_argument("--table-period", type=float, default=1.0, help="seconds between table refreshes (0: none)")
    parser.add_argument("--duration", type=float, default=None, help="stop after this many seconds")
    parser.add_argument("--dry-run", action="store_true", help="print the commands and the router's settings, and exit")
    args = parser.parse_args(argv)
    try:
        profile = parse_profile(args.profile, args.set)
        try:
            check_secure(profile, args.host, args.insecure)
            problems = missing_ports(profile, args.host)
            if problems:
                raise ConfigError(problems[0])
            check_profile(profile, args.host)  # everything else checked before anything starts
        except ConfigError as exc:
            if not args.dry_run:
                raise
            print(f"antnav launch: (a real launch would stop here) {exc}", file=sys.stderr)
    except ConfigError as exc:
        print(f"antnav launch: {exc}", file=sys.stderr)
        return 2
    log_dir = args.log_dir or tempfile.mkdtemp(prefix="antnav-launch-")
    os.makedirs(log_dir, exist_ok=True)
    launcher = Launcher(profile, args.host, log_dir, table_period_s=args.table_period, insecure=args.insecure)
    if args.dry_run:
        for child in launcher.children:
            print(json.dumps(child.argv))
        print(json.dumps({"router": router_settings(profile, args.host, args.insecure)}, indent=2))
        return 0

    def on_signal(_sig, _frame):
        launcher.stop()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    try:
        launcher.check_robot_link()
        return launcher.run(duration_s=args.duration)
    except (LinkError, ConfigError) as exc:
        print(f"antnav launch: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
