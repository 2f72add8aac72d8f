"""`antnav bench link`: a robot and a laptop on two hosts, over TLS with mutual authentication, measured.

Two network namespaces joined by a veth pair stand for the robot and the laptop (private 10.x
addresses that exist only inside them; root is needed, and the namespaces are removed at the end
whatever happens). The robot's share (the simulator with its emulated RPLIDAR and motor controller
on ptys, the lidar and motor services on their serial backends, odometry) runs in one, the
laptop's share (perception, sub-goal, planner, recorder) in the other, both launched with
`antnav launch` from one profile; `antnav goal --wait` from the laptop drives the robot to the
default scenario's goal while the link is cut for a few seconds on the way.

Printed, from one run: the time from `antnav launch` (both hosts at once, the goal sent as soon as
the laptop's router answers) to the first `cmd_vel` (from the laptop's recording); `antnav status`
latency across the link (its own measure of the answer, via the laptop's router and directly over
TLS, and the whole command with its interpreter start); the wheel-stop time on the cut link (from
the simulator's wheel commands: when the wheels stopped, after the last moving command and after
the cut); whether the laptop's router saw the link lost, and whether the robot went on to the goal
(the goal command's exit code) with no laptop service restarted.

The same pieces serve the integration test (tests/integration/test_two_hosts.py).
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time

import yaml

NS_ROOT = "/var/run/netns"
LEASE_MS = 3000  # the test's link lease: a cut link is declared lost after 3 s (Zenoh's default is 10 s)


class NamespaceError(RuntimeError):
    """Network namespaces cannot be made here (not root, no `ip`, or the kernel refuses)."""


def _ip(*args: str) -> None:
    out = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=10)
    if out.returncode:
        raise NamespaceError(f"ip {' '.join(args)}: {out.stderr.strip()}")


def namespaces_unavailable() -> str | None:
    """Why two namespaces cannot be made here, or None when they can."""
    if os.geteuid() != 0:
        return "network namespaces need root (CI runs as root)"
    if shutil.which("ip") is None:
        return "the `ip` command (iproute2) is not installed"
    probe = f"antnav-probe-{os.getpid()}"
    try:
        _ip("netns", "add", probe)
    except (NamespaceError, OSError) as exc:
        return f"cannot make a network namespace: {exc}"
    try:
        _ip("netns", "del", probe)
    except NamespaceError:
        pass
    return None


class TwoHosts:
    """Two namespaces, `robot` and `laptop`, joined by a veth pair; processes started in them are
    stopped, and the namespaces removed, on close()."""

    def __init__(self, tag: str | None = None):
        tag = tag or str(os.getpid())
        self.ns = {"robot": f"antnav-{tag}-robot", "laptop": f"antnav-{tag}-laptop"}
        self.veth = {"robot": f"anr{tag[-10:]}", "laptop": f"anl{tag[-10:]}"}
        n = os.getpid()
        net = f"10.{100 + n % 100}.{(n // 100) % 250}"
        self.addr = {"robot": f"{net}.1", "laptop": f"{net}.2"}
        self.procs: list[subprocess.Popen] = []

    def __enter__(self) -> "TwoHosts":
        try:
            for ns in self.ns.values():
                _ip("netns", "add", ns)
            _ip("link", "add", self.veth["robot"], "type", "veth", "peer", "name", self.veth["laptop"])
            for host in ("robot", "laptop"):
                _ip("link", "set", self.veth[host], "netns", self.ns[host])
                _ip("-n", self.ns[host], "addr", "add", f"{self.addr[host]}/24", "dev", self.veth[host])
                _ip("-n", self.ns[host], "link", "set", "lo", "up")
                _ip("-n", self.ns[host], "link", "set", self.veth[host], "up")
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def link(self, up: bool) -> tuple[int, int]:
        """Take the veth pair down (both ends) or up. Returns the wall clock (ns) just before, and just
        after the first end changed: the link went down (or up) between the two."""
        t0 = time.time_ns()
        _ip("-n", self.ns["laptop"], "link", "set", self.veth["laptop"], "up" if up else "down")
        t1 = time.time_ns()
        _ip("-n", self.ns["robot"], "link", "set", self.veth["robot"], "up" if up else "down")
        return t0, t1

    def argv(self, host: str, *cmd: str) -> list[str]:
        return ["ip", "netns", "exec", self.ns[host], *cmd]

    def start(self, host: str, cmd: list[str], log_path: str) -> subprocess.Popen:
        """A program in `host`'s namespace, in a process group of its own, output to `log_path`."""
        with open(log_path, "ab") as log:
            proc = subprocess.Popen(self.argv(host, *cmd), stdin=subprocess.DEVNULL, stdout=log,
                                    stderr=subprocess.STDOUT, start_new_session=True)
        self.procs.append(proc)
        return proc

    def run(self, host: str, cmd: list[str], timeout: float = 60.0) -> subprocess.CompletedProcess:
        return subprocess.run(self.argv(host, *cmd), capture_output=True, text=True, timeout=timeout,
                              stdin=subprocess.DEVNULL)

    def stop(self, proc: subprocess.Popen, grace_s: float = 10.0) -> int | None:
        """SIGINT (a launcher stops its services), then SIGKILL of its whole group."""
        if proc.poll() is None:
            try:
                os.killpg(proc.pid, signal.SIGINT)
                proc.wait(timeout=grace_s)
            except (ProcessLookupError, subprocess.TimeoutExpired):
                pass
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            pass
        return proc.returncode

    def close(self) -> None:
        for proc in reversed(self.procs):
            self.stop(proc)
        self.procs.clear()
        for ns in self.ns.values():
            if os.path.exists(os.path.join(NS_ROOT, ns)):
                subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=10)


