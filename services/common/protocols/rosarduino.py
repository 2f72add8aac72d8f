"""ROSArduinoBridge motor-controller protocol: ASCII commands ended by ``\\r``, replies by ``\\r\\n``.

Pure codec used by both the backend (host side) and the emulator (device side).
Commands (one letter, arguments separated by spaces):

* ``e``          -> ``<left> <right>``: cumulative encoder counts (signed 32-bit longs)
* ``m <l> <r>``  -> ``OK``: target wheel speeds in encoder ticks per PID frame
* ``o <l> <r>``  -> ``OK``: raw PWM, -255..255 (bypasses the PID)
* ``r``          -> ``OK``: reset the encoders (and the PID state)
* ``u Kp:Kd:Ki:Ko`` -> ``OK``: PID gains
* ``b``          -> ``<baud>``: the serial baud rate

Anything else the firmware answers with ``Invalid Command``.
"""
from __future__ import annotations

from dataclasses import dataclass

CMD_READ_ENCODERS = "e"
CMD_MOTOR_SPEEDS = "m"
CMD_MOTOR_RAW_PWM = "o"
CMD_RESET_ENCODERS = "r"
CMD_UPDATE_PID = "u"
CMD_GET_BAUDRATE = "b"

REPLY_OK = "OK"
REPLY_INVALID = "Invalid Command"
TERMINATOR = b"\r"
REPLY_END = b"\r\n"

INT32_MIN = -(1 << 31)
INT32_MAX = (1 << 31) - 1
PWM_MAX = 255


class MotorError(Exception):
    """Base of every error the motor protocol and backend raise."""


class MotorProtocolError(MotorError):
    """A reply that does not parse, or a command the controller refused."""


class MotorTimeout(MotorError):
    """No complete reply within the reply timeout."""


class MotorDisconnected(MotorError):
    """The serial port went away or cannot be opened."""


@dataclass(frozen=True)
class PidGains:
    """The firmware's integer PID gains (``u Kp:Kd:Ki:Ko``; Ko is the output divisor)."""

    kp: int = 20
    kd: int = 12
    ki: int = 0
    ko: int = 50

    def __post_init__(self) -> None:
        if self.ko <= 0:
            raise ValueError(f"Ko divides the PID output and must be positive, got {self.ko}")


# --------------------------------------------------------------------------- host -> device


def _int_arg(v: int, lo: int, hi: int, what: str) -> str:
    if int(v) != v or not lo <= v <= hi:
        raise ValueError(f"{what} must be an integer in {lo}..{hi}, got {v}")
    return str(int(v))


def encode_read_encoders() -> bytes:
    return b"e\r"


def encode_motor_speeds(left_ticks_per_frame: int, right_ticks_per_frame: int) -> bytes:
    l = _int_arg(left_ticks_per_frame, INT32_MIN, INT32_MAX, "left ticks per frame")
    r = _int_arg(right_ticks_per_frame, INT32_MIN, INT32_MAX, "right ticks per frame")
    return f"m {l} {r}\r".encode()


def encode_raw_pwm(left: int, right: int) -> bytes:
    l = _int_arg(left, -PWM_MAX, PWM_MAX, "left PWM")
    r = _int_arg(right, -PWM_MAX, PWM_MAX, "right PWM")
    return f"o {l} {r}\r".encode()


def encode_reset_encoders() -> bytes:
    return b"r\r"


def encode_update_pid(gains: PidGains) -> bytes:
    return f"u {gains.kp}:{gains.kd}:{gains.ki}:{gains.ko}\r".encode()


def encode_get_baudrate() -> bytes:
    return b"b\r"


def decode_command(line: str) -> tuple[str, list[str]]:
    """Device side: ``(letter, arguments)`` of one command line without its terminator."""
    parts = line.strip().split()
    if not parts:
        raise MotorProtocolError("empty command")
    # The firmware overwrites its command byte with every character before the first
    # space, so the last one counts. (It keeps two argument buffers and glues any
    # further tokens onto the second; here they stay separate, and the emulator
    # refuses a wrong argument count instead.)
    return parts[0][-1], parts[1:]


class CommandSplitter:
    """Device side: split the incoming byte stream into command lines at ``\\r`` (``\\n`` ignored)."""

    def __init__(self, max_line: int = 64) -> None:
        self._buf = bytearray()
        self.max_line = max_line
        self.overflows = 0

    def feed(self, data: bytes) -> list[str]:
        out = []
        for b in data:
            if b == 0x0D:
                out.append(self._buf.decode("ascii", errors="replace"))
                self._buf.clear()
            elif b == 0x0A:
                continue
            else:
                if len(self._buf) >= self.max_line:
                    # The firmware's argument buffers are small; a run-on line is junk.
                    self._buf.clear()
                    self.overflows += 1
                self._buf.append(b)
        return out


# --------------------------------------------------------------------------- device -> host


def encode_reply(text: str) -> bytes:
    return text.encode("ascii") + REPLY_END


def encode_encoders_reply(left: int, right: int) -> bytes:
    return encode_reply(f"{int(left)} {int(right)}")


def parse_encoders(line: str) -> tuple[int, int]:
    """``"<left> <right>"`` -> two ints in the signed 32-bit range."""
    parts = line.split()
    if len(parts) != 2:
        raise MotorProtocolError(f"encoder reply must hold two integers, got {line!r}")
    try:
        left, right = int(parts[0]), int(parts[1])
    except ValueError:
        raise MotorProtocolError(f"encoder reply must hold two integers, got {line!r}") from None
    if not (INT32_MIN <= left <= INT32_MAX and INT32_MIN <= right <= INT32_MAX):
        raise MotorProtocolError(f"encoder counts outside the signed 32-bit range: {line!r}")
    return left, right


def parse_ok(line: str) -> None:
    if line.strip() != REPLY_OK:
        raise MotorProtocolError(f"expected {REPLY_OK!r}, got {line!r}")


def parse_int(line: str) -> int:
    try:
        return int(line.strip())
    except ValueError:
        raise MotorProtocolError(f"expected an integer, got {line!r}") from None


def wrap_int32(v: int) -> int:
    """Two's-complement wrap, as the firmware's ``long`` counters overflow."""
    return ((int(v) - INT32_MIN) % (1 << 32)) + INT32_MIN
