"""The shell cannot be killed by input (in memory, every real service of the stack).

Every service is set up on an in-memory bus and each of its inputs gets garbage of every kind
(tests/faults/garbage.py), the old decoder's shape bomb included; nothing escapes, every bad
payload is counted per input and kind in the Health report, the service is not "degraded" by a
stranger's garbage, and a valid message afterwards is still handled. A handler that keeps
failing marks the service degraded (with the failing input named) until it succeeds again.
"""
from __future__ import annotations

import logging

import msgpack
import pytest

from antnav.messages import Goal, Grid, Health, Odometry
from antnav.examples import example_messages
from antnav.messages.keys import status_key, topic_key
from antnav.services.runtime import MemoryBus, ServiceConfig, memory_service
from antnav.services.runtime.service import FAILING_STREAK, Service

from .garbage import garbage_for

ROBOT = "shell"
SERVICES = {
    "lidar": ("antnav.services.lidar.service", "LidarService", {"backend": "sim"}),
    "motor": ("antnav.services.motor.service", "MotorService", {"backend": "sim"}),
    "odometry": ("antnav.services.odometry.service", "OdometryService", {}),
    "perception": ("antnav.services.perception.service", "PerceptionService", {"max_range": 1.25}),
    "mapper": ("antnav.services.mapper.service", "MapperService", {"size_cells": 100}),
    "subgoal": ("antnav.services.subgoal.service", "SubgoalService", {}),
    "planner": ("antnav.services.planner.service", "PlannerService", {"planner": "astar"}),
    "sim": ("antnav.services.sim.service", "SimService", {"scenario": "default"}),
}


def shape_bomb() -> bytes:
    """The payload of the issue: a Grid whose empty cells array claims a dimension of 2^63."""
    grid = next(m for m in example_messages() if isinstance(m, Grid))
    wire = msgpack.unpackb(grid.encode())
    wire["cells"] = {"dtype": "|i1", "shape": [0, 2 ** 63], "data": b""}
    return msgpack.packb(wire)


def make(name: str):
    import importlib

    module, cls_name, params = SERVICES[name]
    cls = getattr(importlib.import_module(module), cls_name)
    bus = MemoryBus()
    cfg = ServiceConfig(service=name, robot=ROBOT, params=params, max_age_s=0)
    svc, _ = memory_service(cls, bus, cfg)
    return svc, bus.transport()


@pytest.mark.parametrize("name", sorted(SERVICES))
def test_garbage_on_every_input_is_counted_and_nothing_escapes(name):
    svc, peer = make(name)
    topics = sorted(svc._inputs)
    assert topics, f"{name} has no input"
    sent = 0
    for k, topic in enumerate(topics):
        payloads = garbage_for(topic, 400, seed=k) + [shape_bomb()] * 5
        for payload in payloads:
            peer.publish(topic_key(ROBOT, topic), payload)
            sent += 1
            svc.drain()  # a latest-only input keeps one queued: handle each, as the loop would
    h = Health.decode(peer.query(status_key(ROBOT, name))[0][1])
    assert h.decode_errors == sent, (h.decode_errors, sent)
    per_kind = {k: v for k, v in h.extra.items() if k.startswith("err:")}
    assert sum(per_kind.values()) == sent
    assert all(k.split(":")[1] in topics for k in per_kind)  # counted per input ...
    assert len(per_kind) >= 3 * len(topics) - 2  # ... and per kind
    assert h.state == "ok" and "failing" not in h.extra  # a stranger's garbage does not degrade it
    assert svc.handler_errors == 0


