"""Services as separate processes over Zenoh on 127.0.0.1 (multicast scouting off)."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys


from antnav.messages import ALL_TYPES, Health
from antnav.launch.status import collect
from tests.netutil import (client_of_launcher, endpoint, free_port, pid_alive, router, service_cmd, spawn, stop,
                           wait_for)

ROBOT = "itest"


def health_of(transport, service):
    for _key, payload in transport.query(f"antnav/{ROBOT}/status/{service}", timeout_s=0.5):
        return Health.decode(payload)
    return None


def test_publisher_and_subscriber_exchange_every_message_type(tmp_path):
    port = free_port()
    with router(port, ROBOT) as net:
        talker = spawn(service_cmd("talker", port, ROBOT, "--param", "period_s=0.05"), str(tmp_path / "t.log"))
        listener = spawn(service_cmd("listener", port, ROBOT), str(tmp_path / "l.log"))
        try:
            def all_types_seen():
                h = health_of(net, "listener")
                return h if h and all(h.extra.get(f"got_{c.TYPE}", 0) >= 5 for c in ALL_TYPES) else None

            h = wait_for(all_types_seen, timeout=120)
            assert h is not None, (tmp_path / "l.log").read_text()
            assert h.decode_errors == 0
            assert set(h.msgs_in) == {c.TOPIC for c in ALL_TYPES}
            t = health_of(net, "talker")
            assert t.msgs_out["scan"] >= h.msgs_in["scan"]
        finally:
            assert stop(talker) == 0
            assert stop(listener) == 0


def test_status_sees_a_service_and_loses_it_after_its_death(tmp_path):
    port = free_port()
    with router(port, ROBOT) as net:
        proc = spawn(service_cmd("talker", port, ROBOT), str(tmp_path / "t.log"))
        try:
            rows = wait_for(lambda: [r for r in collect(net, ROBOT, 0.5) if r["service"] == "talker"], timeout=120)
            assert rows and rows[0]["health"] is not None and rows[0]["health"].pid == proc.pid
            proc.kill()  # no chance to say goodbye: its liveliness token must still go
            gone = wait_for(lambda: not [r for r in collect(net, ROBOT, 0.3) if r["service"] == "talker"],
                            timeout=60, period=0.05)
            assert gone
        finally:
            stop(proc)


def test_status_command_lists_a_running_service(tmp_path):
    port = free_port()
    with router(port, ROBOT):
        proc = spawn(service_cmd("talker", port, ROBOT), str(tmp_path / "t.log"))
        try:
            def listed():
                out = subprocess.run([sys.executable, "-m", "antnav.cli", "status", "--robot", ROBOT,
                                      "--connect", endpoint(port), "--multicast", "off"],
                                     capture_output=True, text=True, timeout=120)
                return out.stdout if "talker" in out.stdout else None

            out = wait_for(listed, timeout=120, period=0.2)
            assert out and str(proc.pid) in out
        finally:
            stop(proc)


def test_status_json_is_only_json_even_with_zenohs_log_on(tmp_path):
    """Zenoh writes its log (RUST_LOG) to standard output; with --json that would break the JSON a
    script reads, so `antnav status --json` leaves Zenoh's log off."""
    port = free_port()
    with router(port, ROBOT):
        proc = spawn(service_cmd("talker", port, ROBOT), str(tmp_path / "t.log"))
        try:
            def listed():
                out = subprocess.run([sys.executable, "-m", "antnav.cli", "status", "--robot", ROBOT, "--json",
                                      "--connect", endpoint(port), "--multicast", "off"],
                                     capture_output=True, text=True, timeout=120,
                                     env=dict(os.environ, RUST_LOG="zenoh=debug"))
                return out.stdout if "talker" in out.stdout else None

            out = wait_for(listed, timeout=120, period=0.2)
            assert out is not None
            rows = json.loads(out)["services"]
            assert any(row["service"] == "talker" for row in rows), rows
        finally:
            stop(proc)


def write_profile(path, port, restart=True):
    path.write_text(
        f"robot: {ROBOT}\n"
        f"zenoh: {{router: tcp/127.0.0.1:{port}, listen: tcp/127.0.0.1:0, multicast: false}}\n"
        f"restart: {{enabled: {str(restart).lower()}, backoff_s: 0.2, max_backoff_s: 1.0}}\n"
        "services:\n  talker: {host: robot}\n  listener: {host: laptop}\n")
    return str(path)


def test_launcher_restarts_a_killed_service_and_ctrl_c_leaves_nothing(tmp_path):
    port = free_port()
    profile = write_profile(tmp_path / "p.yaml", port)
    launcher = subprocess.Popen([sys.executable, "-m", "antnav.cli", "launch", profile, "--table-period", "0.5",
                                 "--log-dir", str(tmp_path / "logs")],
                                stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    pids_seen = set()
    try:
        with client_of_launcher(port, ROBOT, timeout=120) as net:
            def pids():
                rows = collect(net, ROBOT, 0.5)
                found = {r["service"]: r["health"].pid for r in rows if r["health"] is not None}
                return found if {"talker", "listener"} <= set(found) else None

            first = wait_for(pids, timeout=120, period=0.2)
            assert first, "services did not come up"
            pids_seen |= set(first.values())
            os.kill(first["talker"], signal.SIGKILL)
            again = wait_for(lambda: (p := pids()) and p["talker"] != first["talker"] and p, timeout=120, period=0.2)
            assert again, "the launcher did not restart the killed talker"
            pids_seen |= set(again.values())
        launcher.send_signal(signal.SIGINT)  # what Ctrl-C sends
        launcher.wait(timeout=60)
        out = launcher.stdout.read()
        assert "restarting" in out
        assert all(not pid_alive(p) for p in pids_seen), "a service outlived the launcher"
    finally:
        if launcher.poll() is None:
            launcher.kill()
            launcher.wait()


def test_services_stop_by_themselves_when_the_launcher_is_killed(tmp_path):
    port = free_port()
    profile = write_profile(tmp_path / "p.yaml", port)
    launcher = subprocess.Popen([sys.executable, "-m", "antnav.cli", "launch", profile, "--table-period", "0",
                                 "--log-dir", str(tmp_path / "logs")], stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        with client_of_launcher(port, ROBOT, timeout=120) as net:
            def both():
                pids = {r["health"].pid for r in collect(net, ROBOT, 0.5) if r["health"]}
                return pids if len(pids) == 2 else None  # the two services may come up one after the other

            found = wait_for(both, timeout=120, period=0.2)
        assert found and len(found) == 2
    finally:
        launcher.kill()
        launcher.wait()
    assert wait_for(lambda: all(not pid_alive(p) for p in found), timeout=60), "orphaned services"


def test_service_exits_cleanly_on_sigint(tmp_path):
    port = free_port()
    with router(port, ROBOT) as net:
        proc = spawn(service_cmd("listener", port, ROBOT), str(tmp_path / "l.log"))
        try:
            assert wait_for(lambda: health_of(net, "listener"), timeout=120)
            proc.send_signal(signal.SIGINT)
            proc.wait(timeout=60)
            assert proc.returncode == 0
        finally:
            stop(proc)
