"""`antnav foxglove` serving a lockstep `antnav sim`, both as a user starts them, on 127.0.0.1.

The sim runs with --wait-goal, so the run starts with the goal the viewer publishes; a lockstep run
is deterministic, so it must give exactly the trajectory of the in-process runner driven to that
goal, whatever the viewers do meanwhile (a client that stops reading, a hundred that come and go).
"""
from __future__ import annotations

import asyncio
import dataclasses
import json
import os
import re
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from antnav.foxglove.export import export_foxglove
from antnav.messages import decode_any
from antnav.services.sim.scenario import Goal as ScenarioGoal
from antnav.services.sim.scenario import load_scenario
from antnav.stack.inprocess import run_inprocess
from antnav.stack.summary import read_run
from tests.foxglove_util import (Decoders, FoxgloveWsClient, channel_schema, compare_export, grid_codes, path_points,
                                 scan_ranges)
from tests.netutil import endpoint, free_port, stop, wait_for

ROBOT = "sim"
SCENARIO = "default"
GOAL = (4.8, 0.0)  # short of the scenario's goal (7.5, 0), between its boxes
TOLERANCE = 0.2  # the bridge's default for a pose without one
CHURN = 100
HERE = Path(__file__).resolve().parent


@dataclasses.dataclass
class Live:
    folder: Path
    port: int
    ws_port: int
    sim: subprocess.Popen
    bridge: subprocess.Popen

    @property
    def url(self) -> str:
        return f"ws://127.0.0.1:{self.ws_port}"

    @property
    def recording(self) -> str:
        return str(self.folder / "run.mcap")

    def finish(self, timeout: float = 300) -> tuple[dict, dict]:
        """Wait for the sim's end, stop the bridge; (sim summary, bridge counters)."""
        self.sim.wait(timeout=timeout)
        stop(self.bridge, timeout=15)
        sim_out = (self.folder / "sim.out").read_text()
        lines = [ln for ln in sim_out.splitlines() if ln.startswith("{")]
        assert lines, (self.folder / "sim.err").read_text()[-3000:]
        bridge_out = (self.folder / "bridge.out").read_text()
        found = re.findall(r"antnav foxglove: stopped (\{.*\})", bridge_out)
        assert found, bridge_out[-3000:]
        return json.loads(lines[-1]), json.loads(found[-1])


def start_live(folder: Path) -> Live:
    port, ws_port = free_port(), free_port()
    py = [sys.executable, "-m", "antnav.cli"]
    sim = subprocess.Popen(py + ["sim", "--scenario", SCENARIO, "--lockstep", "--wait-goal", "--no-plot", "--json",
                                 "--quiet", "--port", str(port), "--record", str(folder / "run.mcap")],
                           cwd=folder, stdin=subprocess.DEVNULL, stdout=open(folder / "sim.out", "wb"),
                           stderr=open(folder / "sim.err", "wb"))
    bridge = subprocess.Popen(py + ["foxglove", "--robot", ROBOT, "--connect", endpoint(port),
                                    "--listen", "tcp/127.0.0.1:0", "--port", str(ws_port)],
                              cwd=folder, stdin=subprocess.DEVNULL, stdout=open(folder / "bridge.out", "wb"),
                              stderr=subprocess.STDOUT)

    def serving():
        with socket.socket() as s:
            return s.connect_ex(("127.0.0.1", ws_port)) == 0
    if not wait_for(serving, 120, period=0.2):
        stop(sim)
        stop(bridge)
        pytest.fail("the bridge did not serve: " + (folder / "bridge.out").read_text()[-3000:])
    return Live(folder, port, ws_port, sim, bridge)


@pytest.fixture(scope="module")
def expected_states():
    """The in-process lockstep run driven to the viewer's goal: the trajectory the stack must give."""
    scenario = dataclasses.replace(load_scenario(SCENARIO), goal=ScenarioGoal(GOAL[0], GOAL[1], TOLERANCE))
    run = run_inprocess(scenario)
    assert run.summary["reached"] and run.summary["collisions"] == 0
    return np.array([(m.stamp, m.x, m.y, m.yaw) for m in run.states])


