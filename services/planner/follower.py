"""Path following shared by every planner: a path becomes a velocity command.

Every planner (improved ACO, conventional ACO, A*, APF, BFO) hands its path to
the same follower, so that a comparison between planners measures the planners
and not their controllers (DESIGN.md, "Processes and data flow").

Two forms of motion are provided:

* ``follow``: for the differential-drive robot (simulated or real). A pure
  pursuit law steers toward a look-ahead point on the first steps of the path;
  the command is bounded by the speed limits and may change from the previous
  command by at most ``a_max * dt`` (linear) and ``alpha_max * dt`` (angular),
  so the wheels never see a step they cannot follow. A large heading error
  turns the robot in place first, because a differential drive can, and a
  forward arc with a large error would sweep the robot body into the expanded
  margin the planner kept clear.
* ``grid_step``: the paper's simulation model, one grid cell per step
  (section 3.3, Step 6: "the robot moves one step along the sub-path to the
  next position l_2").

Pure numpy; no transport imports; no wall clock (``dt`` is passed in).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from antnav.services.planner.base import PlannerError


class FollowerError(PlannerError, ValueError):
    """A malformed input to the follower (bad path array, pose, command or dt)."""


@dataclass(frozen=True)
class FollowerParams:
    """Limits and gains of the path follower.

    Defaults suit the paper's robot in its corridor experiment (0.2 m/s there;
    0.4 m/s is the default simulation speed) on a local grid of ~0.1 m cells.
    """

    v_max: float = 0.4  # m/s, forward speed limit (the robot never reverses)
    omega_max: float = 1.5  # rad/s, yaw-rate limit
    a_max: float = 0.5  # m/s^2, linear acceleration limit
    alpha_max: float = 3.0  # rad/s^2, angular acceleration limit
    lookahead_cells: int = 3  # the pursuit point is this many path points past the nearest one
    goal_tolerance: float = 0.05  # m; within it of the path's last point the target speed is zero
    turn_in_place_angle: float = math.radians(60.0)  # rad; larger heading errors turn in place

    def __post_init__(self):
        for name in ("v_max", "omega_max", "a_max", "alpha_max"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise FollowerError(f"FollowerParams.{name} must be a finite number > 0, got {value!r}")
        if isinstance(self.lookahead_cells, bool) or not isinstance(self.lookahead_cells, int) \
                or self.lookahead_cells < 1:
            raise FollowerError(
                f"FollowerParams.lookahead_cells must be an integer >= 1, got {self.lookahead_cells!r}"
            )
        if not (math.isfinite(self.goal_tolerance) and self.goal_tolerance >= 0):
            raise FollowerError(
                f"FollowerParams.goal_tolerance must be a finite number >= 0, got {self.goal_tolerance!r}"
            )
        if not (0 < self.turn_in_place_angle <= math.pi):
            raise FollowerError(
                "FollowerParams.turn_in_place_angle must lie in (0, pi], "
                f"got {self.turn_in_place_angle!r}"
            )


def _wrap(angle: float) -> float:
    """Wrap an angle to (-pi, pi] (docs/conventions.md)."""
    wrapped = math.atan2(math.sin(angle), math.cos(angle))
    return math.pi if wrapped == -math.pi else wrapped


def _finite_tuple(value, size: int, what: str) -> tuple[float, ...]:
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise FollowerError(f"{what} must be {size} numbers, got {value!r}") from None
    if arr.size != size or not np.all(np.isfinite(arr)):
        raise FollowerError(f"{what} must be {size} finite numbers, got {value!r}")
    return tuple(float(v) for v in arr)


def _step_toward(previous: float, target: float, max_change: float) -> float:
    """``target`` clipped to ``previous +- max_change`` (the acceleration limit)."""
    return min(max(target, previous - max_change), previous + max_change)


def follow(
    path_xy: np.ndarray,
    pose: tuple[float, float, float],
    prev_cmd: tuple[float, float],
    dt: float,
    params: FollowerParams,
) -> tuple[float, float]:
    """Velocity command ``(v, omega)`` that follows ``path_xy`` from ``pose``.

    ``path_xy`` is a ``(k, 2)`` array of world points (cell centres of the
    planner's path, start first); ``pose`` is ``(x, y, yaw)``; ``prev_cmd`` is the
    command sent on the previous cycle and ``dt`` the time since then (s).

    The target point is ``lookahead_cells`` points past the path point nearest
    the robot (or the last point). With heading error ``e`` to it and distance
    ``L``, pure pursuit gives the curvature ``kappa = 2 sin(e) / L``; the forward
    speed is ``v_max * cos(e)`` (slower on sharper turns), capped by
    ``sqrt(2 a_max d)`` so that the robot can stop at the path's end at distance
    ``d``, and reduced further if ``|kappa v|`` would exceed ``omega_max``. When
    ``|e| > turn_in_place_angle`` the target is a pure rotation. Within
    ``goal_tolerance`` of the last point, and for an empty path (a planner that
    failed), the target is standstill. The target is then rate-limited from
    ``prev_cmd`` and clipped to ``[0, v_max]`` x ``[-omega_max, omega_max]``.
    """
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise FollowerError(f"dt must be a finite number > 0, got {dt!r}")
    x, y, yaw = _finite_tuple(pose, 3, "pose")
    v_prev, w_prev = _finite_tuple(prev_cmd, 2, "prev_cmd")
    path = np.asarray(path_xy, dtype=float)
    if path.size == 0:
        path = path.reshape(0, 2)
    if path.ndim != 2 or path.shape[1] != 2:
        raise FollowerError(f"path_xy must have shape (k, 2), got {path.shape}")
    if not np.all(np.isfinite(path)):
        raise FollowerError("path_xy must hold finite coordinates")

    v_target, w_target = 0.0, 0.0
    if len(path):
        end_distance = math.hypot(path[-1, 0] - x, path[-1, 1] - y)
        if end_distance > params.goal_tolerance:
            nearest = int(np.argmin(np.hypot(path[:, 0] - x, path[:, 1] - y)))
            target = path[min(nearest + params.lookahead_cells, len(path) - 1)]
            dx, dy = float(target[0] - x), float(target[1] - y)
            distance = math.hypot(dx, dy)
            error = _wrap(math.atan2(dy, dx) - yaw) if distance > 0 else 0.0
            if abs(error) > params.turn_in_place_angle:
                w_target = math.copysign(params.omega_max, error)
            else:
                curvature = 2.0 * math.sin(error) / distance if distance > 0 else 0.0
                v_target = params.v_max * math.cos(error)
                v_target = min(v_target, math.sqrt(2.0 * params.a_max * end_distance))
                if abs(curvature) * v_target > params.omega_max:
                    v_target = params.omega_max / abs(curvature)
                w_target = curvature * v_target

    v = _step_toward(v_prev, v_target, params.a_max * dt)
    w = _step_toward(w_prev, w_target, params.alpha_max * dt)
    v = min(max(v, 0.0), params.v_max)
    w = min(max(w, -params.omega_max), params.omega_max)
    return v, w


def grid_step(path_cells: np.ndarray) -> tuple[int, int]:
    """The next cell of a cell path: the paper's one-cell-per-step motion.

    ``path_cells`` is a ``(k, 2)`` ``(row, col)`` path whose first cell is the
    robot's. Returns the second cell, or the first when the path has one cell
    (the robot is already at its end).
    """
    path = np.asarray(path_cells)
    if path.ndim != 2 or path.shape[1] != 2 or len(path) == 0:
        raise FollowerError(f"path_cells must be a non-empty (k, 2) array, got shape {path.shape}")
    if not np.issubdtype(path.dtype, np.integer):
        raise FollowerError(f"path_cells must hold integer cells, got dtype {path.dtype}")
    nxt = path[1] if len(path) > 1 else path[0]
    return int(nxt[0]), int(nxt[1])
