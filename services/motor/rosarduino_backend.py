"""ROSArduinoBridge backend over pyserial, implementing :class:`antnav.services.motor.backends.MotorBackend`.

Wheel speeds in rad/s become encoder ticks per PID frame:
``ticks_per_frame = round(rad_s * ticks_per_rev / (2 pi) / pid_rate_hz)``.
Every exchange is request / one reply line; stale bytes waiting before a request
(a reply that came after its timeout, boot noise) are dropped and counted, and so is a
well-formed reply of another kind read in place of the answer (a late reply that came
just after the request went out); reading goes on for the answer. A reply
that does not parse raises :class:`MotorProtocolError`, no reply within
``reply_timeout_s`` raises :class:`MotorTimeout`, a lost port raises
:class:`MotorDisconnected` and the next call reopens it.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable, NoReturn

import serial

from antnav.services.common.protocols import rosarduino as ra
from antnav.services.common.protocols.rosarduino import MotorDisconnected, MotorProtocolError, MotorTimeout
from antnav.services.common.serial_port import LINK_ERRORS, SerialDriver, SerialFactory, check_port


@dataclass(frozen=True)
class RosArduinoParams:
    """Port, the encoder and PID-loop constants of the firmware build, and the timeouts."""

    port: str
    baudrate: int = 57600
    ticks_per_rev: float = 1920.0  # encoder ticks per wheel revolution (after the gearbox)
    pid_rate_hz: float = 30.0  # the firmware's PID_RATE
    reply_timeout_s: float = 0.1
    boot_wait_s: float = 2.0  # an Arduino resets when the port opens; its bootloader takes ~2 s
    max_ticks_per_frame: int = 10_000  # refuse absurd targets before they reach the wheels
    pid: ra.PidGains | None = None  # sent at open when given; None keeps the firmware's gains

    def __post_init__(self) -> None:
        check_port(self.port, self.baudrate)
        for name in ("ticks_per_rev", "pid_rate_hz", "reply_timeout_s", "max_ticks_per_frame"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        if self.boot_wait_s < 0:
            raise ValueError(f"boot_wait_s must be >= 0, got {self.boot_wait_s}")


def rad_s_to_ticks_per_frame(rad_s: float, ticks_per_rev: float, pid_rate_hz: float) -> int:
    """Wheel angular speed -> the firmware's integer target (ticks per PID frame)."""
    return int(round(rad_s * ticks_per_rev / (2.0 * math.pi) / pid_rate_hz))


