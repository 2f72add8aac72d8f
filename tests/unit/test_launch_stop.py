"""How the launcher stops its children, and how `antnav sim` waits for the recording to be complete."""
from __future__ import annotations

import threading
import time

from antnav.launch.launcher import Launcher
from antnav.launch.profile import parse_profile
from antnav.messages import Health
from antnav.messages.keys import status_key
from antnav.services.runtime import MemoryBus
from antnav.stack.sim import wait_recorded


class FakeProcess:
    """A child process that writes down when it is told to stop and when it has exited."""

    def __init__(self, name: str, log: list):
        self.name, self.log, self.returncode = name, log, None

    def poll(self):
        return self.returncode

    def send_signal(self, _sig):
        self.log.append(("term", self.name))
        self.returncode = 0

    def wait(self, timeout=None):
        self.log.append(("exited", self.name))
        return self.returncode

    def kill(self):
        self.returncode = -9


def test_the_recorder_is_stopped_after_every_other_service_has_exited(tmp_path):
    launcher = Launcher(parse_profile("sim"), "all", str(tmp_path), table_period_s=0)
    launcher.children.sort(key=lambda c: c.entry.name != "recorder")  # first in the list
    log: list = []
    for child in launcher.children:
        child.proc = FakeProcess(child.entry.name, log)
    names = [c.entry.name for c in launcher.children]
    assert names[0] == "recorder" and len(names) > 5
    launcher.stop_all()
    assert log[-2:] == [("term", "recorder"), ("exited", "recorder")]
    others = [n for n in names if n != "recorder"]
    assert {n for what, n in log[:-2] if what == "exited"} == set(others)


def health(service: str, msgs_in=None, msgs_out=None) -> Health:
    return Health(stamp=1, service=service, robot="r", pid=1, uptime_s=10.0, msgs_in=msgs_in or {},
                  msgs_out=msgs_out or {}, decode_errors=0, stale_drops=0, last_proc_ms=0.0, state="ok", extra={})


def test_the_run_ends_once_the_recorder_has_written_what_the_simulator_sent():
    bus = MemoryBus()
    services = bus.transport()
    sent = {"sim/state": 392, "sim/scan": 391, "event": 7}
    written = {"sim/state": 390, "sim/scan": 391, "event": 1}  # its early events: before the recorder was up
    services.queryable(status_key("r", "sim"), lambda _k: health("sim", msgs_out=sent).encode())
    services.queryable(status_key("r", "recorder"), lambda _k: health("recorder", msgs_in=dict(written)).encode())
    cli = bus.transport()
    assert wait_recorded(cli, "r", timeout_s=0.2) == {"sim/state": 2}  # the deadline passed: what it lacks

    def catch_up():
        time.sleep(0.2)
        written["sim/state"] = 392

    thread = threading.Thread(target=catch_up)
    thread.start()
    assert wait_recorded(cli, "r", timeout_s=60.0) == {}  # (returns once it has them, long before 60 s)
    thread.join()
