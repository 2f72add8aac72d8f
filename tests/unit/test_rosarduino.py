"""ROSArduinoBridge codec, the firmware model of the emulator, and the safety helpers."""
import math

import pytest

from antnav.services.sim.emulators.motor_emulator import MotorControllerModel, MotorEmulatorParams
from antnav.services.common.protocols import rosarduino as ra
from antnav.services.motor.rosarduino_backend import rad_s_to_ticks_per_frame
from antnav.services.motor.safety import Deadman, InvalidCommand, VelocityLimits, clamp_cmd, diff_drive_wheels

S = 1_000_000_000


def test_command_encoding():
    assert ra.encode_read_encoders() == b"e\r"
    assert ra.encode_motor_speeds(12, -7) == b"m 12 -7\r"
    assert ra.encode_raw_pwm(-255, 100) == b"o -255 100\r"
    assert ra.encode_reset_encoders() == b"r\r"
    assert ra.encode_update_pid(ra.PidGains(20, 12, 0, 50)) == b"u 20:12:0:50\r"
    assert ra.encode_get_baudrate() == b"b\r"
    with pytest.raises(ValueError):
        ra.encode_raw_pwm(256, 0)
    with pytest.raises(ValueError):
        ra.encode_motor_speeds(1.5, 0)


def test_reply_parsing():
    assert ra.parse_encoders("-2147483648 2147483647") == (-(2**31), 2**31 - 1)
    for bad in ("12", "1 2 3", "a b", "2147483648 0"):
        with pytest.raises(ra.MotorProtocolError):
            ra.parse_encoders(bad)
    ra.parse_ok("OK")
    with pytest.raises(ra.MotorProtocolError):
        ra.parse_ok("Invalid Command")
    assert ra.encode_encoders_reply(5, -6) == b"5 -6\r\n"


def test_command_splitter_and_decoder():
    sp = ra.CommandSplitter()
    assert sp.feed(b"m 10 ") == []
    assert sp.feed(b"-10\re\r\nb\r") == ["m 10 -10", "e", "b"]
    assert ra.decode_command("m 10 -10") == ("m", ["10", "-10"])
    assert ra.decode_command("u 1:2:3:4") == ("u", ["1:2:3:4"])
    assert ra.decode_command("xe") == ("e", [])  # the last letter before the first space


def test_wrap_int32():
    assert ra.wrap_int32(2**31) == -(2**31)
    assert ra.wrap_int32(-(2**31) - 1) == 2**31 - 1
    assert ra.wrap_int32(5) == 5


def test_rad_s_to_ticks_per_frame_hand_computed():
    # 2 pi rad/s = 1 rev/s = 1920 ticks/s = 64 ticks per 30 Hz frame.
    assert rad_s_to_ticks_per_frame(2 * math.pi, 1920, 30) == 64
    assert rad_s_to_ticks_per_frame(-math.pi, 1920, 30) == -32


def test_model_integrates_frames_and_auto_stops():
    sink = []
    m = MotorControllerModel(MotorEmulatorParams(), 0, wheel_sink=lambda l, r: sink.append((l, r)))
    assert m.handle("m 10 -5", 0) == b"OK\r\n"
    assert sink[-1] == pytest.approx((10 * 2 * math.pi * 30 / 1920, -5 * 2 * math.pi * 30 / 1920))
    assert m.handle("e", S) == b"300 -150\r\n"  # 30 frames in 1 s
    # No command for 2 s: the firmware stops at t = 2 s; counts stop at 60 frames.
    assert m.handle("e", 5 * S) == b"600 -300\r\n"
    assert m.target == (0, 0) and not m.moving and sink[-1] == (0.0, 0.0)
    assert m.handle("r", 5 * S) == b"OK\r\n"
    assert m.handle("e", 6 * S) == b"0 0\r\n"
    assert m.handle("x", 6 * S) == b"Invalid Command\r\n"
    assert m.handle("m 1", 6 * S) == b"Invalid Command\r\n"
    assert m.handle("b", 6 * S) == b"57600\r\n"


