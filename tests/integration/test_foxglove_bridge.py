"""The live bridge on an in-memory bus, served on 127.0.0.1 and read by a protocol client over websockets."""
from __future__ import annotations

import asyncio
import json
import threading

import numpy as np
import pytest

from antnav.foxglove.service import BridgeParams, FoxgloveBridge
from antnav.messages import Event, Goal
from antnav.examples import example_messages
from antnav.services.runtime import MemoryBus, ServiceConfig
from tests.foxglove_util import Decoders, FoxgloveWsClient, channel_schema, grid_codes, scan_ranges
from tests.netutil import wait_for

ROBOT = "r1"


@pytest.fixture
def bridge():
    """A bridge on an in-memory bus, its loop on a thread, serving on a free port of 127.0.0.1."""
    bus = MemoryBus()
    svc = FoxgloveBridge(ServiceConfig(service="foxglove", robot=ROBOT), bus.transport(),
                         params=BridgeParams(port=0, health_period_s=0.2))
    thread = threading.Thread(target=svc.run, daemon=True)
    thread.start()
    assert wait_for(lambda: svc.running.is_set() and svc.port, 20)
    yield svc, bus
    svc.stop()
    thread.join(timeout=10)
    assert not thread.is_alive()


def url(svc) -> str:
    return f"ws://127.0.0.1:{svc.port}"


def publish_examples(bus, stamp: int = 10) -> list:
    out = bus.transport()
    msgs = example_messages(stamp)
    for m in msgs:
        if m.TYPE != "Health":
            out.publish(f"antnav/{ROBOT}/{m.TOPIC}", m.encode())
    return msgs


def run(coro):
    return asyncio.run(asyncio.wait_for(coro, 60))


def test_known_topics_are_advertised_with_their_schemas_before_any_message(bridge):
    svc, _bus = bridge

    async def session():
        c = await FoxgloveWsClient(url(svc)).connect()
        await c.wait_channels(["/scan", "/grid", "/tf", "/pose", "/path", "/subgoal", "/goal", "/log", "/health",
                               "/antnav/sim/state", "/antnav/cmd_vel"], 20)
        await c.close()
        return c

    c = run(session())
    assert c.ws.subprotocol == "foxglove.sdk.v1"
    assert "clientPublish" in c.server_info["capabilities"]
    assert c.server_info["supportedEncodings"] == ["json"]
    kinds = {t: (ch["schemaName"], ch["encoding"]) for t, ch in c.channels.items()}
    assert kinds["/scan"] == ("foxglove.LaserScan", "protobuf")
    assert kinds["/grid"] == ("foxglove.Grid", "protobuf")
    assert kinds["/tf"] == ("foxglove.FrameTransforms", "protobuf")
    assert kinds["/path"] == kinds["/subgoal"] == kinds["/goal"] == ("foxglove.SceneUpdate", "protobuf")
    assert kinds["/log"] == ("foxglove.Log", "protobuf")
    assert kinds["/antnav/sim/state"] == ("antnav.SimState", "json")
    assert "distance_to_goal" in json.loads(c.channels["/antnav/sim/state"]["schema"])["properties"]


def test_subscribed_channels_carry_the_messages_and_unwatched_ones_cost_nothing(bridge):
    svc, bus = bridge
    dec = Decoders()

    async def session():
        c = await FoxgloveWsClient(url(svc)).connect()
        await c.wait_channels(["/scan", "/grid"], 20)
        await c.subscribe(["/scan", "/grid"])
        assert wait_for(lambda: {"scan", "grid"} <= set(svc._zenoh_subs), 20)  # now received
        before = svc.unwatched
        msgs = await asyncio.to_thread(publish_examples, bus)
        got = {}
        while len(got) < 2:
            ch, _t, data = await c.next_message(20)
            got[ch["topic"]] = dec.decode(*channel_schema(ch), data)
        await c.close()
        return msgs, got, before

    msgs, got, before = run(session())
    scan, grid = msgs[0], msgs[3]
    ranges = scan_ranges(got["/scan"])
    ok = np.isfinite(scan.ranges)
    np.testing.assert_array_equal(ranges[ok], scan.ranges[ok])
    assert np.array_equal(np.isnan(ranges), np.isnan(scan.ranges)) and np.array_equal(np.isinf(ranges), np.isinf(scan.ranges))
    np.testing.assert_array_equal(grid_codes(got["/grid"]), grid.cells)
    assert wait_for(lambda: svc.sent >= 2, 10)
    # the scan's and the grid's other channels (their JSON) found no subscriber: not converted
    assert svc.unwatched - before >= 2
    # topics nobody watches do not even reach the bridge (but the goal and the odometry, always)
    assert wait_for(lambda: svc.msgs_in.get("odom") == 1, 10)
    assert svc.msgs_in["scan"] == svc.msgs_in["grid"] == 1
    assert "cmd_vel" not in svc.msgs_in and "path" not in svc.msgs_in
    assert svc.health_extra()["topics_received"] == "goal grid odom scan"


