"""A robot and a laptop on two hosts: two network namespaces joined by a veth pair (antnav.bench.link).

The robot's share (simulator with emulated RPLIDAR and motor controller on ptys, lidar and motor
services on their serial backends, odometry) runs in the robot's namespace behind its router's TLS
endpoint with mutual authentication and access control; the laptop's share (perception, sub-goal,
planner, recorder) in the laptop's. The tests run in file order on one set-up: first what must be
refused while only the robot's share runs, then a second robot, then the laptop's share driving
the robot to its goal with `antnav goal --wait` while the link is cut on the way.

Needs root (CI runs as root); skipped, saying why, where namespaces cannot be made.
"""
from __future__ import annotations

import json
import os
import shutil
import sys

import pytest

from antnav.bench import link
from antnav.launch import certs

pytestmark = pytest.mark.slow

WHY = link.namespaces_unavailable()
ROBOT_SERVICES = {"lidar", "motor", "odometry", "sim"}
LAPTOP_SERVICES = {"perception", "subgoal", "planner", "recorder"}


def services(report) -> set[str]:
    """The services whose health answered (a row for one alive but silent says False or None)."""
    return {row["service"] for row in (report or {}).get("services", []) if isinstance(row["health"], dict)}


def laptop_pids(report) -> dict[str, int]:
    return {r["service"]: r["health"]["pid"] for r in report["services"]
            if r["service"] in LAPTOP_SERVICES and isinstance(r["health"], dict)}


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    if WHY:
        pytest.skip(f"two-host tests: {WHY}")
    work = str(tmp_path_factory.mktemp("two-hosts"))
    with link.TwoHosts() as hosts:
        certs_dir = os.path.join(work, "certs")
        link.make_certs(certs_dir, hosts.addr["robot"], hosts.addr["laptop"])
        profile = link.two_host_profile(work, hosts, certs_dir)
        robot = hosts.start("robot", link.antnav("launch", profile, "--host", "robot", "--table-period", "0",
                                                 "--log-dir", os.path.join(work, "robot-logs")),
                            os.path.join(work, "robot-launch.log"))
        up = link.wait_for(lambda: ROBOT_SERVICES <= services(link.status(hosts, "robot", "--robot", "bot")), 120)
        assert up, f"the robot's share did not come up: {open(os.path.join(work, 'robot-launch.log')).read()}"
        yield {"hosts": hosts, "work": work, "profile": profile, "certs": certs_dir, "robot_launcher": robot,
               "tls": f"tls/{hosts.addr['robot']}:7448"}


def laptop_cli(setup, *args, name="laptop", timeout=60):
    """An antnav command in the laptop's namespace, reaching the robot's TLS endpoint directly as `name`."""
    return setup["hosts"].run("laptop", link.antnav(*args, "--robot", "bot", "--connect", setup["tls"],
                                                    "--profile", setup["profile"], "--as", name), timeout=timeout)


