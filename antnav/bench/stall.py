"""The benchmark's end-of-run rule for a robot that has stopped getting closer to its goal.

A run of the continuous world ends at the goal, at a collision or at the scenario's time limit.
A robot caught in a local minimum (a potential field's dead end) never reaches the goal and
circles until that limit. ``StallWatch`` ends such a run earlier, with its own reason
``stalled`` (counted as not reached): when the robot's distance to the goal (straight line, the
``SimState``'s ``distance_to_goal``) has not improved on its best so far by at least
``progress_m`` for ``window_s`` seconds of simulated time.

The default window, 40 s, is 1.6 times the longest such stretch of any run that reached its goal
on the shipped scenarios (about 25 s: backing out of ``dead_end``, where the way to the goal
first leads away from it), and a robot builder would call a robot that has not come 25 cm
closer to its goal in 40 s stuck. The rule is the same for every planner. ``stall_s=0`` turns it
off (the runs then end at the time limit, as ``antnav sim`` does).

Pure: no transport, no simulator import.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

STALLED = "stalled"
DEFAULT_STALL_S = 40.0
DEFAULT_PROGRESS_M = 0.25


@dataclass
class StallWatch:
    """Fed the run's SimState once per cycle; names the reason when the run has stalled.

    The ``stop`` of ``antnav.stack.inprocess.run_inprocess``.
    """

    window_s: float = DEFAULT_STALL_S
    progress_m: float = DEFAULT_PROGRESS_M
    best_m: float = math.inf
    best_at_s: float | None = None

    def __post_init__(self):
        for name in ("window_s", "progress_m"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value < math.inf:
                raise ValueError(f"stall {name} must be a positive finite number, got {value!r}")

    def update(self, time_s: float, distance_m: float) -> bool:
        """True when ``window_s`` have passed since the distance last improved by ``progress_m``."""
        if self.best_at_s is None or distance_m < self.best_m - self.progress_m:
            self.best_m, self.best_at_s = distance_m, time_s
            return False
        return time_s - self.best_at_s >= self.window_s

    def __call__(self, state) -> str | None:
        return STALLED if self.update(state.stamp / 1e9, float(state.distance_to_goal)) else None

    def detail(self) -> str:
        return (f"no progress towards the goal for {self.window_s:g} s of simulated time (never {self.progress_m:g} m "
                f"closer than its best, {self.best_m:.2f} m at {self.best_at_s:.1f} s)")
