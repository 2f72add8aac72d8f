"""The motor service: `cmd_vel` -> wheel speeds on the motor controller; encoders -> `wheel_ticks`.

It owns the safety stop (DESIGN.md): when no fresh `cmd_vel` arrived within `deadline_s`
(default 0.3 s), the wheels are commanded to zero and an `Event` ("deadline_stop") says so;
the next fresh command resumes ("deadline_resume"). Commands are clamped to the limits first.

Stop on any silence, at every level:
  - the first thing the service sends to the controller is zero (reason "start"), so a restarted
    motor never inherits a set-point;
  - the set-point in force is sent again every `keepalive_s` (0.1 s), so the controller's own
    timeout (the simulator's `wheel_timeout_s`, the firmware's auto-stop) can be short and still
    stop the wheels when this process dies;
  - `deadline_s` may not exceed MAX_DEADLINE_S (1 s) unless `deadline_override: true` is given,
    which is logged and announced (Event "deadline_override") at start;
  - the services the commands depend on (`upstream`: the LiDAR, odometry, perception, mapper,
    sub-goal and planner) are watched through their liveliness tokens: when one that was alive
    goes away (a crash, a cut link), the wheels stop at once (Event "upstream_lost") and commands
    are refused until it is back ("upstream_back"); a command computed from the dead service's
    last output must not keep the robot moving until the deadline. A service never seen alive
    (one this deployment does not run) is not waited for.

Backends (`backend` parameter):
  sim     the simulator: wheel speeds go out as `WheelCmd` on `sim/wheel_cmd`, encoder counts
          come in as `WheelTicks` on `sim/wheel_ticks` and are republished as `wheel_ticks`.
  serial  a ROSArduinoBridge controller on `port` (see docs/devices.md), polled every
          `poll_period_s` for its encoders.
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass

from antnav.messages import CmdVel, WheelCmd, WheelTicks
from antnav.services.motor.safety import Deadman, InvalidCommand, VelocityLimits, clamp_cmd, diff_drive_wheels
from antnav.services.runtime import Service
from antnav.services.runtime.params import build_params, check_field_types

BACKENDS = ("sim", "serial")
UPSTREAM = ("lidar", "odometry", "perception", "mapper", "subgoal", "planner")
MAX_DEADLINE_S = 1.0  # the longest safety deadline without an explicit override


@dataclass(frozen=True)
class MotorParams:
    backend: str = "sim"
    deadline_s: float = 0.3
    deadline_override: bool = False  # allow deadline_s > MAX_DEADLINE_S (logged)
    keepalive_s: float = 0.1  # re-send the set-point in force this often
    upstream: tuple = UPSTREAM  # services whose loss stops the wheels at once (by liveliness)
    poll_period_s: float = 0.02
    wheel_radius: float = 0.0625
    wheel_base: float = 0.35
    max_forward: float = 0.5
    max_reverse: float = 0.2
    max_omega: float = 1.5
    # serial backend
    port: str = ""
    baudrate: int = 57600
    ticks_per_rev: float = 1920.0
    pid_rate_hz: float = 30.0
    boot_wait_s: float = 2.0

    def __post_init__(self):
        check_field_types(self)
        if self.backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {self.backend!r}")
        if self.backend == "serial" and not self.port:
            raise ValueError("the serial backend needs a port")
        if not self.deadline_s > 0 or not self.poll_period_s > 0:
            raise ValueError("deadline_s and poll_period_s must be > 0")
        if self.deadline_s > MAX_DEADLINE_S and not self.deadline_override:
            raise ValueError(f"deadline_s {self.deadline_s} s is over the safe maximum of {MAX_DEADLINE_S} s "
                             f"(the wheels would run that long on a silent planner); set deadline_override: "
                             f"true to allow it")
        if isinstance(self.upstream, str) or not all(isinstance(x, str) for x in self.upstream):
            raise ValueError(f"upstream must be a list of service names, got {self.upstream!r}")
        object.__setattr__(self, "upstream", tuple(self.upstream))
        if not 0 < self.keepalive_s <= self.deadline_s:
            raise ValueError(f"keepalive_s must be in (0, deadline_s], got {self.keepalive_s}")


class MotorStage:
    """Clamp, deadline and wheel kinematics of the motor service; no transport, no device."""

    def __init__(self, params: MotorParams):
        self.params = params
        self.limits = VelocityLimits(params.max_forward, params.max_reverse, params.max_omega)
        self.deadman = Deadman(params.deadline_s)
        self.stopped = True  # no command yet: the wheels are at rest
        self.deadline_stops = 0
        self.invalid_commands = 0
        self.alive: set[str] = set()  # upstream services seen alive
        self.lost: set[str] = set()  # upstream services seen alive and gone since
        self.upstream_stops = 0
        self.held_commands = 0  # commands refused while an upstream service was lost

    def liveliness(self, service: str, alive: bool) -> str | None:
        """An upstream service came or went: "lost" (stop the wheels now), "back" (every lost one
        has returned) or None (nothing changes)."""
        if service not in self.params.upstream:
            return None
        if alive:
            self.alive.add(service)
            if service in self.lost:
                self.lost.discard(service)
                return None if self.lost else "back"
            return None
        if service not in self.alive:
            return None
        self.alive.discard(service)
        first = not self.lost
        self.lost.add(service)
        self.deadman.stop()
        self.stopped = True
        if first:
            self.upstream_stops += 1
            return "lost"
        return None

    def wheels(self, v: float, omega: float) -> tuple[float, float]:
        return diff_drive_wheels(v, omega, self.params.wheel_radius, self.params.wheel_base)

    def command(self, cmd: CmdVel, now_ns: int) -> tuple[float, float] | None:
        """Wheel speeds for a fresh command, or None if it is refused (counted)."""
        if self.lost:
            self.held_commands += 1
            return None
        try:
            v, omega = clamp_cmd(cmd.v, cmd.omega, self.limits)
            self.deadman.command(v, omega, now_ns)
        except InvalidCommand:
            self.invalid_commands += 1
            return None
        self.stopped = False
        return self.wheels(v, omega)

    def expired(self, now_ns: int) -> bool:
        """True once when the deadline passes without a fresh command (the wheels must stop)."""
        _v, _w, expired = self.deadman.output(now_ns)
        if expired and not self.stopped:
            self.stopped = True
            self.deadline_stops += 1
            return True
        return False


class SimMotorBackend:
    """The simulator's motor controller, reached over `sim/wheel_cmd` and `sim/wheel_ticks`."""

    def __init__(self, service: "MotorService"):
        self.service = service
        self.ticks = (0, 0)
        self.health: dict[str, int] = {"commands": 0}

    def open(self) -> None:
        pass

    def close(self) -> None:
        pass

    def set_wheel_speeds(self, left_rad_s: float, right_rad_s: float) -> None:
        s = self.service
        self.health["commands"] += 1
        s.publish("sim/wheel_cmd", WheelCmd(stamp=s.now_ns(), source_stamp=s.cmd_source, scan_stamp=s.cmd_scan,
                                            left=float(left_rad_s), right=float(right_rad_s), reason=s.cmd_reason))

    def read_encoders(self) -> tuple[int, int]:
        return self.ticks

    def reset_encoders(self) -> None:
        self.ticks = (0, 0)


