"""Stop on any silence, at every level (in memory; the kill run checks the same over Zenoh).

The motor commands zero before anything else and re-sends the set-point in force, so that the
controller's own timeout can be short; its deadline has a safe maximum that only an explicit,
announced override exceeds; the emulated ROSArduinoBridge controller stops the wheels on its own
after the auto-stop interval the simulator gives it.
"""
from __future__ import annotations

import time

import pytest

from antnav.messages import CmdVel, Event, WheelCmd
from antnav.messages.keys import topic_key
from antnav.services.common.protocols import rosarduino as ra
from antnav.services.motor.service import MAX_DEADLINE_S, MotorService
from antnav.services.runtime import ConfigError, MemoryBus, ServiceConfig, memory_service
from antnav.services.sim.emulators.motor_emulator import MotorControllerModel, MotorEmulatorParams

ROBOT = "silence"


def motor(params: dict):
    bus = MemoryBus()
    seen: list = []
    net = bus.transport()
    net.subscribe(topic_key(ROBOT, "sim/wheel_cmd"), lambda _k, p: seen.append(WheelCmd.decode(p)))
    net.subscribe(topic_key(ROBOT, "event"), lambda _k, p: seen.append(Event.decode(p)))
    svc, _ = memory_service(MotorService, bus, ServiceConfig(service="motor", robot=ROBOT, params=params,
                                                             max_age_s=0))
    return svc, net, seen


def test_the_motor_commands_zero_first_and_keeps_the_controller_fed():
    svc, net, seen = motor({"backend": "sim", "keepalive_s": 0.05})
    first = seen[0]
    assert isinstance(first, WheelCmd) and (first.left, first.right, first.reason) == (0.0, 0.0, "start")
    net.publish(topic_key(ROBOT, "cmd_vel"), CmdVel(stamp=time.time_ns(), source_stamp=1, scan_stamp=1, v=0.2,
                                                   omega=0.0).encode())
    svc.drain()
    driving = [c for c in seen if isinstance(c, WheelCmd) and c.left > 0]
    assert len(driving) == 1
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and svc.keepalives < 2 and not svc.stage.stopped:
        time.sleep(0.06)
        svc.poll()  # the shell's timer, as the loop would call it
    repeats = [c for c in seen if isinstance(c, WheelCmd) and c.left > 0]
    assert svc.keepalives >= 1 and len(repeats) >= 2  # the same set-point again, within its deadline
    assert all(c.source_stamp == driving[0].source_stamp for c in repeats)


def test_the_deadline_has_a_safe_maximum_that_only_an_announced_override_exceeds():
    with pytest.raises(ConfigError, match="safe maximum"):
        motor({"backend": "sim", "deadline_s": 1000})
    with pytest.raises(ConfigError, match="deadline_s must be a finite number"):
        motor({"backend": "sim", "deadline_s": "abc"})
    svc, _net, seen = motor({"backend": "sim", "deadline_s": 2.0, "deadline_override": True})
    assert svc.params.deadline_s == 2.0 > MAX_DEADLINE_S
    svc.announce_params()  # (the shell calls it as the service starts)
    assert any(isinstance(e, Event) and e.kind == "deadline_override" for e in seen)


def test_the_emulated_controller_stops_the_wheels_on_its_own():
    wheels = []
    params = MotorEmulatorParams(ticks_per_rev=1024.0, pid_rate_hz=30.0, auto_stop_s=0.25)
    model = MotorControllerModel(params, 0, wheel_sink=lambda left, right: wheels.append((left, right)))
    assert model.handle("m 10 10", 0) == ra.encode_reply(ra.REPLY_OK)
    model.advance(200_000_000)
    assert wheels[-1] != (0.0, 0.0)  # within its interval: driving
    model.advance(260_000_000)
    assert wheels[-1] == (0.0, 0.0) and model.target == (0, 0)  # silence: stopped by the firmware
