"""A ROSArduinoBridge motor controller on a pseudo-terminal.

It answers the firmware's command set (``e``, ``m``, ``o``, ``r``, ``u``, ``b``;
anything else ``Invalid Command``) and models the firmware's PID frames: at
``pid_rate_hz`` the commanded ticks per frame add to the encoder counts (an ideal
PID that holds the target exactly), signed 32-bit counters that wrap, and the
auto-stop after ``auto_stop_s`` without a motor command.

Hooks for the simulator: ``wheel_sink(left_rad_s, right_rad_s)`` is called whenever
the wheel speeds change (command, raw PWM, auto-stop) so the simulated body can
follow them, and ``encoder_source() -> (left_ticks, right_ticks)`` replaces the
ideal counts with the simulated wheels' (with slip and noise) when given.

Run as a program: ``python -m antnav.services.sim.emulators.motor_emulator --link /tmp/arduino``.
"""
from __future__ import annotations

import argparse
import math
import threading
import time
from dataclasses import dataclass
from typing import Callable

from antnav.services.sim.emulators.pty_port import PtyDevice, PtyPort
from antnav.services.common.protocols import rosarduino as ra

WheelSink = Callable[[float, float], None]
EncoderSource = Callable[[], tuple[int, int]]


@dataclass(frozen=True)
class MotorEmulatorParams:
    """The firmware build being emulated."""

    ticks_per_rev: float = 1920.0
    pid_rate_hz: float = 30.0
    auto_stop_s: float = 2.0
    baudrate: int = 57600
    pwm_full_ticks_per_frame: int = 60  # open-loop speed at PWM 255

    def __post_init__(self) -> None:
        for name in ("ticks_per_rev", "pid_rate_hz", "auto_stop_s"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        if self.pwm_full_ticks_per_frame < 0:
            raise ValueError("pwm_full_ticks_per_frame must be >= 0")


class MotorControllerModel:
    """The firmware's state, advanced lazily to the clock's time (pure, no I/O)."""

    def __init__(
        self,
        params: MotorEmulatorParams,
        now_ns: int,
        wheel_sink: WheelSink | None = None,
        encoder_source: EncoderSource | None = None,
    ) -> None:
        self.params = params
        self.wheel_sink = wheel_sink
        self.encoder_source = encoder_source
        self._t0 = now_ns
        self._frame = 0
        self._counts = [0, 0]  # exact (unwrapped) ideal counts
        self._offset = [0, 0]  # encoder_source value at the last reset
        self.target = (0, 0)  # ticks per frame
        self.moving = False
        self._last_cmd_ns = now_ns
        self.gains = ra.PidGains()

    def _frame_at(self, t_ns: int) -> int:
        return (t_ns - self._t0) * int(round(self.params.pid_rate_hz * 1000)) // (1000 * 10**9)

    def advance(self, now_ns: int) -> None:
        """Run the PID frames up to ``now_ns``, applying the auto-stop when it falls due."""
        frame = self._frame_at(now_ns)
        n = frame - self._frame
        if n <= 0:
            return
        if self.moving:
            stop_ns = self._last_cmd_ns + int(self.params.auto_stop_s * 1e9)
            n_moving = min(n, max(0, self._frame_at(stop_ns) - self._frame))
            self._counts[0] += self.target[0] * n_moving
            self._counts[1] += self.target[1] * n_moving
            if now_ns > stop_ns:
                self._set_target(0, 0, moving=False)
        self._frame = frame

    def _set_target(self, left: int, right: int, moving: bool) -> None:
        changed = (left, right) != self.target
        self.target = (left, right)
        self.moving = moving
        if changed and self.wheel_sink is not None:
            k = 2.0 * math.pi * self.params.pid_rate_hz / self.params.ticks_per_rev
            self.wheel_sink(left * k, right * k)

    def encoders(self) -> tuple[int, int]:
        if self.encoder_source is not None:
            left, right = self.encoder_source()
            return ra.wrap_int32(left - self._offset[0]), ra.wrap_int32(right - self._offset[1])
        return ra.wrap_int32(self._counts[0]), ra.wrap_int32(self._counts[1])

    def handle(self, line: str, now_ns: int) -> bytes:
        """Reply (with ``\\r\\n``) to one command line, as the firmware's ``runCommand``."""
        self.advance(now_ns)
        try:
            cmd, args = ra.decode_command(line)
        except ra.MotorProtocolError:
            return ra.encode_reply(ra.REPLY_INVALID)
        try:
            if cmd == ra.CMD_READ_ENCODERS:
                return ra.encode_encoders_reply(*self.encoders())
            if cmd == ra.CMD_MOTOR_SPEEDS and len(args) == 2:
                left, right = int(args[0]), int(args[1])
                self._last_cmd_ns = now_ns
                # The firmware stops and clears the PID on "m 0 0"; any other target moves.
                self._set_target(left, right, moving=(left, right) != (0, 0))
                return ra.encode_reply(ra.REPLY_OK)
            if cmd == ra.CMD_MOTOR_RAW_PWM and len(args) == 2:
                pl, pr = (max(-ra.PWM_MAX, min(ra.PWM_MAX, int(a))) for a in args)
                self._last_cmd_ns = now_ns
                full = self.params.pwm_full_ticks_per_frame
                left, right = round(pl * full / ra.PWM_MAX), round(pr * full / ra.PWM_MAX)
                self._set_target(left, right, moving=(left, right) != (0, 0))
                return ra.encode_reply(ra.REPLY_OK)
            if cmd == ra.CMD_RESET_ENCODERS:
                self._counts = [0, 0]
                if self.encoder_source is not None:
                    self._offset = list(self.encoder_source())
                return ra.encode_reply(ra.REPLY_OK)
            if cmd == ra.CMD_UPDATE_PID and len(args) == 1:
                kp, kd, ki, ko = (int(x) for x in args[0].split(":"))
                self.gains = ra.PidGains(kp, kd, ki, ko)
                return ra.encode_reply(ra.REPLY_OK)
            if cmd == ra.CMD_GET_BAUDRATE:
                return ra.encode_reply(str(self.params.baudrate))
        except ValueError:
            pass
        return ra.encode_reply(ra.REPLY_INVALID)


class MotorEmulator(PtyDevice):
    """The model behind a pty; :meth:`start` runs it in a daemon thread."""

    thread_name = "motor-emulator"

    def __init__(
        self,
        params: MotorEmulatorParams = MotorEmulatorParams(),
        wheel_sink: WheelSink | None = None,
        encoder_source: EncoderSource | None = None,
        link: str | None = None,
        clock: Callable[[], int] = time.monotonic_ns,
    ) -> None:
        self._clock = clock
        self.model = MotorControllerModel(params, clock(), wheel_sink, encoder_source)
        super().__init__(PtyPort(link))
        self._splitter = ra.CommandSplitter()
        self._lock = threading.Lock()
        self.lines: list[str] = []  # command lines received, in order

    def inject_garbage(self, data: bytes) -> None:
        """Write bytes to the host outside any reply (line noise, a reset banner)."""
        with self._lock:
            self.port.write(data)

    def unplug(self) -> None:
        """Pull the cable: the host's port fails until :meth:`plug`. The controller keeps its state."""
        with self._lock:
            self.port.unplug()

    def plug(self) -> None:
        with self._lock:
            self.port.plug()
            self._splitter = ra.CommandSplitter()

    def _run(self) -> None:
        while self._running.is_set():
            readable = self.port.wait_readable(0.005)
            with self._lock:
                now = self._clock()
                if readable:
                    for line in self._splitter.feed(self.port.read()):
                        self.lines.append(line)
                        self.port.write(self.model.handle(line, now))
                self.model.advance(now)  # the auto-stop fires even when the host is silent
                self.port.flush()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="ROSArduinoBridge motor-controller emulator on a pty")
    ap.add_argument("--link", default="/tmp/antnav-arduino", help="path of the port's symlink")
    ap.add_argument("--ticks-per-rev", type=float, default=1920.0)
    ap.add_argument("--pid-rate", type=float, default=30.0)
    args = ap.parse_args(argv)
    emu = MotorEmulator(MotorEmulatorParams(ticks_per_rev=args.ticks_per_rev, pid_rate_hz=args.pid_rate),
                        link=args.link)
    return emu.serve_forever("motor-controller emulator")


if __name__ == "__main__":
    raise SystemExit(main())
