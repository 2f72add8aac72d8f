"""`antnav goal` against the shipped `sim` profile on 127.0.0.1: a goal changed mid-run, a cancel, a goal
reached; and the one-line failures of the tools when nothing runs."""
from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import threading

import pytest

from antnav.messages import SimState, SubGoal
from tests.netutil import client_of_launcher, endpoint, free_port, stop, wait_for

ROBOT = "sim"


def antnav(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "antnav.cli", *args], capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL)


@pytest.mark.parametrize("command", [["status"], ["goal", "1", "2"], ["goal", "--cancel"], ["drive", "0.1", "0"]])
def test_a_tool_with_nothing_running_says_so_in_one_line(command):
    port = free_port()  # nothing listens there
    out = antnav(*command, "--connect", endpoint(port), timeout=60)
    assert out.returncode in (1, 2)
    assert "Traceback" not in out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and f"no router reachable at {endpoint(port)} (connection refused" in lines[0]
    assert "antnav launch" in lines[0]


class Watch:
    def __init__(self, transport):
        self.lock = threading.Lock()
        self.state: SimState | None = None
        self.subgoals: list[SubGoal] = []
        transport.subscribe(f"antnav/{ROBOT}/sim/state", self._state, with_key=False)
        transport.subscribe(f"antnav/{ROBOT}/subgoal", self._subgoal, with_key=False)

    def _state(self, payload):
        with self.lock:
            self.state = SimState.decode(payload)

    def _subgoal(self, payload):
        with self.lock:
            self.subgoals.append(SubGoal.decode(payload))

    def pose(self):
        with self.lock:
            return None if self.state is None else (self.state.x, self.state.y)

    def stamp(self) -> int:
        with self.lock:
            return 0 if self.state is None else self.state.stamp

    def last_subgoal(self):
        with self.lock:
            return self.subgoals[-1] if self.subgoals else None


@pytest.mark.slow
def test_goals_change_mid_run_a_cancel_stops_the_robot_and_a_goal_is_reached(tmp_path):
    port = free_port()
    ep = endpoint(port)
    launch = subprocess.Popen(
        [sys.executable, "-m", "antnav.cli", "launch", "sim", "--set", f"zenoh.router={ep}",
         "--set", "services.sim.params.publish_goal=false", "--set", "services.sim.params.time_limit_s=600",
         "--set", f"services.recorder.params.path={tmp_path / 'run.mcap'}", "--table-period", "0",
         "--log-dir", str(tmp_path / "logs")], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
        stderr=subprocess.STDOUT, cwd=tmp_path)
    goal = lambda *a, timeout=200: antnav("goal", *a, "--connect", ep, "--robot", ROBOT, timeout=timeout)  # noqa: E731
    try:
        with client_of_launcher(port, ROBOT, timeout=60) as net:
            watch = Watch(net)
            # The first goal is 3.6 m away (9 s at 0.4 m/s): the next one, a new `antnav goal` process that
            # takes seconds to start and connect on a busy host, still arrives while the robot is on its way.
            first = goal("1.0", "3.5", "--ack-timeout", "180")
            assert first.returncode == 0 and "taken by robot sim" in first.stdout, first.stderr
            assert wait_for(lambda: (p := watch.pose()) and p[1] > 0.3, timeout=120), "not on its way to (1, 3.5)"
            second = goal("7.5", "0")  # while it drives to the first one
            assert second.returncode == 0, second.stderr
            assert wait_for(lambda: (s := watch.last_subgoal()) and s.goal_x == 7.5 and s.status == "ok", timeout=30)
            mid = watch.pose()
            assert math.hypot(mid[0] - 1.0, mid[1] - 3.5) > 0.3, mid  # it changed its mind before the first goal

            rates = json.loads(antnav("status", "--connect", ep, "--json").stdout)
            motor = next(r for r in rates["services"] if r["service"] == "motor")
            assert motor["health"]["extra"]["in_hz.cmd_vel"] > 1.0  # status shows input rates

            with open(tmp_path / "watch.txt", "wb") as out:  # status --watch refreshes until Ctrl-C
                watcher = subprocess.Popen([sys.executable, "-m", "antnav.cli", "status", "--connect", ep, "--watch",
                                            "0.3"], stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
            try:
                text = lambda: (tmp_path / "watch.txt").read_text()  # noqa: E731
                assert wait_for(lambda: text().count("answered in") >= 3, timeout=60), text()
            finally:
                watcher.send_signal(signal.SIGINT)
                assert watcher.wait(timeout=20) == 0
            assert text().count("motor") >= 3 and "Traceback" not in text()

            cancel = goal("--cancel")
            assert cancel.returncode == 0 and "stops where it is" in cancel.stdout, cancel.stderr
            assert wait_for(lambda: (s := watch.last_subgoal()) and s.reason == "goal cancelled", timeout=30)
            sim = lambda: next(r["health"] for r in json.loads(antnav("status", "--connect", ep, "--json").stdout)[  # noqa: E731
                "services"] if r["service"] == "sim")
            assert wait_for(lambda: not sim()["extra"]["wheels_moving"], timeout=30)
            held, since = watch.pose(), watch.stamp()
            assert wait_for(lambda: watch.stamp() - since >= 1_000_000_000, timeout=30)  # a simulated second on
            assert math.hypot(watch.pose()[0] - held[0], watch.pose()[1] - held[1]) < 0.02
            assert not sim()["extra"]["wheels_moving"]  # it stays where it stopped

            final = goal("7.5", "0", "--wait", "--timeout", "300", timeout=360)
            assert final.returncode == 0, final.stdout[-2000:] + final.stderr
            assert final.stdout.strip().splitlines()[-1].startswith("[goal] reached")
            assert "m to go | sub-goal" in final.stdout  # progress lines while it drove
    finally:
        stop(launch, timeout=20)
    assert os.path.getsize(tmp_path / "run.mcap") > 0