def recorded_states(path: str) -> np.ndarray:
    return np.array([(m.stamp, m.x, m.y, m.yaw) for _t, m in read_run(path, ROBOT)["sim/state"]])


def recorded(path: str, topic: str) -> list:
    from antnav.services.runtime.mcapfile import iter_messages

    return [(c, decode_any(m.data)) for c, m in iter_messages(path, topics=[f"antnav/{ROBOT}/{topic}"])]


def pose_goal(x: float, y: float, frame: str = "odom") -> bytes:
    return json.dumps({"timestamp": {"sec": 0, "nsec": 0}, "frame_id": frame,
                       "pose": {"position": {"x": x, "y": y, "z": 0.0},
                                "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}}).encode()


# ------------------------------------------------------------------------------ the Python viewer
WATCH = ["/scan", "/grid", "/path", "/tf", "/log", "/antnav/event", "/antnav/sim/state"]


async def stalled_client(url: str) -> FoxgloveWsClient:
    """A client with a tiny receive buffer that subscribes to every channel and then never reads."""
    host, port = url.split("//")[1].split(":")
    sock = socket.socket()
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.connect((host, int(port)))
    c = await FoxgloveWsClient(url).connect(sock=sock, max_queue=1)
    await c.wait_channels(WATCH, 60)
    await c.subscribe(sorted(c.channels))
    return c


async def churn(url: str, times: int, progress: list) -> int:
    """Connect, subscribe to the scan, disconnect: `times` times; every fourth goes without a goodbye."""
    done = 0
    for i in range(times):
        progress[0] = done
        c = await FoxgloveWsClient(url).connect()
        await c.wait_channels(["/scan"], 30)
        await c.subscribe(["/scan"])
        if i % 4 == 3:
            c.ws.transport.abort()
        else:
            await c.close()
        done += 1
    return done


async def viewer_session(url: str) -> dict:
    dec = Decoders()
    main = await FoxgloveWsClient(url).connect()
    await main.wait_channels(WATCH, 60)
    stalled = await stalled_client(url)
    await main.subscribe(WATCH)
    refused = await main.advertise("/cmd_vel", "antnav.CmdVel")
    await main.publish(refused, b'{"v": 1.0, "omega": 0.0}')
    goal = await main.advertise("/set_goal", "foxglove.PoseInFrame")
    await main.publish(goal, pose_goal(1.0, 1.0, frame="map"))  # refused: unknown frame
    await main.publish(goal, pose_goal(*GOAL))
    seen: dict[str, list] = {}
    progress = [0]
    churn_task = None
    finished = None
    while finished is None:
        ch, log_time, data = await main.next_message(300)
        msg = dec.decode(*channel_schema(ch), data)
        seen.setdefault(ch["topic"], []).append(msg)
        if ch["topic"] == "/scan" and churn_task is None:  # the run is going: start the coming and going
            churn_task = asyncio.create_task(churn(url, CHURN, progress))
        if ch["topic"] == "/antnav/event" and msg["kind"] == "run_finished":
            finished = msg["data"]
    during = progress[0]  # connections made while the run went on (reported, not judged: timing)
    churned = await asyncio.wait_for(churn_task, 300)
    # still serving after all that: a new client is greeted and offered every channel
    fresh = await FoxgloveWsClient(url).connect()
    await fresh.wait_channels(WATCH, 30)
    for c in (fresh, main):
        await c.close()
    stalled.ws.transport.abort()
    return {"channels": main.channels, "subprotocol": main.ws.subprotocol, "seen": seen, "finished": finished,
            "churned": churned, "churned_during_run": during, "statuses": [s["message"] for s in main.statuses]}


@pytest.fixture(scope="module")
def python_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("foxglove-python")
    live = start_live(folder)
    try:
        session = asyncio.run(asyncio.wait_for(viewer_session(live.url), 600))
        summary, counters = live.finish()
    finally:
        stop(live.sim)
        stop(live.bridge)
    return {"session": session, "summary": summary, "bridge": counters, "recording": live.recording}


def test_python_client_sees_the_channels_and_schemas(python_run):
    s = python_run["session"]
    assert s["subprotocol"] == "foxglove.sdk.v1"
    kinds = {t: (c["schemaName"], c["encoding"], c["schemaEncoding"]) for t, c in s["channels"].items()}
    assert kinds["/scan"] == ("foxglove.LaserScan", "protobuf", "protobuf")
    assert kinds["/grid"] == ("foxglove.Grid", "protobuf", "protobuf")
    assert kinds["/path"] == ("foxglove.SceneUpdate", "protobuf", "protobuf")
    assert kinds["/tf"] == ("foxglove.FrameTransforms", "protobuf", "protobuf")
    assert kinds["/log"] == ("foxglove.Log", "protobuf", "protobuf")
    assert kinds["/antnav/sim/state"] == ("antnav.SimState", "json", "jsonschema")


def test_python_client_decodes_what_the_stack_published(python_run):
    """Scans, grids and paths as served equal the antnav messages recorded in the same run."""
    seen = python_run["session"]["seen"]
    rec = read_run(python_run["recording"], ROBOT)
    scans = {m.stamp: m for _t, m in rec["scan"]}
    grids = {m.stamp: m for _t, m in rec["grid"]}
    paths = {m.stamp: m for _t, m in rec["path"]}
    assert len(seen["/scan"]) > 50 and len(seen["/path"]) > 50
    for fg in seen["/scan"]:
        src = scans[fg.timestamp.seconds * 10**9 + fg.timestamp.nanos]
        a, b = scan_ranges(fg), src.ranges.astype(np.float64)
        assert a.shape == b.shape and np.all((a == b) | (np.isnan(a) & np.isnan(b)))
    for fg in seen["/grid"]:
        np.testing.assert_array_equal(grid_codes(fg), grids[fg.timestamp.seconds * 10**9 + fg.timestamp.nanos].cells)
    for fg in seen["/path"]:
        ts = fg.entities[0].timestamp
        np.testing.assert_array_equal(path_points(fg), paths[ts.seconds * 10**9 + ts.nanos].waypoints.astype(np.float64))


def test_the_goal_the_client_publishes_is_reached(python_run, expected_states):
    s, summary = python_run["session"], python_run["summary"]
    assert s["finished"]["reached"] is True and summary["reached"] and summary["collisions"] == 0
    assert s["finished"]["distance_to_goal_m"] <= TOLERANCE  # the run's end as the viewer got it
    states = s["seen"]["/antnav/sim/state"]
    assert len(states) > 50 and states[0]["distance_to_goal"] > 4.0  # the viewer watched it get there
    rec = read_run(python_run["recording"], ROBOT)
    taken = [m for _t, m in rec["event"] if m.kind == "goal"]  # the sim says it took the viewer's goal
    assert [(m.data["x"], m.data["y"], m.data["goal_id"]) for m in taken] == [(GOAL[0], GOAL[1], 1)]
    np.testing.assert_array_equal(recorded_states(python_run["recording"]), expected_states)


def test_only_the_goal_topic_may_be_published(python_run):
    counters, statuses = python_run["bridge"], python_run["session"]["statuses"]
    assert counters["refused_channels"] == 1 and counters["refused_messages"] == 1
    assert counters["refused_goals"] == 1 and counters["goals_sent"] == 1
    assert any("/cmd_vel" in text for text in statuses) and any("frame 'map'" in text for text in statuses)
    # the only goal on the robot's network is the accepted one (the refused one would have had another place)
    goals = {(m.x, m.y, m.goal_id) for _c, m in recorded(python_run["recording"], "goal")}
    assert goals == {(GOAL[0], GOAL[1], 1)}


def test_viewers_that_stall_or_come_and_go_do_not_disturb_the_stages(python_run, expected_states):
    """The stalled client filled its queue (the SDK said so) and a hundred clients came and went, yet the
    lockstep run is the in-process run cycle for cycle (a stage held back would have made the sim step
    without its command), and the bridge still serves a new client."""
    s, counters = python_run["session"], python_run["bridge"]
    assert s["churned"] == CHURN
    assert counters["clients_seen"] >= CHURN + 2
    assert counters["client_outbox_full"] >= 1
    np.testing.assert_array_equal(recorded_states(python_run["recording"]), expected_states)
    print(f"connections during the run: {s['churned_during_run']} of {CHURN}; bridge counters: {counters}")


def test_export_of_the_fresh_recording_decodes_field_by_field(python_run, tmp_path):
    out = tmp_path / "run-foxglove.mcap"
    result = export_foxglove(python_run["recording"], str(out))
    assert result.report.complete and result.undecodable == 0
    counts = compare_export(python_run["recording"], str(out))
    cycles = python_run["summary"]["cycles"]
    assert counts["/scan"] >= cycles and counts["/grid"] >= cycles and counts["/path"] >= cycles
    assert counts["/tf"] > 0 and counts["/log"] > 0


# ------------------------------------------------------------------------------ the reference JavaScript client
def test_reference_javascript_client_watches_and_drives_the_robot(tmp_path, expected_states):
    node, npm = shutil.which("node"), shutil.which("npm")
    if not node or not npm:
        pytest.skip("node and npm are needed for the @foxglove/ws-protocol client test; not found on PATH")
    modules = tmp_path / "js"
    install = subprocess.run([npm, "install", "--prefix", str(modules), "--no-audit", "--no-fund",
                              "@foxglove/ws-protocol", "ws", "protobufjs"], capture_output=True, text=True, timeout=600)
    assert install.returncode == 0, install.stderr[-3000:]
    live = start_live(tmp_path)
    try:
        script = subprocess.run([node, str(HERE / "foxglove_node_client.js"), live.url, str(GOAL[0]), str(GOAL[1]),
                                 "400"], capture_output=True, text=True, timeout=450,
                                env={**os.environ, "NODE_PATH": str(modules / "node_modules")})
        summary, counters = live.finish()
    finally:
        stop(live.sim)
        stop(live.bridge)
    lines = [ln for ln in script.stdout.splitlines() if ln.startswith("{")]
    assert lines, script.stdout[-2000:] + script.stderr[-2000:]
    seen = json.loads(lines[-1])
    assert script.returncode == 0 and not seen["errors"], seen["errors"]
    assert seen["subprotocol"] == "foxglove.sdk.v1"
    assert seen["channels"]["/scan"]["schemaName"] == "foxglove.LaserScan"
    assert seen["channels"]["/scan"]["encoding"] == "protobuf"
    assert seen["channels"]["/path"]["schemaName"] == "foxglove.SceneUpdate"
    assert seen["channels"]["/antnav/sim/state"]["encoding"] == "json"
    first = seen["scans"][0]
    assert first["frame"] == "laser" and first["n"] == 720 and first["finite"] > 0
    assert np.isclose(first["end"] - first["start"], 719 * 2 * np.pi / 720)
    assert seen["decoded"]["/scan"] > 50 and seen["paths"] > 50 and seen["path_points_max"] >= 2
    # the decoded scan equals the recorded one
    scans = {m.stamp: m for _t, m in read_run(live.recording, ROBOT)["scan"]}
    src = scans[first["stamp"]]
    served = np.array([float(v) for v in first["first"]])  # "Infinity" and "NaN" as JavaScript writes them
    assert np.array_equal(served, src.ranges[:8].astype(np.float64), equal_nan=True)
    assert seen["finished"]["reached"] is True and summary["reached"]
    assert seen["finished"]["distance_to_goal_m"] <= TOLERANCE and seen["decoded"]["/antnav/sim/state"] > 50
    assert counters["goals_sent"] == 1 and counters["refused_channels"] == 1 and counters["refused_messages"] == 1
    assert any("refused client channel '/cmd_vel'" in s for s in seen["statuses"])
    np.testing.assert_array_equal(recorded_states(live.recording), expected_states)
