"""The service shell over the in-memory transport: decoding, staleness, counters, status, config."""
from __future__ import annotations

import argparse
import logging
import threading
import time

import msgpack
import pytest

from antnav.messages import CmdVel, Health, Odometry
from antnav.messages.keys import alive_key, param_key, status_key
from antnav.services.runtime import (ConfigError, MemoryBus, MemoryTransport, RateLimitedLog, Service, ServiceConfig,
                              add_common_args, config_from_args, keyexpr_matches, memory_service)


class Echo(Service):
    """Turns every Odometry into a CmdVel (v = x), so tests can see what got through."""

    name = "echo"

    def setup(self):
        self.seen = []
        self.subscribe("odom", Odometry, self.on_odom)

    def on_odom(self, msg):
        self.seen.append(msg)
        self.publish("cmd_vel", CmdVel(stamp=msg.stamp, source_stamp=msg.stamp, scan_stamp=0, v=msg.x, omega=0.0))


def odom(stamp, x=1.0):
    return Odometry(stamp=stamp, source_stamp=stamp, x=x, y=0.0, yaw=0.0)


class FakeClock:
    def __init__(self, t):
        self.t = t

    def __call__(self):
        return self.t


def make(max_age=1.0, clock_mode="wall", now=10**10):
    bus = MemoryBus()
    cfg = ServiceConfig(service="echo", robot="r", max_age_s=max_age, clock=clock_mode)
    svc, _ = memory_service(Echo, bus, cfg, clock=FakeClock(now))
    return bus, svc, bus.transport()


def test_messages_flow_and_are_counted():
    bus, svc, peer = make()
    out = []
    peer.subscribe("antnav/r/cmd_vel", lambda k, p: out.append(CmdVel.decode(p)))
    for i in range(3):
        peer.publish("antnav/r/odom", odom(10**10 - i, x=float(i)).encode())
    assert svc.drain() == 3
    assert [c.v for c in out] == [0.0, 1.0, 2.0]
    h = svc.health()
    assert h.msgs_in == {"odom": 3} and h.msgs_out == {"cmd_vel": 3}


def test_bad_payloads_are_counted_and_dropped_without_stopping():
    bus, svc, peer = make()
    peer.publish("antnav/r/odom", b"\x00garbage")
    peer.publish("antnav/r/odom", CmdVel(stamp=1, source_stamp=0, scan_stamp=0, v=0, omega=0).encode())
    peer.publish("antnav/r/odom", odom(10**10).encode())
    svc.drain()
    assert svc.decode_errors == 2
    assert len(svc.seen) == 1


def test_stale_inputs_are_refused_and_counted():
    bus, svc, peer = make(max_age=0.5, now=10 * 10**9)
    peer.publish("antnav/r/odom", odom(10 * 10**9 - 600_000_000).encode())  # 0.6 s old
    peer.publish("antnav/r/odom", odom(10 * 10**9 - 100_000_000).encode())  # 0.1 s old
    svc.drain()
    assert svc.stale_drops == 1 and len(svc.seen) == 1


def test_stamp_clock_judges_age_against_the_newest_input():
    bus, svc, peer = make(max_age=0.5, clock_mode="stamps", now=0)
    peer.publish("antnav/r/odom", odom(5 * 10**9).encode())
    peer.publish("antnav/r/odom", odom(4 * 10**9).encode())  # 1 s older than the newest
    peer.publish("antnav/r/odom", odom(5 * 10**9 + 1).encode())
    svc.drain()
    assert svc.stale_drops == 1 and len(svc.seen) == 2
    assert svc.now_ns() == 5 * 10**9 + 1


def test_latest_only_keeps_the_newest_and_counts_the_rest():
    class Latest(Echo):
        def setup(self):
            self.seen = []
            self.subscribe("odom", Odometry, self.on_odom, latest_only=True)

    bus = MemoryBus()
    svc, _ = memory_service(Latest, bus, ServiceConfig(service="echo", robot="r", max_age_s=0))
    peer = bus.transport()
    for i in range(5):
        peer.publish("antnav/r/odom", odom(i + 1, x=float(i)).encode())
    svc.drain()
    assert [m.x for m in svc.seen] == [4.0]
    assert svc.superseded == 4


