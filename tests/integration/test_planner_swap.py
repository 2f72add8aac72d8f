"""A running stack accepts a planner process being replaced: the robot stops on the motor's deadline
during the gap, and goes on to the goal with the new planner."""
from __future__ import annotations

import math
import signal
import subprocess
import sys
import time

from antnav.services.sim.scenario import load_scenario
from antnav.stack.sim import RunWatch, Stack, connect
from antnav.stack.summary import read_run


def test_replacing_the_planner_mid_run(tmp_path):
    scenario = load_scenario("default")

    def no_restart(profile):
        profile["services"]["planner"]["restart"] = False

    record = str(tmp_path / "swap.mcap")
    new_planner = None
    with Stack(scenario, "improved_aco", False, 0, record, robot="swap", edit_profile=no_restart) as stack:
        with connect(stack.port, "swap") as net:
            watch = RunWatch(net, "swap", None)
            paths = []
            net.subscribe("antnav/swap/path", lambda _k, p: paths.append(p))
            deadline = time.monotonic() + 240  # the robot is under way (start-up takes a few seconds)
            while len(paths) < 20 and time.monotonic() < deadline:
                time.sleep(0.05)
            assert len(paths) >= 20, "the first planner did not plan"
            old = stack.child("planner").proc
            old.send_signal(signal.SIGTERM)
            old.wait(timeout=10)
            time.sleep(1.5)  # longer than the motor's 0.3 s deadline
            cmd = [sys.executable, "-m", "antnav.launch.registry", "planner", "--robot", "swap", "--mode", "peer",
                   "--connect", f"tcp/127.0.0.1:{stack.port}", "--listen", "tcp/127.0.0.1:0", "--multicast", "off",
                   "--profile", stack.profile_path, "--param", "planner=astar"]
            new_planner = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=open(tmp_path / "p.log", "wb"),
                                           stderr=subprocess.STDOUT)
            t_new = time.time_ns()
            try:
                assert watch.finished.wait(120), "the run did not finish after the swap"
                result = watch.result
            finally:
                new_planner.send_signal(signal.SIGTERM)
                new_planner.wait(timeout=10)
    assert result["reached"] and result["collisions"] == 0, result

    run = read_run(record, "swap")
    planners = [p.planner for _t, p in run["path"]]
    assert planners[0] == "improved_aco" and planners[-1] == "astar"
    stops = [(t, ev) for t, ev in run["event"] if ev.kind == "deadline_stop" and ev.source == "motor"]
    assert stops, "the motor did not stop the wheels during the gap"
    t_stop = stops[0][0]
    last_cmd = max(t for t, c in run["cmd_vel"] if t < t_stop)
    # the wheels stop within the 0.3 s deadline (+ the 20 ms poll and delivery) of the last command
    assert 0.3e9 <= t_stop - last_cmd <= 0.3e9 + 100e6, (t_stop - last_cmd) / 1e6
    # between the stop and the new planner's first path, the robot stands still
    first_new = min(t for t, p in run["path"] if p.planner == "astar")
    still = [m for t, m in run["sim/state"] if t_stop + 300_000_000 < t < min(first_new, t_new)]
    assert len(still) >= 3
    moved = math.hypot(still[-1].x - still[0].x, still[-1].y - still[0].y)
    assert moved < 0.02, f"the robot moved {moved:.3f} m during the gap"