class MotorService(Service):
    name = "motor"
    host = "robot"
    description = "cmd_vel -> motor controller, with the deadline safety stop; encoders -> wheel_ticks"

    def setup(self) -> None:
        self.params = p = build_params(MotorParams, self.config.params, "motor")
        self.stage = MotorStage(p)
        self.cmd_source = self.cmd_scan = 0
        self.cmd_reason = "start"
        self.setpoint = (0.0, 0.0)
        self._sent_at = 0.0  # monotonic time of the last set-point sent
        self.keepalives = 0
        if p.backend == "sim":
            self.backend = SimMotorBackend(self)
            self.subscribe("sim/wheel_ticks", WheelTicks, self.on_sim_ticks)
        else:
            from antnav.services.motor.rosarduino_backend import RosArduinoBackend, RosArduinoParams

            self.backend = RosArduinoBackend(RosArduinoParams(
                port=p.port, baudrate=p.baudrate, ticks_per_rev=p.ticks_per_rev, pid_rate_hz=p.pid_rate_hz,
                boot_wait_s=p.boot_wait_s))
        try:
            self.backend.open()
        except Exception as exc:  # a port that appears late (USB adapter, emulator): the backend reconnects
            self.state = "degraded"
            self.log(logging.WARNING, "open", f"motor: controller not reachable yet ({exc!r}); retrying")
        wait = getattr(self.transport, "wait_matched", None)
        if p.backend == "sim" and wait is not None:  # a fresh session has no routes yet: let the zero reach it
            wait(self.key("sim/wheel_cmd"), 1.0)
        self._drive(0.0, 0.0)  # before anything else: no set-point survives a restart
        if p.deadline_override and p.deadline_s > MAX_DEADLINE_S:
            self.logger.warning("motor: deadline_s %.3f s is over the safe maximum of %.1f s (deadline_override)",
                                p.deadline_s, MAX_DEADLINE_S)
        self.subscribe("cmd_vel", CmdVel, self.on_cmd)
        self.every(p.poll_period_s, self.poll)
        watch = getattr(self.transport, "watch_alive", None)
        if watch is not None:
            watch(f"antnav/{self.config.robot}/alive/*", lambda key, alive: self.post(lambda: self.on_alive(key, alive)))

    def on_alive(self, key: str, alive: bool) -> None:
        service = key.rsplit("/", 1)[-1]
        change = self.stage.liveliness(service, alive)
        if change == "lost":
            self.cmd_source = self.cmd_scan = 0
            self.cmd_reason = "upstream_lost"
            self._drive(0.0, 0.0)
            self.event("upstream_lost", "warning", f"{service} is gone: wheels stopped until it is back",
                       service=service)
        elif change == "back":
            self.event("upstream_back", "info", f"{service} is back: commands accepted again", service=service)

    def announce_params(self) -> None:
        super().announce_params()
        p = self.params
        if p.deadline_override and p.deadline_s > MAX_DEADLINE_S:
            self.event("deadline_override", "warning",
                       f"safety deadline {p.deadline_s:.3f} s, over the safe maximum of {MAX_DEADLINE_S} s",
                       deadline_ms=p.deadline_s * 1e3)

    def teardown(self) -> None:
        try:
            self.cmd_reason = "shutdown"
            self.backend.set_wheel_speeds(0.0, 0.0)
        except Exception as exc:  # the port may already be gone; the firmware's own auto-stop remains
            self.logger.warning("motor: could not stop the wheels at shutdown: %r", exc)
        self.backend.close()

    def _drive(self, left: float, right: float) -> None:
        self.setpoint = (left, right)
        self._sent_at = time.monotonic()
        try:
            self.backend.set_wheel_speeds(left, right)
        except Exception as exc:
            self.state = "degraded"
            self.log(logging.ERROR, "backend", f"motor: set_wheel_speeds failed: {exc!r}")

    def on_cmd(self, cmd: CmdVel) -> None:
        was_stopped = self.stage.stopped
        wheels = self.stage.command(cmd, self.now_ns())
        if wheels is None and self.stage.lost:
            return  # held (counted) until the lost service is back
        if wheels is None:
            self.log(logging.WARNING, "invalid", f"motor: refused a non-finite command v={cmd.v} omega={cmd.omega}")
            return
        if was_stopped and self.stage.deadline_stops:
            self.event("deadline_resume", "info", "fresh cmd_vel: driving again")
        self.cmd_source, self.cmd_scan, self.cmd_reason = cmd.stamp, cmd.scan_stamp, "follow"
        self._drive(*wheels)

    def check_deadline(self) -> None:
        if self.stage.expired(self.now_ns()):
            self.cmd_source = self.cmd_scan = 0
            self.cmd_reason = "deadline_stop"
            self._drive(0.0, 0.0)
            self.event("deadline_stop", "warning",
                       f"no fresh cmd_vel within {self.params.deadline_s * 1e3:.0f} ms: wheels stopped",
                       deadline_ms=self.params.deadline_s * 1e3)

    def poll(self) -> None:
        self.check_deadline()
        if time.monotonic() - self._sent_at >= self.params.keepalive_s:
            self.keepalives += 1
            self._drive(*self.setpoint)  # the controller times out on its own if this stops
        if self.params.backend == "serial":
            try:
                left, right = self.backend.read_encoders()
            except Exception as exc:
                self.state = "degraded"
                self.log(logging.WARNING, "encoders", f"motor: read_encoders failed: {exc!r}")
                return
            self.publish("wheel_ticks", WheelTicks(stamp=self.now_ns(), left=int(left), right=int(right),
                                                   source_stamp=self.cmd_source))

    def on_sim_ticks(self, ticks: WheelTicks) -> None:
        self.backend.ticks = (ticks.left, ticks.right)
        self.publish("wheel_ticks", WheelTicks(stamp=ticks.stamp, left=ticks.left, right=ticks.right,
                                               source_stamp=self.cmd_source))
        self.check_deadline()

    def health_extra(self) -> dict:
        st = self.stage
        return {"deadline_stops": st.deadline_stops, "invalid_commands": st.invalid_commands,
                "upstream_stops": st.upstream_stops, "held_commands": st.held_commands,
                "upstream_lost": ",".join(sorted(st.lost)), "stopped": st.stopped, "keepalives": self.keepalives, **{f"backend_{k}": v for k, v in self.backend.health.items()}}


if __name__ == "__main__":
    raise SystemExit(MotorService.cli())