def test_handler_error_is_counted_and_the_service_goes_on():
    class Fragile(Echo):
        def on_odom(self, msg):
            if msg.x < 0:
                raise RuntimeError("boom")
            super().on_odom(msg)

    bus = MemoryBus()
    svc, _ = memory_service(Fragile, bus, ServiceConfig(service="echo", robot="r", max_age_s=0))
    peer = bus.transport()
    peer.publish("antnav/r/odom", odom(1, x=-1.0).encode())
    peer.publish("antnav/r/odom", odom(2, x=1.0).encode())
    svc.drain()
    assert svc.handler_errors == 1 and len(svc.seen) == 1
    h = svc.health()
    assert h.extra["err:odom:handler:RuntimeError"] == 1
    assert h.state == "ok"  # one failure, then a success: not failing (tests/faults: a handler that keeps failing)


def test_liveliness_status_and_param_queryables():
    bus = MemoryBus()
    cfg = ServiceConfig(service="echo", robot="r", params={"gain": 2.5})
    svc, _ = memory_service(Echo, bus, cfg)
    peer = bus.transport()
    assert peer.alive("antnav/r/alive/*") == [alive_key("r", "echo")]
    [(key, payload)] = peer.query(status_key("r", "echo"))
    h = Health.decode(payload)
    assert h.service == "echo" and h.robot == "r"
    [(key, payload)] = peer.query(param_key("r", "echo"))
    assert msgpack.unpackb(payload)["params"] == {"gain": 2.5}
    svc.transport.close()
    assert peer.alive("antnav/r/alive/*") == []


def test_rate_limited_log_holds_back_and_reports_the_count(caplog):
    t = [0.0]
    rl = RateLimitedLog(logging.getLogger("antnav.t"), 1.0, clock=lambda: t[0])
    with caplog.at_level(logging.WARNING):
        assert rl(logging.WARNING, "k", "first")
        assert not rl(logging.WARNING, "k", "second")
        assert not rl(logging.WARNING, "k", "third")
        t[0] = 1.5
        assert rl(logging.WARNING, "k", "fourth")
    assert [r.getMessage() for r in caplog.records] == ["first", "fourth (+2 like it held back)"]


@pytest.mark.parametrize("pattern,key,ok", [
    ("antnav/r/**", "antnav/r/scan", True),
    ("antnav/r/**", "antnav/r/sim/lidar", True),
    ("antnav/*/alive/*", "antnav/r/alive/perception", True),
    ("antnav/*/alive/*", "antnav/r/alive/a/b", False),
    ("antnav/r/scan", "antnav/r2/scan", False),
    ("antnav/**/scan", "antnav/r/x/scan", True),
])
def test_keyexpr_matching(pattern, key, ok):
    assert keyexpr_matches(pattern, key) is ok


def parse(argv, tmp_path=None):
    parser = add_common_args(argparse.ArgumentParser())
    return config_from_args("perception", parser.parse_args(argv))


def test_config_from_flags_and_profile(tmp_path):
    prof = tmp_path / "p.yaml"
    prof.write_text("robot: bot7\nservices:\n  perception:\n    params: {resolution: 0.05, n_sectors: 36}\n")
    cfg = parse(["--profile", str(prof), "--param", "resolution=0.1", "--connect", "tcp/127.0.0.1:7447",
                 "--max-age", "0.3"])
    assert cfg.robot == "bot7"
    assert cfg.params == {"resolution": 0.1, "n_sectors": 36}
    assert cfg.connect == ("tcp/127.0.0.1:7447",) and cfg.max_age_s == 0.3
    assert cfg.multicast_enabled is False  # explicit endpoints: no multicast unless asked
    with pytest.raises(Exception):
        cfg.robot = "other"  # frozen


@pytest.mark.parametrize("kwargs,needle", [
    ({"robot": "bad name"}, "robot"),
    ({"mode": "mesh"}, "--mode"),
    ({"connect": ("127.0.0.1:7447",)}, "endpoint"),
    ({"max_age_s": -1.0}, "--max-age"),
    ({"zenoh_config": "/nonexistent.json5"}, "--config"),
])
def test_config_validation_names_the_problem(kwargs, needle):
    with pytest.raises(ConfigError, match=needle):
        ServiceConfig(service="perception", **kwargs)


