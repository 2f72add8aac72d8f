"""Differential-drive odometry from cumulative wheel-encoder ticks.

Pure. Per update, the wheel arc lengths ``d_l, d_r`` (ticks / ticks_per_rev *
2 pi r) give the travelled distance ``ds = (d_l + d_r) / 2`` and the heading change
``dth = (d_r - d_l) / b``. The pose moves along the exact circular arc:

    x += ds / dth * (sin(yaw + dth) - sin(yaw))
    y -= ds / dth * (cos(yaw + dth) - cos(yaw))

(the straight-line limit ``x += ds cos(yaw)``, ``y += ds sin(yaw)`` when ``dth`` is
tiny), so a constant-speed turn integrates without the drift of the Euler step.

Counters: a controller's signed ``counter_bits`` counter wraps; differences are
taken modulo ``2^bits``. A reset (the counter jumping back to about zero, e.g. the
controller rebooted or someone sent ``r``) is told from motion by plausibility: a
change larger than the wheels can turn in the elapsed time (``max_wheel_speed``)
that lands within ``reset_window_ticks`` of zero is a reset; the ticks counted
since it (the new value) are taken as this step's motion, so the pose does not
jump. An implausible change that is not a reset is a glitch: it is counted and
ignored (the counter is re-based on the new value).
"""
from __future__ import annotations

import math
from dataclasses import dataclass


class OdometryError(Exception):
    """Base of the odometry errors."""


class StampError(OdometryError):
    """A sample stamped earlier than the previous one."""


@dataclass(frozen=True)
class DiffDriveParams:
    """Geometry of the base and its encoders."""

    wheel_radius: float = 0.0625  # m
    wheel_base: float = 0.35  # m, distance between the wheels' contact points
    ticks_per_rev: float = 1920.0  # encoder ticks per wheel revolution
    counter_bits: int | None = 32  # width of the controller's signed counter; None = never wraps
    max_wheel_speed: float = 60.0  # rad/s; faster apparent motion is a reset or a glitch
    reset_window_ticks: int | None = None  # |new count| <= this after a jump = reset; None = 1 rev

    def __post_init__(self) -> None:
        for name in ("wheel_radius", "wheel_base", "ticks_per_rev", "max_wheel_speed"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive finite number, got {v}")
        if self.counter_bits is not None and not 8 <= self.counter_bits <= 64:
            raise ValueError(f"counter_bits must be in 8..64 or None, got {self.counter_bits}")
        if self.reset_window_ticks is not None and self.reset_window_ticks < 0:
            raise ValueError(f"reset_window_ticks must be >= 0, got {self.reset_window_ticks}")

    @property
    def metres_per_tick(self) -> float:
        return 2.0 * math.pi * self.wheel_radius / self.ticks_per_rev


def _wrap_angle(a: float) -> float:
    w = math.fmod(a + math.pi, 2.0 * math.pi)
    if w <= 0.0:
        w += 2.0 * math.pi
    return w - math.pi  # in (-pi, pi]


class DiffDriveOdometry:
    """Integrates (left, right) cumulative ticks into a pose in the odometry frame."""

    def __init__(self, params: DiffDriveParams = DiffDriveParams()) -> None:
        self.params = params
        self.x = 0.0
        self.y = 0.0
        self.yaw = 0.0
        self.v = 0.0
        self.omega = 0.0
        self._last: tuple[int, int] | None = None
        self._stamp: int | None = None
        self.resets = 0
        self.glitches = 0

    def snapshot(self) -> dict:
        """The integration state as plain data: pose, the last counters and their stamp."""
        return {"x": self.x, "y": self.y, "yaw": self.yaw, "last": None if self._last is None else list(self._last),
                "stamp": self._stamp}

    def restore(self, state: dict) -> None:
        """Continue from a `snapshot`: the next sample's counters are taken relative to its."""
        self.x, self.y, self.yaw = float(state["x"]), float(state["y"]), _wrap_angle(float(state["yaw"]))
        last = state.get("last")
        self._last = None if last is None else (int(last[0]), int(last[1]))
        self._stamp = None if state.get("stamp") is None else int(state["stamp"])

    def reset_pose(self, x: float = 0.0, y: float = 0.0, yaw: float = 0.0) -> None:
        """Set the pose; the next sample continues from the current counters."""
        self.x, self.y, self.yaw = float(x), float(y), _wrap_angle(float(yaw))

    def _delta(self, new: int, old: int, dt_s: float | None) -> int:
        p = self.params
        raw = new - old
        if p.counter_bits is not None:
            m = 1 << p.counter_bits
            raw = ((raw + m // 2) % m) - m // 2
        if dt_s is None:
            return raw  # two samples with one stamp: no time base to judge plausibility
        limit = p.max_wheel_speed * dt_s / (2.0 * math.pi) * p.ticks_per_rev + 1.0
        if abs(raw) <= limit:
            return raw
        window = p.ticks_per_rev if p.reset_window_ticks is None else p.reset_window_ticks
        if abs(new) <= window:
            self.resets += 1
            return new  # counted from zero since the reset
        self.glitches += 1
        return 0

    def update(self, left_ticks: int, right_ticks: int, stamp_ns: int) -> tuple[float, float, float, float, float]:
        """Add one sample; returns ``(x, y, yaw, v, omega)``. The first sample only initialises."""
        left_ticks, right_ticks, stamp_ns = int(left_ticks), int(right_ticks), int(stamp_ns)
        if self._last is None:
            self._last, self._stamp = (left_ticks, right_ticks), stamp_ns
            return self.x, self.y, self.yaw, self.v, self.omega
        if stamp_ns < self._stamp:
            raise StampError(f"wheel ticks stamped {stamp_ns} after a sample stamped {self._stamp}")
        dt_s = (stamp_ns - self._stamp) / 1e9
        plaus_dt = dt_s if dt_s > 0 else None
        dl = self._delta(left_ticks, self._last[0], plaus_dt)
        dr = self._delta(right_ticks, self._last[1], plaus_dt)
        self._last, self._stamp = (left_ticks, right_ticks), stamp_ns

        k = self.params.metres_per_tick
        sl, sr = dl * k, dr * k
        ds = 0.5 * (sl + sr)
        dth = (sr - sl) / self.params.wheel_base
        yaw = self.yaw
        if abs(dth) < 1e-9:
            self.x += ds * math.cos(yaw + 0.5 * dth)
            self.y += ds * math.sin(yaw + 0.5 * dth)
        else:
            rad = ds / dth
            self.x += rad * (math.sin(yaw + dth) - math.sin(yaw))
            self.y -= rad * (math.cos(yaw + dth) - math.cos(yaw))
        self.yaw = _wrap_angle(yaw + dth)
        if dt_s > 0:
            self.v, self.omega = ds / dt_s, dth / dt_s
        return self.x, self.y, self.yaw, self.v, self.omega
