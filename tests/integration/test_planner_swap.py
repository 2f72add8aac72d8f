"""A running stack accepts a planner process being replaced: the robot stops during the gap (the
motor sees the planner's liveliness token go, or else its deadline passes), and goes on to the goal
with the new planner.

Every wait polls what the stack says (paths, events) with a generous deadline; the timing of the
stop itself is a benchmark figure, not a test window, so the test checks what the recording shows:
a stop after the last command, the robot still until the new planner plans, the goal
reached."""
from __future__ import annotations

import math
import signal
import subprocess
import sys
import threading

from antnav.messages import Event, MessageError, Path
from antnav.services.sim.scenario import load_scenario
from antnav.stack.sim import RunWatch, Stack, connect
from antnav.stack.summary import read_run
from tests.netutil import wait_for


STOPS = ("upstream_lost", "deadline_stop")  # the planner's token gone, or no command for 0.3 s


class Seen:
    """Counts the paths per planner and the motor's stops seen live."""

    def __init__(self, net, robot: str):
        self.lock = threading.Lock()
        self.paths: dict[str, int] = {}
        self.stops = 0
        net.subscribe(f"antnav/{robot}/path", self._on_path)
        net.subscribe(f"antnav/{robot}/event", self._on_event)

    def _on_path(self, _key, payload):
        try:
            name = Path.decode(payload).planner
        except MessageError:
            return
        with self.lock:
            self.paths[name] = self.paths.get(name, 0) + 1

    def _on_event(self, _key, payload):
        try:
            ev = Event.decode(payload)
        except MessageError:
            return
        if ev.kind in STOPS and ev.source == "motor":
            with self.lock:
                self.stops += 1


def test_replacing_the_planner_mid_run(tmp_path):
    scenario = load_scenario("default")

    def no_restart(profile):
        profile["services"]["planner"]["restart"] = False

    record = str(tmp_path / "swap.mcap")
    new_planner = None
    with Stack(scenario, "improved_aco", False, 0, record, robot="swap", edit_profile=no_restart) as stack:
        with connect(stack.port, "swap") as net:
            watch = RunWatch(net, "swap", None)
            seen = Seen(net, "swap")
            assert wait_for(lambda: seen.paths.get("improved_aco", 0) >= 10, 180), "the robot never got going"
            old = stack.child("planner").proc
            old.send_signal(signal.SIGTERM)
            old.wait(timeout=30)
            assert wait_for(lambda: seen.stops >= 1, 60), "the motor did not stop the wheels during the gap"
            cmd = [sys.executable, "-m", "antnav.launch.registry", "planner", "--robot", "swap", "--mode", "peer",
                   "--connect", f"tcp/127.0.0.1:{stack.port}", "--listen", "tcp/127.0.0.1:0", "--multicast", "off",
                   "--profile", stack.profile_path, "--param", "planner=astar"]
            new_planner = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=open(tmp_path / "p.log", "wb"),
                                           stderr=subprocess.STDOUT)
            try:
                assert watch.finished.wait(300), "the run did not finish after the swap"
                result = watch.result
            finally:
                new_planner.send_signal(signal.SIGTERM)
                new_planner.wait(timeout=30)
    assert result["reached"] and result["collisions"] == 0, result

    run = read_run(record, "swap")
    planners = [p.planner for _t, p in run["path"]]
    assert planners[0] == "improved_aco" and planners[-1] == "astar"
    assert set(planners) == {"improved_aco", "astar"}
    stops = [(t, ev) for t, ev in run["event"] if ev.kind in STOPS and ev.source == "motor"]
    assert stops, "the recording holds no stop of the motor"
    t_stop, first = stops[0]
    last_cmd = max(t for t, c in run["cmd_vel"] if t < t_stop)
    if first.kind == "deadline_stop":  # the deadline: the motor waited its whole 0.3 s (never early)
        assert t_stop - last_cmd >= 0.3e9, (t_stop - last_cmd) / 1e6
    else:
        assert first.data["service"] == "planner", first
    # the stop commanded zero wheel speeds, and the robot stood still until the new planner planned
    stop_cmds = [w for t, w in run["sim/wheel_cmd"] if w.reason == first.kind]
    assert stop_cmds and all(w.left == 0.0 and w.right == 0.0 for w in stop_cmds)
    first_new = min(t for t, p in run["path"] if p.planner == "astar")
    still = [m for t, m in run["sim/state"] if t_stop + 300_000_000 < t < first_new]
    assert len(still) >= 3
    moved = math.hypot(still[-1].x - still[0].x, still[-1].y - still[0].y)
    assert moved < 0.02, f"the robot moved {moved:.3f} m during the gap"