def test_the_shape_bomb_on_a_latest_only_input_does_not_end_the_service():
    """The issue's failure: a decoder error other than MessageError on the sub-goal's latest-only
    grid input ended the process. Now it is counted, and the next grid is handled."""
    svc, peer = make("subgoal")
    out = []
    peer.subscribe(topic_key(ROBOT, "subgoal"), lambda _k, p: out.append(p))
    goal = Goal(stamp=1, x=5.0, y=0.0)
    peer.publish(topic_key(ROBOT, "goal"), goal.encode())
    for _ in range(30):
        peer.publish(topic_key(ROBOT, "grid"), shape_bomb())
        svc.drain()
    grid = next(m for m in example_messages() if isinstance(m, Grid))
    peer.publish(topic_key(ROBOT, "grid"), grid.encode())
    svc.drain()
    h = svc.health()
    assert h.decode_errors == 30 and len(out) == 1
    [(kind, n)] = [(k, v) for k, v in h.extra.items() if k.startswith("err:grid:")]
    assert n == 30  # "err:grid:array_mismatch" with the new decoder, "err:grid:ValueError" with the old


def test_garbage_never_takes_the_place_of_a_good_message_on_a_latest_only_input():
    """A latest-only input keeps only the newest message of a backlog: a stranger's garbage that
    arrives after a good grid must not supersede it (it would stall a lockstep run, and drop a
    cycle in real time)."""
    svc, peer = make("subgoal")
    out = []
    peer.subscribe(topic_key(ROBOT, "subgoal"), lambda _k, p: out.append(p))
    peer.publish(topic_key(ROBOT, "goal"), Goal(stamp=1, x=5.0, y=0.0).encode())
    svc.drain()
    grid = next(m for m in example_messages() if isinstance(m, Grid))
    peer.publish(topic_key(ROBOT, "grid"), grid.encode())  # queued, not yet handled ...
    for payload in garbage_for("grid", 50, seed=3):  # ... when the garbage arrives
        peer.publish(topic_key(ROBOT, "grid"), payload)
    svc.drain()
    assert len(out) == 1 and svc.superseded == 0 and svc.decode_errors == 50


class Fragile(Service):
    name = "fragile"

    def setup(self):
        self.fail = True
        self.handled = 0
        self.subscribe("odom", Odometry, self.on_odom)

    def on_odom(self, msg):
        if self.fail:
            raise RuntimeError("cannot use this")
        self.handled += 1


def test_a_handler_that_keeps_failing_is_reported_degraded_until_it_succeeds(caplog):
    bus = MemoryBus()
    svc, _ = memory_service(Fragile, bus, ServiceConfig(service="fragile", robot=ROBOT, max_age_s=0))
    peer = bus.transport()
    odom = Odometry(stamp=1, source_stamp=1, x=0.0, y=0.0, yaw=0.0)
    with caplog.at_level(logging.ERROR, logger="antnav.fragile"):
        for i in range(FAILING_STREAK - 1):
            peer.publish(topic_key(ROBOT, "odom"), odom.encode())
            svc.drain()
        assert svc.health().state == "ok"  # failed, but not yet "keeps failing"
        for i in range(200):
            peer.publish(topic_key(ROBOT, "odom"), odom.encode())
            svc.drain()
    h = svc.health()
    assert h.state == "degraded" and h.extra["failing"] == "odom"
    assert h.extra["err:odom:handler:RuntimeError"] == FAILING_STREAK - 1 + 200
    assert svc.handler_errors == FAILING_STREAK - 1 + 200
    # logged, rate-limited: one line per period for the input and kind, not one per failure
    assert 1 <= len([r for r in caplog.records if "handler failed" in r.getMessage()]) <= 2
    svc.fail = False
    peer.publish(topic_key(ROBOT, "odom"), odom.encode())
    svc.drain()
    h = svc.health()
    assert h.state == "ok" and "failing" not in h.extra and svc.handled == 1


def test_a_failing_posted_call_or_timer_is_counted_and_the_loop_goes_on():
    bus = MemoryBus()
    svc, _ = memory_service(Fragile, bus, ServiceConfig(service="fragile", robot=ROBOT, max_age_s=0))

    def boom():
        raise ValueError("a device thread handed over something odd")

    svc.post(boom)
    svc.post(lambda: setattr(svc, "fail", False))
    assert svc.drain() == 2
    assert svc.fail is False and svc.handler_errors == 1
    assert svc.health().extra["err:boom:call:ValueError"] == 1
