"""The simulated stack as `antnav sim` runs it (every service its own process, the launcher in a
thread of the test), with a client session of the test on its router."""
from __future__ import annotations

import os
import threading
import time
from contextlib import contextmanager

from antnav.messages import Event, Health, MessageError, SimState, WheelCmd
from antnav.services.runtime.mcapfile import expected_type
from antnav.stack.sim import Stack, connect
from antnav.services.sim.scenario import load_scenario

HERE = os.path.dirname(os.path.abspath(__file__))
SERVICES = ("lidar", "motor", "odometry", "perception", "mapper", "subgoal", "planner", "sim", "recorder")


class Watch:
    """What the test sees on the network: events, wheel commands, liveliness changes (monotonic s)."""

    def __init__(self, net, robot: str):
        self.robot = robot
        self.lock = threading.Lock()
        self.events: list[Event] = []
        self.finished = threading.Event()
        self.result: dict = {}
        self.wheel_cmds: list[tuple[float, WheelCmd]] = []
        self.alive_log: list[tuple[float, str, bool]] = []
        self.alive: set[str] = set()
        self.path_length = 0.0  # distance driven so far, from the simulator's ground truth
        net.subscribe(f"antnav/{robot}/event", self._on_event)
        net.subscribe(f"antnav/{robot}/sim/state", self._on_state)
        net.subscribe(f"antnav/{robot}/sim/wheel_cmd", self._on_wheel_cmd)
        net.watch_alive(f"antnav/{robot}/alive/*", self._on_alive)

    def _on_event(self, _key, payload):
        try:
            ev = Event.decode(payload)
        except Exception:
            return
        with self.lock:
            self.events.append(ev)
        if ev.kind == "run_finished" and not self.finished.is_set():
            self.result = dict(ev.data)
            self.finished.set()

    def _on_state(self, _key, payload):
        try:
            self.path_length = SimState.decode(payload).path_length
        except Exception:
            return

    def driving(self) -> bool:
        """The last wheel command is recent (0.3 s) and not zero."""
        with self.lock:
            if not self.wheel_cmds:
                return False
            t, cmd = self.wheel_cmds[-1]
        return time.monotonic() - t < 0.3 and not (cmd.left == 0.0 and cmd.right == 0.0)

    def _on_wheel_cmd(self, _key, payload):
        try:
            cmd = WheelCmd.decode(payload)
        except Exception:
            return
        with self.lock:
            self.wheel_cmds.append((time.monotonic(), cmd))

    def _on_alive(self, key, alive):
        name = key.rsplit("/", 1)[-1]
        with self.lock:
            self.alive_log.append((time.monotonic(), name, alive))
            (self.alive.add if alive else self.alive.discard)(name)


def health(net, robot: str) -> dict[str, Health]:
    out = {}
    for _key, payload in net.query(f"antnav/{robot}/status/*", timeout_s=2.0):
        try:
            h = Health.decode(payload)
        except MessageError:
            continue
        out[h.service] = h
    return out


@contextmanager
def stack(scenario: str, record: str, robot: str, lockstep: bool, seed: int = 0, planner: str = "improved_aco"):
    """The stack running, with the test's session and a Watch; stopped on exit."""
    scn = load_scenario(scenario)
    with Stack(scn, planner, lockstep, seed, record, robot=robot) as st:
        with connect(st.port, robot) as net:
            yield st, net, Watch(net, robot)


def scenario_path(name: str) -> str:
    return os.path.join(HERE, f"{name}.yaml")


def topic_type(topic: str):
    return expected_type(f"antnav/r/{topic}")