def test_bad_profile_is_a_config_error(tmp_path):
    prof = tmp_path / "p.yaml"
    prof.write_text("services: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        parse(["--profile", str(prof)])



# ------------------------------------------------------------------ delivery: at once when idle, else queued
class Recording(Service):
    """Keeps (seq, thread) per odom message; `gate` holds the first handler until it is set; flags
    any handler that starts while another is running."""

    name = "recording"

    def __init__(self, config, transport, gate=None):
        super().__init__(config, transport)
        self.gate = gate
        self.seen: list[tuple[int, int]] = []
        self.overlaps = 0
        self._busy = False
        self.first_started = threading.Event()

    def setup(self):
        self.subscribe("odom", Odometry, self.on_odom, check_age=False)

    def on_odom(self, msg):
        if self._busy:
            self.overlaps += 1
        self._busy = True
        self.first_started.set()
        if self.gate is not None and not self.seen:
            self.gate.wait(5.0)
        self.seen.append((msg.stamp, threading.get_ident()))
        self._busy = False


def _running(svc):
    thread = threading.Thread(target=svc.run, kwargs={"duration_s": 20.0}, daemon=True)
    thread.start()
    assert svc.running.wait(5.0)
    _wait_warm(svc)
    return thread


def _wait_seen(svc, n, timeout_s):
    """Until the service has seen n messages (or the time is up; the caller asserts)."""
    deadline = time.monotonic() + timeout_s
    while len(svc.seen) < n and time.monotonic() < deadline:
        time.sleep(0.01)


def _stop(svc, thread):
    svc.stop()
    thread.join(5.0)
    assert not thread.is_alive()


def _wait_warm(svc, timeout_s=10.0):
    """Until the warm-up thread has let the work lock go (`running` is set before it has)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if not svc.warming and svc._shell_lock.acquire(False):
            svc._shell_lock.release()
            return
        time.sleep(0.01)
    raise AssertionError("the warm-up never let the work lock go")


def test_an_idle_service_handles_an_arrival_at_once_on_the_delivering_thread():
    bus = MemoryBus()
    svc = Recording(ServiceConfig(service="recording", robot="r"), bus.transport())
    thread = _running(svc)
    peer = bus.transport()
    at_once = 0
    for i in range(20):
        peer.publish("antnav/r/odom", odom(i + 1).encode())
        # handled before publish() returned, on this thread; the loop's own timers take the lock
        # for a moment once a second, and an arrival in that moment is queued instead
        at_once += bool(svc.seen) and svc.seen[-1] == (i + 1, threading.get_ident())
        time.sleep(0.005)
    _wait_seen(svc, 20, 5.0)
    _stop(svc, thread)
    assert at_once >= 18
    assert [seq for seq, _ in svc.seen] == list(range(1, 21))
    assert svc.overlaps == 0


def test_a_busy_service_queues_arrivals_for_its_loop_and_keeps_their_order():
    bus = MemoryBus()
    gate = threading.Event()
    svc = Recording(ServiceConfig(service="recording", robot="r"), bus.transport(), gate=gate)
    thread = _running(svc)
    peer = bus.transport()
    def first_then_last():
        peer.publish("antnav/r/odom", odom(1).encode())  # handled on this thread, held at the gate
        # straight after: the service is free but 2..6 are still queued, so 7 must queue behind them
        peer.publish("antnav/r/odom", odom(7).encode())

    first = threading.Thread(target=first_then_last)
    first.start()
    assert svc.first_started.wait(5.0)
    for i in range(2, 7):
        peer.publish("antnav/r/odom", odom(i).encode())  # returns at once: the service is busy
    assert svc.seen == []
    gate.set()
    first.join(5.0)
    _wait_seen(svc, 7, 5.0)
    _stop(svc, thread)
    assert [seq for seq, _ in svc.seen] == [1, 2, 3, 4, 5, 6, 7]
    assert {tid for _, tid in svc.seen[1:6]} == {thread.ident}  # the queued ones ran on the loop thread
    assert svc.overlaps == 0


def test_concurrent_publishers_never_run_two_handlers_at_once_and_keep_each_order():
    bus = MemoryBus()
    svc = Recording(ServiceConfig(service="recording", robot="r"), bus.transport())
    thread = _running(svc)
    per, publishers = 300, 4

    def send(k):
        peer = bus.transport()
        for i in range(per):
            peer.publish("antnav/r/odom", odom(k * 10**6 + i + 1).encode())

    senders = [threading.Thread(target=send, args=(k,)) for k in range(publishers)]
    for t in senders:
        t.start()
    for t in senders:
        t.join(20.0)
    _wait_seen(svc, per * publishers, 10.0)
    _stop(svc, thread)
    assert len(svc.seen) == per * publishers and svc.overlaps == 0
    for k in range(publishers):
        mine = [seq for seq, _ in svc.seen if seq // 10**6 == k]
        assert mine == sorted(mine) and len(mine) == per


def test_nothing_is_handled_once_the_service_has_stopped():
    bus = MemoryBus()
    svc = Recording(ServiceConfig(service="recording", robot="r"), bus.transport())
    thread = _running(svc)
    _stop(svc, thread)
    bus.transport().publish("antnav/r/odom", odom(1).encode())
    assert svc.seen == [] and not svc.running.is_set()


def test_a_backlog_does_not_hold_back_a_due_timer():
    """The loop runs due timers between queued items (a deadline stop must not wait for a backlog)."""
    class Slow(Recording):
        def setup(self):
            super().setup()
            self.timer_saw: list[int] = []
            self.every(0.02, lambda: self.timer_saw.append(len(self.seen)))

        def on_odom(self, msg):
            super().on_odom(msg)
            time.sleep(0.02)

    bus = MemoryBus()
    gate = threading.Event()
    svc = Slow(ServiceConfig(service="recording", robot="r"), bus.transport(), gate=gate)
    thread = _running(svc)
    peer = bus.transport()
    first = threading.Thread(target=peer.publish, args=("antnav/r/odom", odom(1).encode()))
    first.start()
    assert svc.first_started.wait(5.0)
    for i in range(2, 12):
        peer.publish("antnav/r/odom", odom(i).encode())  # ten queued behind the held first one
    gate.set()
    first.join(5.0)
    _wait_seen(svc, 11, 10.0)
    _stop(svc, thread)
    assert len(svc.seen) == 11
    during = [n for n in svc.timer_saw if 1 < n < 11]  # fired while queued items were still waiting
    assert len(during) >= 3, svc.timer_saw


class Linking(MemoryTransport):
    """An in-memory transport that writes down the waits of a fresh session's start."""

    def __init__(self, bus):
        super().__init__(bus)
        self.waits: list = []

    def wait_connected(self, alive_expr, timeout_s=1.0):
        self.waits.append(("connected", alive_expr))
        return True

    def wait_matched(self, key, timeout_s=1.0):
        self.waits.append(("matched", key, timeout_s))
        return True


@pytest.mark.parametrize("name,recorder_alive,probe", [
    ("echo", True, True), ("echo", False, False), ("recorder", True, False)])
def test_a_fresh_session_waits_for_the_recorders_subscription_while_one_runs(name, recorder_alive, probe):
    """Linked to the others is not enough: what it sends first must also reach a running recorder,
    whose subscription of every key alone matches `link/probe` (services/runtime/service.py)."""
    bus = MemoryBus()
    if recorder_alive:
        bus.transport().liveliness_token(alive_key("r1", "recorder"))
    net = Linking(bus)
    svc = Echo(ServiceConfig(service=name, robot="r1"), net)
    svc.name = name
    svc.run(duration_s=0.0)
    matched = [w for w in net.waits if w[0] == "matched"]
    assert net.waits[0] == ("connected", "antnav/r1/alive/*")
    if probe:
        assert len(matched) == 1 and matched[0][1] == "antnav/r1/link/probe" and 0 < matched[0][2] <= 1.5
    else:
        assert not matched