def test_a_topic_is_let_go_a_while_after_its_last_viewer_leaves(bridge, monkeypatch):
    import antnav.foxglove.service as service

    svc, _bus = bridge
    monkeypatch.setattr(service, "UNWATCH_GRACE_S", 0.0)

    async def session():
        c = await FoxgloveWsClient(url(svc)).connect()
        await c.wait_channels(["/path"], 20)
        await c.subscribe(["/path"])
        assert wait_for(lambda: "path" in svc._zenoh_subs, 20)
        await c.close()

    run(session())
    assert wait_for(lambda: "path" not in svc._zenoh_subs, 20)
    assert set(svc._zenoh_subs) == {"goal", "odom"}


def test_only_goals_may_be_published_and_each_becomes_an_antnav_goal_with_the_next_id(bridge):
    svc, bus = bridge
    outside = bus.transport()
    outside.publish(f"antnav/{ROBOT}/goal", Goal(stamp=5, x=9.0, y=9.0, goal_id=4).encode())  # someone's goal
    outside.publish(f"antnav/{ROBOT}/odom", example_messages()[2].encode())  # x 1.5, y -2, yaw 0.3
    assert wait_for(lambda: svc.goal_seen == 4 and svc.robot_pose is not None, 10)

    async def session():
        c = await FoxgloveWsClient(url(svc)).connect()
        bad = await c.advertise("/cmd_vel", "antnav.CmdVel")
        await c.publish(bad, b'{"v": 1.0, "omega": 0.0}')
        wrong = await c.advertise("/set_goal", "std_msgs/String")
        await c.publish(wrong, b'{"data": "go"}')
        goal = await c.advertise("/set_goal", "foxglove.PoseInFrame")
        await c.publish(goal, b'{"frame_id": "map", "pose": {"position": {"x": 1, "y": 2}}}')  # unknown frame
        await c.publish(goal, json.dumps({"frame_id": "odom", "pose": {"position": {"x": 3.0, "y": -1.0, "z": 0}}}).encode())
        await c.publish(goal, json.dumps({"frame_id": "base_link", "pose": {"position": {"x": 1.0, "y": 0.0}}}).encode())
        plain = await c.advertise("/set_goal", "antnav.Goal")
        await c.publish(plain, b'{"x": -2, "y": 0.5, "tolerance": 0.4}')
        while not any("goal 7 from the viewer" in s["message"] for s in c.statuses):
            await c._read_one()
        await c.close()
        return c.statuses

    statuses = run(session())
    goals = [Goal.decode(p) for k, p in bus.published if k == f"antnav/{ROBOT}/goal"]
    sent = [g for g in goals if g.goal_id > 4]
    first = {}
    for g in sent:
        first.setdefault(g.goal_id, g)
    assert sorted(first) == [5, 6, 7]
    assert (first[5].x, first[5].y, first[5].tolerance) == (3.0, -1.0, 0.2)
    assert np.isclose(first[6].x, 1.5 + np.cos(0.3)) and np.isclose(first[6].y, -2.0 + np.sin(0.3))
    assert (first[7].x, first[7].y, first[7].tolerance) == (-2.0, 0.5, 0.4)
    assert all(g.stamp == 12 for g in first.values())  # the robot's clock: the newest stamp the bridge saw
    assert not any(k.endswith("/cmd_vel") for k, _ in bus.published)
    assert (svc.refused_channels, svc.refused_messages, svc.refused_goals) == (2, 2, 1)
    assert any("refused client channel '/cmd_vel'" in s["message"] for s in statuses)
    assert any("goal 7 from the viewer" in s["message"] for s in statuses)
    events = [Event.decode(p) for k, p in bus.published if k == f"antnav/{ROBOT}/event"]
    assert [e.kind for e in events if e.kind != "params"] == ["goal_from_viewer"] * 3  # one per goal


def test_the_viewer_goal_is_repeated_until_a_newer_goal_appears(bridge):
    svc, bus = bridge

    async def session():
        c = await FoxgloveWsClient(url(svc)).connect()
        goal = await c.advertise("/set_goal", "antnav.Goal")
        await c.publish(goal, b'{"x": 1, "y": 1}')
        await c.close()

    run(session())
    key = f"antnav/{ROBOT}/goal"
    assert wait_for(lambda: sum(1 for k, _ in bus.published if k == key) >= 3, 20)  # the first and two repeats
    assert {Goal.decode(p).goal_id for k, p in bus.published if k == key} == {1}
    bus.transport().publish(key, Goal(stamp=1, x=0.0, y=0.0, goal_id=2).encode())  # a newer goal, from elsewhere
    assert wait_for(lambda: svc.goal_seen == 2, 10)
    count = sum(1 for k, _ in bus.published if k == key)
    svc._repeat_goal()  # the repeat timer's work: nothing to repeat once a newer goal is in force
    assert sum(1 for k, _ in bus.published if k == key) == count