def antnav(*args: str) -> list[str]:
    return [sys.executable, "-m", "antnav.cli", *args]


def make_certs(directory: str, robot_address: str, laptop_address: str) -> None:
    from antnav.launch import certs

    certs.init(directory, "bot", ("laptop", "visitor"), (robot_address,))
    certs.init(directory, "botb", (), (laptop_address,))


def two_host_profile(work: str, hosts: TwoHosts, certs_dir: str) -> str:
    """The test's profile: the default scenario with emulated devices, the robot's share in the robot's
    namespace, the laptop's in the laptop's; goals from `antnav goal` (the simulator publishes none)."""
    from antnav.services.sim.scenario import load_scenario
    from antnav.stack.profile import sim_profile

    scenario = load_scenario("default")
    profile = sim_profile(scenario, "improved_aco", lockstep=False, seed=0,
                          record_path=os.path.join(work, "laptop.mcap"), port=7447, robot_name="bot",
                          emulate_devices=True, device_dir=os.path.join(work, "dev"))
    profile["services"]["sim"]["params"].update({"publish_goal": False, "time_limit_s": 600.0})
    lease = os.path.join(work, "lease.json5")
    with open(lease, "w", encoding="utf-8") as fh:
        fh.write(f"{{transport: {{link: {{tx: {{lease: {LEASE_MS}, keep_alive: 4}}}}}}}}\n")
    robot_ep = f"tls/{hosts.addr['robot']}:7448"
    profile["zenoh"] = {"router": "tcp/127.0.0.1:7447", "network": robot_ep, "robot_endpoint": robot_ep,
                        "tls": {"dir": certs_dir, "robot": "bot", "laptop": "laptop"}, "config": lease}
    profile["access"] = {"operators": ["laptop"], "viewers": ["visitor"]}
    path = os.path.join(work, "bot.yaml")
    with open(path, "w", encoding="utf-8") as fh:
        yaml.safe_dump(profile, fh, sort_keys=False)
    return path


def second_robot_profile(work: str, hosts: TwoHosts, certs_dir: str) -> str:
    """Robot `botb` (two demo services) in the laptop's namespace, its router linked to robot bot's."""
    data = {"robot": "botb",
            "zenoh": {"router": "tcp/127.0.0.1:7449", "network": f"tls/{hosts.addr['laptop']}:7450",
                      "connect": [f"tls/{hosts.addr['robot']}:7448"],
                      "tls": {"dir": certs_dir, "robot": "botb", "laptop": "laptop"}},
            "access": {"operators": ["laptop"]},
            "services": {"talker": {"host": "robot", "params": {"period_s": 0.1}}, "listener": {"host": "robot"}}}
    path = os.path.join(work, "botb.yaml")
    with open(path, "w", encoding="utf-8") as fh:
        yaml.safe_dump(data, fh, sort_keys=False)
    return path


def status(hosts: TwoHosts, host: str, *args: str) -> dict | None:
    """`antnav status --json` in a namespace (None if it could not answer)."""
    out = hosts.run(host, antnav("status", "--json", *args), timeout=60)
    if out.returncode != 0:
        return None
    return json.loads(out.stdout)


def health(report: dict | None, service: str) -> dict | None:
    for row in (report or {}).get("services", []):
        if row["service"] == service:
            return row["health"]
    return None