class RosArduinoBackend(SerialDriver):
    """A ROSArduinoBridge controller on a serial port."""

    def __init__(
        self,
        params: RosArduinoParams,
        clock: Callable[[], int] = time.monotonic_ns,
        sleep: Callable[[float], None] = time.sleep,
        serial_factory: SerialFactory = serial.serial_for_url,
    ) -> None:
        super().__init__(params, clock, sleep, serial_factory)
        self.last_target: tuple[int, int] = (0, 0)
        self.health: dict[str, int] = {
            "commands": 0,
            "timeouts": 0,
            "protocol_errors": 0,
            "bytes_discarded": 0,
            "late_replies": 0,
            "disconnects": 0,
            "reconnects": 0,
        }

    # -- lifecycle ------------------------------------------------------------------
    def open(self) -> None:
        self._opened = True
        self._connect()

    def close(self) -> None:
        if self._ser is not None:
            try:
                self._exchange(ra.encode_motor_speeds(0, 0))
            except ra.MotorError:
                pass
        self._opened = False
        self._drop_port()

    def _connect(self) -> None:
        p = self.params
        self._open_port(min(0.01, p.reply_timeout_s), MotorDisconnected)
        if p.boot_wait_s > 0:
            self._sleep(p.boot_wait_s)
        if p.pid is not None:
            ra.parse_ok(self._exchange(ra.encode_update_pid(p.pid)))

    def _ensure(self) -> None:
        if not self._opened:
            raise MotorDisconnected("backend not opened")
        if self._ser is None:
            self._connect()
            self.health["reconnects"] += 1

    # -- one exchange ----------------------------------------------------------------
    def _exchange(self, request: bytes, deadline: int | None = None) -> str:
        """Send one command, return its reply line (without ``\\r\\n``) read before ``deadline``
        (monotonic ns; by default ``reply_timeout_s`` from now)."""
        ser = self._ser
        if deadline is None:
            deadline = self._deadline()
        try:
            stale = ser.in_waiting
            if stale:
                ser.read(stale)
                self.health["bytes_discarded"] += stale
            ser.write(request)
            ser.flush()
            self.health["commands"] += 1
        except LINK_ERRORS as exc:
            self._lost(exc)
        return self._read_line(request, deadline)

    def _read_line(self, request: bytes, deadline: int) -> str:
        ser = self._ser
        line = bytearray()
        try:
            while not line.endswith(ra.REPLY_END):
                if self._clock() >= deadline:
                    self.health["timeouts"] += 1
                    raise MotorTimeout(
                        f"no reply to {request!r} within {self.params.reply_timeout_s} s (got {bytes(line)!r})"
                    )
                line += ser.read(1)
                if len(line) > 64:
                    # Replies are short; a long run without CR LF is line noise.
                    self.health["protocol_errors"] += 1
                    self.health["bytes_discarded"] += len(line)
                    raise MotorProtocolError(f"reply to {request!r} too long: {bytes(line[:32])!r}...")
        except LINK_ERRORS as exc:
            self._lost(exc)
        text = line[: -len(ra.REPLY_END)].decode("ascii", errors="replace")
        if text.strip() == ra.REPLY_INVALID:
            self.health["protocol_errors"] += 1
            raise MotorProtocolError(f"controller refused {request!r}: {text!r}")
        return text

    def _deadline(self) -> int:
        """When a reply asked for now is overdue (monotonic ns)."""
        return self._clock() + int(self.params.reply_timeout_s * 1e9)

    def _lost(self, exc: Exception) -> NoReturn:
        self._drop_port()
        self.health["disconnects"] += 1
        raise MotorDisconnected(f"lost {self.params.port}: {exc}") from exc

    def _checked(self, request: bytes, parse):
        """One exchange, its reply parsed. A reply of another kind that comes first is the late
        answer to an earlier request that timed out (it arrived after the stale bytes were dropped):
        it is dropped and counted (``late_replies``), and the reply is read on within the same
        deadline. Taking it for this request's answer would put every later reply one behind."""
        self._ensure()
        deadline = self._deadline()
        text = self._exchange(request, deadline)
        while True:
            try:
                return parse(text)
            except MotorProtocolError:
                if not _reply_of_another_kind(text, parse):
                    self.health["protocol_errors"] += 1
                    raise
            self.health["late_replies"] += 1
            self.health["bytes_discarded"] += len(text) + len(ra.REPLY_END)
            text = self._read_line(request, deadline)

    # -- MotorBackend ------------------------------------------------------------------
    def set_wheel_speeds(self, left_rad_s: float, right_rad_s: float) -> None:
        if not (math.isfinite(left_rad_s) and math.isfinite(right_rad_s)):
            raise ValueError(f"wheel speeds must be finite, got {left_rad_s}, {right_rad_s}")
        p = self.params
        left = rad_s_to_ticks_per_frame(left_rad_s, p.ticks_per_rev, p.pid_rate_hz)
        right = rad_s_to_ticks_per_frame(right_rad_s, p.ticks_per_rev, p.pid_rate_hz)
        if max(abs(left), abs(right)) > p.max_ticks_per_frame:
            raise ValueError(
                f"wheel speeds {left_rad_s:.3g}, {right_rad_s:.3g} rad/s exceed max_ticks_per_frame "
                f"{p.max_ticks_per_frame} ({left}, {right} ticks per frame)"
            )
        self._checked(ra.encode_motor_speeds(left, right), ra.parse_ok)
        self.last_target = (left, right)

    def read_encoders(self) -> tuple[int, int]:
        return self._checked(ra.encode_read_encoders(), ra.parse_encoders)

    def reset_encoders(self) -> None:
        self._checked(ra.encode_reset_encoders(), ra.parse_ok)

    def set_raw_pwm(self, left: int, right: int) -> None:
        """Open-loop PWM (-255..255), for bench tests of the wiring."""
        self._checked(ra.encode_raw_pwm(left, right), ra.parse_ok)

    def baudrate(self) -> int:
        return self._checked(ra.encode_get_baudrate(), ra.parse_int)


_REPLY_PARSERS = (ra.parse_ok, ra.parse_encoders, ra.parse_int)


def _reply_of_another_kind(text: str, parse) -> bool:
    """Whether ``text`` is a well-formed reply to a command other than the one ``parse`` reads."""
    for other in _REPLY_PARSERS:
        if other is parse:
            continue
        try:
            other(text)
        except MotorProtocolError:
            continue
        return True
    return False