def test_a_view_only_bridge_refuses_every_publication():
    bus = MemoryBus()
    svc = FoxgloveBridge(ServiceConfig(service="foxglove", robot=ROBOT), bus.transport(),
                         params=BridgeParams(port=0, accept_goals=False))
    thread = threading.Thread(target=svc.run, daemon=True)
    thread.start()
    try:
        assert wait_for(lambda: svc.running.is_set() and svc.port, 20)

        async def session():
            c = await FoxgloveWsClient(url(svc)).connect()
            await c.wait_channels(["/scan"], 20)
            goal = await c.advertise("/set_goal", "antnav.Goal")
            await c.publish(goal, b'{"x": 1, "y": 1}')
            while not any("Unknown channel" in s["message"] for s in c.statuses):  # the SDK's answer to it
                await c._read_one()
            await c.close()
            return c

        c = run(session())
        assert "clientPublish" not in c.server_info["capabilities"]
        assert svc.goals_sent == 0
        assert not any(k.endswith("/goal") for k, _ in bus.published)
    finally:
        svc.stop()
        thread.join(timeout=10)


def test_bad_payloads_are_counted_and_the_simulator_topics_are_offered(bridge):
    svc, bus = bridge

    async def session():
        c = await FoxgloveWsClient(url(svc)).connect()
        await c.wait_channels(["/sim/scan", "/antnav/sim/scan", "/scan"], 20)
        await c.subscribe(["/scan"])
        assert wait_for(lambda: "scan" in svc._zenoh_subs, 20)
        out = bus.transport()
        out.publish(f"antnav/{ROBOT}/scan", b"\x93not a message")
        out.publish(f"antnav/{ROBOT}/scan", example_messages()[3].encode())  # a Grid where a Scan goes
        out.publish(f"antnav/{ROBOT}/scan", example_messages()[0].encode())
        ch, _t, _data = await c.next_message(20)  # the good one still comes through
        await c.close()
        return c, ch

    c, ch = run(session())
    assert ch["topic"] == "/scan" and svc.decode_errors == 2 and svc.map_errors == 0
    assert c.channels["/sim/scan"]["schemaName"] == "foxglove.LaserScan"


def test_the_health_table_lists_the_services_that_answer(bridge):
    svc, _bus = bridge
    dec = Decoders()

    async def session():
        c = await FoxgloveWsClient(url(svc)).connect()
        await c.wait_channels(["/health"], 20)
        await c.subscribe(["/health"])
        ch, _t, data = await c.next_message(20)
        await c.close()
        return dec.decode(*channel_schema(ch), data)

    table = run(session())
    rows = {r["service"]: r for r in table["services"]}
    assert rows["foxglove"]["state"] == "ok" and rows["foxglove"]["pid"] > 0


def test_command_line_errors_are_one_line():
    import socket
    import subprocess
    import sys

    from tests.netutil import endpoint, free_port

    base = [sys.executable, "-m", "antnav.cli", "foxglove", "--robot", ROBOT, "--connect", endpoint(free_port()),
            "--multicast", "off"]
    bad = subprocess.run(base + ["--port", "70000"], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "port must be 0..65535" in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        busy = subprocess.run(base + ["--port", str(taken.getsockname()[1])], capture_output=True, text=True,
                              timeout=120)
    assert busy.returncode == 2 and "cannot serve on 127.0.0.1" in busy.stderr  # as every session that cannot open
    assert "Traceback" not in busy.stderr


def test_fast_topics_are_thinned_by_their_stamps_and_events_never(bridge):
    from antnav.messages import Event, Odometry

    svc, bus = bridge
    dec = Decoders()
    ms = 1_000_000

    async def session():
        c = await FoxgloveWsClient(url(svc)).connect()
        await c.wait_channels(["/pose", "/log"], 20)
        await c.subscribe(["/pose", "/log"])
        assert wait_for(lambda: "event" in svc._zenoh_subs, 20)
        out = bus.transport()
        for stamp in [i * 10 * ms for i in range(10)] + [5 * ms]:  # 100 Hz, then a stamp that went back
            out.publish(f"antnav/{ROBOT}/odom", Odometry(stamp=stamp, source_stamp=stamp, x=stamp / 1e9, y=0.0,
                                                         yaw=0.0).encode())
        for i in range(5):  # five events at once: each one a log line
            out.publish(f"antnav/{ROBOT}/event", Event(stamp=90 * ms, source="t", kind=f"k{i}", severity="info").encode())
        poses, logs = [], []
        while len(logs) < 5:
            ch, _t, data = await c.next_message(20)
            msg = dec.decode(*channel_schema(ch), data)
            (poses if ch["topic"] == "/pose" else logs).append(msg)
        await c.close()
        return poses, logs

    poses, logs = run(session())
    assert svc.params.max_hz == 20.0
    assert [p.timestamp.nanos for p in poses] == [0, 50 * ms, 5 * ms]
    assert [m.message for m in logs] == [f"k{i}" for i in range(5)]
    assert svc.decimated == 8