def health_of(hosts: TwoHosts, host: str, service: str, *args: str, timeout_s: float = 30.0) -> dict | None:
    """One service's health, asked until it answers (one status query may miss a busy service)."""
    return wait_for(lambda: health(status(hosts, host, *args), service), timeout_s)


def launcher(report: dict | None, name: str) -> dict | None:
    return next((lh for lh in (report or {}).get("launchers", []) if lh["name"] == name), None)


def wait_for(predicate, timeout_s: float, period_s: float = 0.5):
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value or time.monotonic() >= deadline:
            return value
        time.sleep(period_s)


def robots_seen(endpoint: str, seconds: float) -> dict:
    """The robots whose data and liveliness tokens a client of `endpoint` sees (`antnav/**`)."""
    import zenoh

    conf = zenoh.Config()
    for key, value in (("mode", "client"), ("connect/endpoints", [endpoint]), ("scouting/multicast/enabled", False)):
        conf.insert_json5(key, json.dumps(value))
    data: set[str] = set()
    with zenoh.open(conf) as session:
        sub = session.declare_subscriber("antnav/**", lambda s: data.add(str(s.key_expr).split("/")[1]))
        time.sleep(seconds)
        tokens = {str(r.ok.key_expr).split("/")[1] for r in session.liveliness().get("antnav/**", timeout=1.0)
                  if r.ok is not None}
        sub.undeclare()
    return {"data": sorted(data), "tokens": sorted(tokens)}


# The motor's deadline (0.3 s) and one look of the controller: the wheels stop this soon after a cut.
WHEEL_STOP_TARGET_MS = 350.0


def wheel_stop(sim_extra: dict, t_cut: int, t_cut_done: int) -> dict:
    """How long the wheels kept turning after the link was cut, from the simulator's wheel commands.

    The last moving set-point the wheels got came through before the cut (nothing crosses after
    it), so `stop - last moving set-point` bounds the time from the cut to the stop from above;
    the moment the test cut the link (between `t_cut` and `t_cut_done`) bounds it from below."""
    stop, last = sim_extra["wheel_stop_ns"], sim_extra["wheel_last_move_ns"]
    return {"wheel_stop_after_last_command_ms": (stop - last) / 1e6,
            "wheel_stop_after_cut_ms_at_least": (stop - t_cut_done) / 1e6,
            "wheel_stop_after_cut_ms_at_most": (stop - max(last, t_cut)) / 1e6}


def try_session(endpoint: str, ca: str | None, cert: str | None = None, key: str | None = None) -> str:
    """"open" if a client session with these TLS files (any may be None) opens, else "refused"."""
    import zenoh

    conf = zenoh.Config()
    settings = {"mode": "client", "connect/endpoints": [endpoint], "scouting/multicast/enabled": False}
    if ca:
        settings["transport/link/tls/root_ca_certificate"] = ca
    if cert:
        settings.update({"transport/link/tls/connect_certificate": cert, "transport/link/tls/connect_private_key": key,
                         "transport/link/tls/enable_mtls": True})
    for k, v in settings.items():
        conf.insert_json5(k, json.dumps(v))
    try:
        zenoh.open(conf).close()
    except Exception:
        return "refused"
    return "open"


def first_cmd_vel_ns(recording: str, robot: str) -> tuple[int | None, int | None]:
    """Log times (ns) of the first cmd_vel and of the first moving one in a recording."""
    from antnav.stack.summary import read_run

    cmds = read_run(recording, robot)["cmd_vel"]
    first = cmds[0][0] if cmds else None
    moving = next((t for t, m in cmds if m.v != 0.0 or m.omega != 0.0), None)
    return first, moving