def test_model_encoder_source_and_wrap():
    ticks = [2**31 - 10, 0]
    m = MotorControllerModel(MotorEmulatorParams(), 0, encoder_source=lambda: (ticks[0], ticks[1]))
    ticks[0] += 20
    assert m.handle("e", 0) == f"{-(2**31) + 10} 0\r\n".encode()
    m.handle("r", 0)
    ticks[1] += 7
    assert m.handle("e", 0) == b"0 7\r\n"


def test_deadman():
    d = Deadman(0.25)
    assert d.output(0) == (0.0, 0.0, True)
    d.command(0.2, 0.1, 1 * S)
    assert d.output(S + S // 5) == (0.2, 0.1, False)
    assert d.output(S + S // 4 + 1) == (0.0, 0.0, True)
    d.command(0.3, 0.0, 10 * S)
    assert d.output(5 * S) == (0.0, 0.0, True)  # stamped far in the future: not trusted
    with pytest.raises(InvalidCommand):
        d.command(float("nan"), 0.0, 11 * S)
    with pytest.raises(ValueError):
        Deadman(0.0)


def test_clamp_and_kinematics():
    lim = VelocityLimits(max_forward=0.5, max_reverse=0.1, max_omega=1.0)
    assert clamp_cmd(0.7, -2.0, lim) == (0.5, -1.0)
    assert clamp_cmd(-0.3, 0.2, lim) == (-0.1, 0.2)
    with pytest.raises(InvalidCommand):
        clamp_cmd(float("inf"), 0.0, lim)
    # v = 0.2 m/s, omega = 1 rad/s, b = 0.35, r = 0.0625: rims 0.025 and 0.375 m/s.
    left, right = diff_drive_wheels(0.2, 1.0, 0.0625, 0.35)
    assert (left, right) == pytest.approx((0.4, 6.0))


class ScriptedPort:
    """A serial port whose controller answers each request with the lines the test scripts for it;
    a line scripted as ``(None, text)`` arrives only after the next request has gone out (a reply
    later than the backend's timeout)."""

    def __init__(self, script):
        self.script = list(script)  # one list of replies per request
        self.pending = bytearray()  # bytes the controller has sent
        self.late = b""  # a late reply, sent once the next request is written
        self.in_waiting = 0

    def write(self, data):
        self.pending += self.late
        self.late = b""
        for line in self.script.pop(0):
            if isinstance(line, tuple):
                self.late += line[1].encode() + b"\r\n"
            else:
                self.pending += line.encode() + b"\r\n"

    def read(self, n=1):
        out, self.pending[:n] = bytes(self.pending[:n]), b""
        return out

    def flush(self):
        pass

    def close(self):
        pass


def _scripted_backend(script):
    from antnav.services.motor.rosarduino_backend import RosArduinoBackend, RosArduinoParams

    clock = iter(range(0, 10**12, 1_000_000))  # 1 ms per look: a reply never read is a timeout after 100 looks
    port = ScriptedPort(script)
    backend = RosArduinoBackend(RosArduinoParams("fake", ticks_per_rev=1920, pid_rate_hz=30, boot_wait_s=0.0),
                                clock=lambda: next(clock), serial_factory=lambda *a, **k: port)
    backend.open()
    return backend


def test_a_late_reply_is_dropped_and_the_answers_stay_in_step():
    # 'm' times out, its OK comes just after the next request ('e'), then the encoders' answer
    backend = _scripted_backend([[(None, "OK")], ["12 34"], ["OK"], [(None, "56 78")], ["OK"], ["90 12"]])
    with pytest.raises(ra.MotorTimeout):
        backend.set_wheel_speeds(1.0, 1.0)
    assert backend.read_encoders() == (12, 34)
    backend.set_wheel_speeds(0.5, 0.5)
    with pytest.raises(ra.MotorTimeout):
        backend.read_encoders()  # its answer comes late, after the next request
    backend.set_wheel_speeds(0.0, 0.0)  # reads the late encoder line, drops it, then its own OK
    assert backend.read_encoders() == (90, 12)
    assert backend.health["late_replies"] == 2 and backend.health["protocol_errors"] == 0
    assert backend.health["timeouts"] == 2


def test_a_reply_of_no_kind_is_still_a_protocol_error():
    backend = _scripted_backend([["1 2 3"]])
    with pytest.raises(ra.MotorProtocolError):
        backend.read_encoders()
    assert backend.health["protocol_errors"] == 1 and backend.health["late_replies"] == 0