def one_line_error(out) -> str:
    assert "Traceback" not in out.stderr, out.stderr
    lines = [ln for ln in out.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, out.stderr
    return lines[0]


def test_a_client_without_a_valid_certificate_cannot_connect(setup):
    hosts, tls = setup["hosts"], setup["tls"]
    real = setup["certs"]
    # a certificate of another CA, with the very name the policy allows, next to the real CA
    rogue = os.path.join(setup["work"], "rogue")
    certs.init(rogue, "bot", ("laptop",))
    mixed = os.path.join(setup["work"], "mixed")
    os.makedirs(mixed)
    shutil.copy(certs.ca_file(real), certs.ca_file(mixed))
    for suffix in (".pem", "-key.pem"):
        shutil.copy(os.path.join(rogue, f"laptop{suffix}"), os.path.join(mixed, f"laptop{suffix}"))
    out = hosts.run("laptop", link.antnav("status", "--robot", "bot", "--connect", tls, "--profile", setup["profile"],
                                          "--set", f"zenoh.tls.dir={mixed}"))
    assert out.returncode == 1
    assert "refused this host's certificate" in one_line_error(out)
    # the robot's own certificate checked against a CA that did not sign it
    out = hosts.run("laptop", link.antnav("status", "--robot", "bot", "--connect", tls, "--profile", setup["profile"],
                                          "--set", f"zenoh.tls.dir={rogue}"))
    assert out.returncode == 1 and "does not verify" in one_line_error(out)
    probe = lambda *a: hosts.run("laptop", [sys.executable, "-m", "antnav.bench.link", "session", *a]).stdout.strip()  # noqa: E731
    assert probe(tls, certs.ca_file(real)) == "refused"  # the right CA, but no certificate of its own
    assert probe(tls.replace("tls/", "tcp/")) == "refused"  # plaintext to the TLS port
    # nothing else of the robot faces the network: its router's and services' loopback ports
    assert probe(f"tcp/{hosts.addr['robot']}:7447") == "refused"
    valid = certs.host_files(real, "laptop")
    assert probe(tls, certs.ca_file(real), valid.cert, valid.key) == "open"  # and the real one gets in


def test_an_allowed_viewer_cannot_publish_cmd_vel_and_is_told_so(setup):
    hosts = setup["hosts"]
    seen = link.status(hosts, "laptop", "--robot", "bot", "--connect", setup["tls"], "--profile", setup["profile"],
                       "--as", "visitor")
    assert ROBOT_SERVICES <= services(seen), "the viewer should see the robot's services"
    out = laptop_cli(setup, "drive", "0.3", "0", "--duration", "1", name="visitor")
    assert out.returncode == 4
    line = one_line_error(out)
    assert "received none" in line and "access control" in line
    assert link.health_of(hosts, "robot", "motor", "--robot", "bot")["msgs_in"]["cmd_vel"] == 0  # never saw one
    assert link.health_of(hosts, "robot", "sim", "--robot", "bot")["extra"]["wheel_last_move_ns"] == 0  # never turned
    # the operator named in the profile is let through (the world is not stepping yet: the robot stays put)
    out = laptop_cli(setup, "drive", "0.1", "0", "--duration", "0.5", name="laptop")
    assert out.returncode == 0, out.stderr
    assert link.health_of(hosts, "robot", "motor", "--robot", "bot")["msgs_in"]["cmd_vel"] > 0


def test_two_robots_on_one_network_see_none_of_each_others_traffic(setup):
    hosts, work = setup["hosts"], setup["work"]
    profile_b = link.second_robot_profile(work, hosts, setup["certs"])
    proc = hosts.start("laptop", link.antnav("launch", profile_b, "--host", "robot", "--table-period", "0",
                                             "--log-dir", os.path.join(work, "botb-logs")),
                       os.path.join(work, "botb-launch.log"))
    try:
        report_b = lambda: link.status(hosts, "laptop", "--connect", "tcp/127.0.0.1:7449", "--all-robots")  # noqa: E731
        linked = link.wait_for(lambda: (r := report_b()) and {"talker", "listener"} <= services(r)
                               and (link.launcher(r, "launch-robot") or {}).get("routers", 0) >= 1 and r, 90)
        assert linked, "robot botb did not come up, or its router did not link to robot bot's"
        seen_b = hosts.run("laptop", [sys.executable, "-m", "antnav.bench.link", "seen", "tcp/127.0.0.1:7449", "2"])
        seen_a = hosts.run("robot", [sys.executable, "-m", "antnav.bench.link", "seen", "tcp/127.0.0.1:7447", "2"])
        b, a = json.loads(seen_b.stdout), json.loads(seen_a.stdout)
        assert b == {"data": ["botb"], "tokens": ["botb"]}, b
        assert a == {"data": ["bot"], "tokens": ["bot"]}, a
        assert {r["robot"] for r in link.status(hosts, "robot", "--all-robots")["services"]} == {"bot"}
        assert {r["robot"] for r in report_b()["services"]} == {"botb"}
    finally:
        hosts.stop(proc)
        hosts.procs.remove(proc)


def test_the_laptop_drives_the_robot_to_its_goal_across_a_cut_link(setup):
    hosts, work = setup["hosts"], setup["work"]
    hosts.start("laptop", link.antnav("launch", setup["profile"], "--host", "laptop", "--table-period", "0",
                                      "--log-dir", os.path.join(work, "laptop-logs")),
                os.path.join(work, "laptop-launch.log"))
    both = lambda: link.status(hosts, "laptop")  # noqa: E731  (via the laptop's router, the robot found there)
    first = link.wait_for(lambda: (r := both()) and ROBOT_SERVICES | LAPTOP_SERVICES <= services(r) and r, 180)
    assert first, open(os.path.join(work, "laptop-launch.log")).read()
    assert first["elapsed_s"] <= 2.0  # the status answer: bounded by its 1 s query timeout
    direct = link.status(hosts, "laptop", "--robot", "bot", "--connect", setup["tls"], "--profile", setup["profile"])
    assert ROBOT_SERVICES <= services(direct) and direct["elapsed_s"] <= 2.0
    pids = laptop_pids(first)
    print(f"\nstatus across the link: {first['elapsed_s'] * 1e3:.0f} ms via the laptop's router, "
          f"{direct['elapsed_s'] * 1e3:.0f} ms direct over TLS")

    goal = hosts.start("laptop", link.antnav("goal", "7.5", "0", "--wait", "--timeout", "400"),
                       os.path.join(work, "goal.log"))
    sim = lambda: link.health(link.status(hosts, "robot", "--robot", "bot"), "sim")  # noqa: E731
    moving = link.wait_for(lambda: (h := sim()) and h["extra"]["wheels_moving"] and h["extra"]["sim_time_s"] > 3, 120)
    assert moving, open(os.path.join(work, "goal.log")).read()

    motor = lambda: link.health(link.status(hosts, "robot", "--robot", "bot"), "motor")  # noqa: E731
    # (asked until it answers: one status query may miss a busy service)
    before = link.wait_for(motor, 30)
    assert before, "the motor did not answer"
    before = before["extra"]["deadline_stops"]
    t_cut, t_cut_done = hosts.link(up=False)
    try:
        stopped = link.wait_for(lambda: (h := sim()) and not h["extra"]["wheels_moving"]
                                and h["extra"]["wheel_stop_ns"] > t_cut and h, 30)
        assert stopped, "the wheels did not stop on the cut link"
        # the motor's deadline stopped them: its count went up after the cut
        stops = link.wait_for(lambda: (m := motor()) and m["extra"]["deadline_stops"] > before and m, 30)
        assert stops, "the motor did not report a deadline stop"
        lost = link.wait_for(lambda: (lh := link.launcher(both(), "launch-laptop")) and lh["routers"] == 0, 30)
        assert lost, "the laptop's router did not notice the cut"
    finally:
        hosts.link(up=True)
    figures = link.wheel_stop(stopped["extra"], t_cut, t_cut_done)
    print(f"wheel stop on the cut link: {figures}")
    # From the cut to the stop, bounded from above (the controller passes a set-point on to the
    # world only when it changes, so the last moving one may be long before the cut on a straight).
    # The motor's deadline is 0.3 s; a stop that waited for the link to be declared lost would take
    # the 3 s lease. The bound here tells the two apart with room for a busy host; the deadline's
    # own figure (<= 350 ms) is `antnav bench link --check`'s target.
    assert figures["wheel_stop_after_cut_ms_at_most"] <= 1000.0

    back = link.wait_for(lambda: (lh := link.launcher(both(), "launch-laptop")) and lh["routers"] == 1, 60)
    assert back, "the laptop's router did not link again"
    code = goal.wait(timeout=420)
    log = open(os.path.join(work, "goal.log")).read()
    assert code == 0, log
    assert "reached" in log.splitlines()[-1]
    assert link.wait_for(lambda: (h := sim()) and h["extra"]["finished"] == "reached", 120)
    after = link.wait_for(lambda: (r := both()) and ROBOT_SERVICES | LAPTOP_SERVICES <= services(r)
                          and link.launcher(r, "launch-laptop") and r, 30)
    assert laptop_pids(after) == pids
    laptop = link.launcher(after, "launch-laptop")
    assert all(laptop[f"restarts.{s}"] == 0 for s in LAPTOP_SERVICES)  # reconnected, none restarted
