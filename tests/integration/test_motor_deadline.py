"""The motor service's safety stop with the serial backend on the motor-controller emulator.

The service runs its own loop (`svc.run()` in a thread) on an in-memory bus; `cmd_vel` is
published at 20 Hz, then stops. The emulator's wheel targets are logged with monotonic times
(its `wheel_sink` runs when a command changes them). From the last command to the target
becoming zero must take at least the deadline (0.3 s: a fresh command is never cut short), and
the wheels must then stop; how soon after the deadline is a timing figure (printed here, about
one 20 ms poll and the serial exchange on a quiet machine), not a test window. Each stop is
announced by a "deadline_stop" event; the next command drives again and raises
"deadline_resume".
"""
from __future__ import annotations

import threading
import time

from antnav.messages import CmdVel, Event
from antnav.messages.keys import topic_key
from antnav.services.sim.emulators.motor_emulator import MotorEmulator, MotorEmulatorParams
from antnav.services.motor.service import MotorService
from antnav.services.runtime import MemoryBus, ServiceConfig
from tests.netutil import wait_for

ROBOT = "deadline"
DEADLINE_S = 0.3
ROUNDS = 4


def test_wheels_stop_within_the_deadline_and_resume_on_a_fresh_command():
    targets: list[tuple[float, float, float]] = []  # (monotonic s, left, right) as the firmware sees them
    lock = threading.Lock()

    def sink(left: float, right: float) -> None:
        with lock:
            targets.append((time.monotonic(), left, right))

    emu = MotorEmulator(MotorEmulatorParams(ticks_per_rev=1920.0, pid_rate_hz=30.0), wheel_sink=sink).start()
    bus = MemoryBus()
    params = {"backend": "serial", "port": emu.path, "boot_wait_s": 0.0, "deadline_s": DEADLINE_S,
              "ticks_per_rev": 1920.0, "pid_rate_hz": 30.0}
    svc = MotorService(ServiceConfig(service="motor", robot=ROBOT, params=params), bus.transport())
    events: list[Event] = []
    net = bus.transport()
    net.subscribe(topic_key(ROBOT, "event"), lambda _k, payload: events.append(Event.decode(payload)))
    loop = threading.Thread(target=svc.run, name="motor-loop", daemon=True)
    loop.start()
    stop_delays, resumed = [], []
    try:
        assert svc.running.wait(60), "the motor service did not start"
        for _round in range(ROUNDS):
            with lock:
                n_before = len(targets)
            last = 0.0
            for k in range(12):  # 0.6 s of driving at 20 Hz
                last = time.monotonic()  # (before: an idle motor handles the command inside publish())
                net.publish(topic_key(ROBOT, "cmd_vel"),
                            CmdVel(stamp=time.time_ns(), source_stamp=1, scan_stamp=1, v=0.2, omega=0.1 * k).encode())
                time.sleep(0.05)

            def stopped():
                with lock:
                    return any((t[1], t[2]) == (0.0, 0.0) and t[0] > last for t in targets[n_before:])

            assert wait_for(stopped, 30), "the wheels were not stopped after the last command"
            with lock:
                this_round = targets[n_before:]
            moving = [t for t in this_round if (t[1], t[2]) != (0.0, 0.0)]
            stops = [t for t in this_round if (t[1], t[2]) == (0.0, 0.0) and t[0] > last]
            resumed.append(bool(moving) and moving[0][0] < last)
            assert stops, f"the wheels were not stopped after the last command (targets {this_round})"
            stop_delays.append(stops[0][0] - last)
    finally:
        svc.stop()
        loop.join(timeout=5.0)
        emu.stop()
    assert not loop.is_alive()
    print("\ndeadline stops after the last cmd_vel: " + ", ".join(f"{d * 1e3:.0f} ms" for d in stop_delays))
    assert all(resumed), resumed  # every round drove the wheels again after the previous stop
    for delay in stop_delays:
        assert delay >= DEADLINE_S, f"stopped {delay * 1e3:.0f} ms after the last command, before the deadline"
    kinds = [e.kind for e in events if e.source == "motor"]
    assert kinds.count("deadline_stop") == ROUNDS
    # the first round starts from rest (nothing to resume from); each later one resumes after a stop
    assert kinds.count("deadline_resume") == ROUNDS - 1
    assert kinds.index("deadline_stop") < kinds.index("deadline_resume")
    stop_events = [e for e in events if e.kind == "deadline_stop"]
    assert all(e.severity == "warning" and e.data["deadline_ms"] == DEADLINE_S * 1e3 for e in stop_events)
    # the shutdown sends zero speeds too; nothing was refused on the way
    assert targets[-1][1:] == (0.0, 0.0)
    assert svc.backend.health["timeouts"] == 0 and svc.stage.invalid_commands == 0
