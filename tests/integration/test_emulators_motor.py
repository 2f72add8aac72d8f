"""The ROSArduinoBridge backend against the motor-controller emulator on a pseudo-terminal (no zenoh)."""
import math
import threading
import time

import pytest

from antnav.services.sim.emulators.motor_emulator import MotorEmulator, MotorEmulatorParams
from antnav.services.sim.emulators.pty_port import PtyPort
from antnav.services.common.protocols.rosarduino import MotorDisconnected, MotorProtocolError, MotorTimeout
from antnav.services.motor.rosarduino_backend import RosArduinoBackend, RosArduinoParams
from antnav.services.odometry.diffdrive import DiffDriveOdometry, DiffDriveParams

S = 1_000_000_000


class FakeClock:
    """The emulator's time, moved by the test so encoder counts are exact."""

    def __init__(self):
        self.t = 0

    def __call__(self):
        return self.t


def _backend(path, reply_timeout_s=1.0):
    # A generous reply timeout: the 2 shared cores may be busy; only the timeout test wants it short.
    return RosArduinoBackend(RosArduinoParams(path, ticks_per_rev=1920, pid_rate_hz=30, boot_wait_s=0.0,
                                              reply_timeout_s=reply_timeout_s))


@pytest.fixture
def rig():
    clock = FakeClock()
    wheels = []
    emu = MotorEmulator(MotorEmulatorParams(ticks_per_rev=1920, pid_rate_hz=30),
                        wheel_sink=lambda l, r: wheels.append((l, r)), clock=clock).start()
    backend = _backend(emu.path)
    backend.open()
    yield emu, backend, clock, wheels
    backend.close()
    emu.stop()


def test_speeds_encoders_and_reset(rig):
    emu, backend, clock, wheels = rig
    assert backend.read_encoders() == (0, 0)
    backend.set_wheel_speeds(2 * math.pi, -math.pi)  # 64 and -32 ticks per frame
    assert backend.last_target == (64, -32)
    assert wheels[-1] == pytest.approx((2 * math.pi, -math.pi))
    clock.t += S  # 30 PID frames
    assert backend.read_encoders() == (1920, -960)
    backend.reset_encoders()
    assert backend.read_encoders() == (0, 0)
    assert emu.lines[-3:] == ["e", "r", "e"]
    assert backend.baudrate() == 57600


def test_controller_auto_stop_and_odometry(rig):
    emu, backend, clock, wheels = rig
    odo = DiffDriveOdometry(DiffDriveParams(wheel_radius=0.0625, wheel_base=0.35, ticks_per_rev=1920))
    odo.update(*backend.read_encoders(), clock.t)
    backend.set_wheel_speeds(3.2, 3.2)  # round(3.2 * 1920 / 2pi / 30) = 33 ticks per frame
    clock.t += S
    x, y, yaw, v, _ = odo.update(*backend.read_encoders(), clock.t)
    metres = 33 * 30 / 1920 * 2 * math.pi * 0.0625
    assert x == pytest.approx(metres) and y == pytest.approx(0.0) and v == pytest.approx(metres)
    # No motor command for 2 s: the firmware stops the wheels on its own.
    clock.t += 3 * S
    left, right = backend.read_encoders()
    assert left == right == 33 * 60
    deadline = time.monotonic() + 30.0
    while wheels[-1] != (0.0, 0.0) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert wheels[-1] == (0.0, 0.0)


def test_stale_garbage_is_discarded(rig):
    emu, backend, clock, _ = rig
    emu.inject_garbage(b"\x00\xffjunk\r\n")
    time.sleep(0.05)
    assert backend.read_encoders() == (0, 0)
    assert backend.health["bytes_discarded"] == 8


def test_unplug_then_reconnect(rig):
    emu, backend, clock, _ = rig
    backend.set_wheel_speeds(1.0, 1.0)
    emu.unplug()
    with pytest.raises(MotorDisconnected):
        backend.read_encoders()
    with pytest.raises(MotorDisconnected):
        backend.read_encoders()  # still gone: the reopen fails with the same error
    emu.plug()
    clock.t += S
    assert backend.read_encoders() == (300, 300)  # round(1 * 1920 / 2pi / 30) = 10 per frame
    assert backend.health["disconnects"] == 1 and backend.health["reconnects"] == 1


def test_timeout_and_bad_reply():
    port = PtyPort()
    try:
        backend = _backend(port.path, reply_timeout_s=0.2)
        backend.open()
        with pytest.raises(MotorTimeout):
            backend.read_encoders()  # nobody answers
        assert backend.health["timeouts"] == 1
        backend.close()
        # the bad reply with the generous timeout: the answering thread may be slow on a busy machine
        backend = _backend(port.path)
        backend.open()
        while port.wait_readable(0.05):
            port.read()  # the unanswered request above: answering it would race the backend's flush

        def answer():
            deadline = time.monotonic() + 2.0
            while time.monotonic() < deadline:
                if port.wait_readable(0.01) and b"\r" in port.read():
                    port.write(b"1 2 3\r\n")
                    return

        t = threading.Thread(target=answer)
        t.start()
        with pytest.raises(MotorProtocolError):
            backend.read_encoders()
        t.join()
        assert backend.health["protocol_errors"] == 1
        backend.close()
    finally:
        port.close()
