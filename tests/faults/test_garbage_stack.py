"""Garbage at 50 Hz on every topic of a running stack (tests/faults/garbage.py).

The stack runs in lockstep (deterministic, so the run with garbage can be compared with the
garbage-free in-process runner). From the first scan to the end of the run, a stranger publishes
one refused payload on every data topic every 20 ms. Afterwards: every service is alive and was
never restarted, each counted the garbage on its inputs, the goal is reached with no collision,
the robot's recorded trajectory is exactly the garbage-free one, and the summary, read back from
a recording that holds all the garbage, is correct.
"""
from __future__ import annotations

import threading
import time

import numpy as np

from antnav.messages.keys import topic_key
from antnav.stack.inprocess import run_inprocess
from antnav.stack.summary import read_run, run_summary

from .garbage import TOPICS, garbage_for
from ..netutil import wait_for
from .stackutil import SERVICES, health, stack

ROBOT = "garbage"
RATE_HZ = 50.0


def test_garbage_on_every_topic_changes_nothing(tmp_path):
    record = str(tmp_path / "garbage.mcap")
    payloads = {t: garbage_for(t, 3000, seed=k) for k, t in enumerate(TOPICS)}
    sent = {t: 0 for t in TOPICS}
    with stack("default", record, ROBOT, lockstep=True) as (st, net, watch):
        scans = []
        net.subscribe(topic_key(ROBOT, "scan"), lambda _k, p: scans.append(1))
        assert wait_for(lambda: scans, 240), "the run did not start"
        stop = threading.Event()

        def stranger():
            k, period = 0, 1.0 / RATE_HZ
            t_next = time.monotonic()
            while not stop.is_set():
                for topic in TOPICS:
                    net.publish(topic_key(ROBOT, topic), payloads[topic][k % len(payloads[topic])])
                    sent[topic] += 1
                k += 1
                t_next += period
                stop.wait(max(0.0, t_next - time.monotonic()))

        thread = threading.Thread(target=stranger, daemon=True)
        thread.start()
        try:
            assert watch.finished.wait(300), "no end of run"
        finally:
            stop.set()
            thread.join(5)
        assert wait_for(lambda: set(SERVICES) <= watch.alive, 10), watch.alive
        reports = health(net, ROBOT)
        result = watch.result
        restarts = {c.entry.name: (c.restarts, list(c.exit_codes)) for c in st.launcher.children}
    assert min(sent.values()) > 50
    assert all(r == (0, []) for r in restarts.values()), restarts  # nobody died
    reports = {name: h for name, h in reports.items() if not name.startswith("launch-")}  # the launcher's own
    assert set(reports) == set(SERVICES)
    for name, h in reports.items():
        assert h.state == "ok", (name, h.state, h.extra)
        if name != "recorder":  # the recorder keeps payloads as they arrived, it does not decode them
            assert h.decode_errors > 0, name
            assert any(k.startswith("err:") for k in h.extra), name
    assert result["reached"] is True and result["collisions"] == 0

    # the trajectory is the garbage-free one, stamp for stamp
    rec = read_run(record, ROBOT)
    recorded = {m.stamp: (m.x, m.y, m.yaw) for _t, m in rec["sim/state"]}
    reference = run_inprocess("default", seed=0)
    assert reference.states and all(recorded.get(m.stamp) == (m.x, m.y, m.yaw) for m in reference.states)

    s = run_summary(record, ROBOT)
    assert s["reached"] is True and s["collisions"] == 0 and s["reason"] == "reached"
    assert s["sim_time_s"] == result["sim_time_s"] and s["path_length_m"] == result["path_length_m"]
    assert s["cycles"] == len(reference.outputs["cmd_vel"])
    assert s["undecodable"] > 0  # the garbage is in the recording, and the summary skipped it
    assert np.isfinite(s["scan_to_cmd_ms_p50"])