def measure(work: str, say=print) -> dict:
    """The bench's run: both shares launched together, a goal, a cut of the link on the way."""
    figures: dict = {}
    with TwoHosts() as hosts:
        certs_dir = os.path.join(work, "certs")
        make_certs(certs_dir, hosts.addr["robot"], hosts.addr["laptop"])
        profile = two_host_profile(work, hosts, certs_dir)
        t_launch = time.time_ns()
        hosts.start("robot", antnav("launch", profile, "--host", "robot", "--table-period", "0", "--log-dir",
                                    os.path.join(work, "robot-logs")), os.path.join(work, "robot-launch.log"))
        hosts.start("laptop", antnav("launch", profile, "--host", "laptop", "--table-period", "0", "--log-dir",
                                     os.path.join(work, "laptop-logs")), os.path.join(work, "laptop-launch.log"))
        if not wait_for(lambda: status(hosts, "laptop", "--robot", "bot") is not None, 60):
            raise RuntimeError(f"the laptop's launcher did not come up; logs in {work}")
        goal = hosts.start("laptop", antnav("goal", "7.5", "0", "--robot", "bot", "--wait", "--timeout", "300",
                                                   "--ack-timeout", "180"),
                           os.path.join(work, "goal.log"))
        moving = wait_for(lambda: (h := health(status(hosts, "robot", "--robot", "bot"), "sim"))
                          and h["extra"].get("wheels_moving") and h["extra"].get("sim_time_s", 0) > 3.0, 240)
        if not moving:
            raise RuntimeError(f"the robot did not start moving; logs in {work}")
        t0 = time.monotonic()
        across = status(hosts, "laptop", "--robot", "bot")
        figures["status_command_s"] = time.monotonic() - t0  # the whole command: interpreter, imports, session
        figures["status_across_link_ms"] = None if across is None else across["elapsed_s"] * 1e3
        direct = status(hosts, "laptop", "--robot", "bot", "--connect", f"tls/{hosts.addr['robot']}:7448",
                        "--profile", profile)
        figures["status_direct_tls_ms"] = None if direct is None else direct["elapsed_s"] * 1e3
        t_cut, t_cut_done = hosts.link(up=False)
        stopped = wait_for(lambda: (h := health(status(hosts, "robot", "--robot", "bot"), "sim"))
                           and not h["extra"]["wheels_moving"] and h["extra"]["wheel_stop_ns"] > t_cut and h, 30)
        lost = wait_for(lambda: (lh := launcher(status(hosts, "laptop", "--robot", "bot"), "launch-laptop"))
                        and lh.get("routers") == 0, 30)
        hosts.link(up=True)
        if stopped:
            figures.update(wheel_stop(stopped["extra"], t_cut, t_cut_done))
        figures["link_declared_lost"] = bool(lost)
        try:
            code = goal.wait(timeout=300)
        except subprocess.TimeoutExpired:
            code = None
        figures["goal_exit_code"] = code
        laptop = status(hosts, "laptop", "--robot", "bot")
        lh = launcher(laptop, "launch-laptop") or {}
        figures["laptop_restarts"] = sum(v for k, v in lh.items() if k.startswith("restarts."))
        for proc in list(hosts.procs):
            hosts.stop(proc)
        first, first_moving = first_cmd_vel_ns(os.path.join(work, "laptop.mcap"), "bot")
        figures["launch_to_first_cmd_vel_s"] = None if first is None else (first - t_launch) / 1e9
        figures["launch_to_first_moving_cmd_vel_s"] = None if first_moving is None else (first_moving - t_launch) / 1e9
    return figures


def probe_main(argv: list[str]) -> int:
    """`python -m antnav.bench.link seen EP S` / `session EP CA [CERT KEY]`: one look from inside a namespace."""
    if argv[0] == "seen":
        print(json.dumps(robots_seen(argv[1], float(argv[2]))))
    else:
        ca, cert, key = (argv[2:] + [None, None, None])[:3]
        print(try_session(argv[1], ca, cert, key))
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] in ("seen", "session"):
        return probe_main(argv)
    parser = argparse.ArgumentParser(prog="antnav bench link", description=__doc__.split("\n\n")[0])
    parser.add_argument("--keep", action="store_true", help="keep the work folder (logs, recording)")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--check", action="store_true",
                        help=f"exit 1 unless the wheels stopped within {WHEEL_STOP_TARGET_MS:.0f} ms of the cut")
    args = parser.parse_args(argv)
    why = namespaces_unavailable()
    if why:
        print(f"antnav bench link: {why}", file=sys.stderr)
        return 2
    work = tempfile.mkdtemp(prefix="antnav-link-")
    try:
        figures = measure(work)
    except (RuntimeError, NamespaceError) as exc:
        print(f"antnav bench link: {exc}", file=sys.stderr)
        return 1
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
    if args.json:
        print(json.dumps(figures))
    else:
        for key, value in figures.items():
            print(f"{key:36s} {value:.3f}" if isinstance(value, float) else f"{key:36s} {value}")
    if figures.get("goal_exit_code") != 0:
        return 1
    if args.check:
        stop = figures.get("wheel_stop_after_cut_ms_at_most")
        met = stop is not None and stop <= WHEEL_STOP_TARGET_MS
        print(f"target wheel stop after the cut <= {WHEEL_STOP_TARGET_MS:.0f} ms: {'met' if met else 'not met'}")
        return 0 if met else 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
