"""The simulated world: a differential-drive disc among static and moving obstacles, with a LiDAR.

``World(scenario, seed)`` is advanced by ``step(dt, wheel_left, wheel_right)`` with the
commanded wheel angular speeds (rad/s, positive drives forward), and read through
``pose``, ``ticks()``, ``scan()`` and the goal / collision properties. All randomness
(wheel slip, encoder noise, range noise, dropout) comes from one generator seeded by
``seed``, so the same scenario, seed and command sequence give the same trajectory.

Pure module: numpy and numba (through ``raycast``) only; time is simulated, never read.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from antnav.services.sim.raycast import (
    Geometry,
    cast_rays,
    geometry_from_grid,
    geometry_from_shapes,
    signed_distance,
)
from antnav.services.sim.scenario import Circle, Scenario, ScenarioError

# The motion of one step is checked for collisions at sub-steps of at most this
# fraction of the robot radius, so that a fast robot cannot tunnel through a thin wall.
_SUBSTEP_FRACTION = 0.5
# Contact is located by bisection on the travelled fraction to this many halvings
# (2^-20 of a step: far below any length the stack can resolve).
_BISECTIONS = 20
# A contact ends when the gap to the obstacle exceeds this (m), so that turning in place
# against a wall is not counted as a fresh collision at every step.
_CONTACT_RELEASE_M = 1e-3


def wrap_angle(a: float) -> float:
    """Wrap to (-pi, pi] (docs/conventions.md)."""
    a = math.fmod(a + math.pi, 2.0 * math.pi)
    if a <= 0.0:
        a += 2.0 * math.pi
    return a - math.pi


def integrate_arc(x: float, y: float, yaw: float, v: float, omega: float, dt: float):
    """Exact pose after moving with constant ``v`` (m/s) and ``omega`` (rad/s) for ``dt`` seconds.

    For omega != 0 the robot runs along a circle of radius v / omega:
    x' = x + v/omega (sin(yaw + omega dt) - sin yaw), y' = y - v/omega (cos(yaw + omega dt) - cos yaw).
    """
    if abs(omega) < 1e-9:
        return x + v * dt * math.cos(yaw), y + v * dt * math.sin(yaw), yaw
    yaw2 = yaw + omega * dt
    r = v / omega
    return x + r * (math.sin(yaw2) - math.sin(yaw)), y - r * (math.cos(yaw2) - math.cos(yaw)), yaw2


_arc = njit(cache=True)(integrate_arc)  # the same function compiled, for the kernels below


@njit(cache=True)
def _gap(f, x0, y0, yaw0, v, omega, dt, radius, segments, seg_poly, n_polys, circles):
    """Gap between the robot's disc and the nearest obstacle after the fraction ``f`` of the step."""
    x, y, _ = _arc(x0, y0, yaw0, v, omega, f * dt)
    return signed_distance(x, y, segments, seg_poly, n_polys, circles) - radius


@njit(cache=True)
def _motion(x0, y0, yaw0, v, omega, dt, radius, substep_fraction, bisections, segments, seg_poly, n_polys,
            circles):
    """The fraction of one step's motion the robot can make before touching an obstacle, and
    whether it touched one: sub-steps of at most ``substep_fraction`` of the radius, the first
    contact located by ``bisections`` halvings (``World.step``)."""
    frac = 1.0
    blocked = False
    gap0 = _gap(0.0, x0, y0, yaw0, v, omega, dt, radius, segments, seg_poly, n_polys, circles)
    if gap0 < 0.0:
        # Already overlapping (a moving obstacle ran into the robot, or the start is
        # inside an obstacle): allow only motion that does not deepen the overlap.
        blocked = True
        if _gap(1.0, x0, y0, yaw0, v, omega, dt, radius, segments, seg_poly, n_polys, circles) < gap0:
            frac = 0.0
        return frac, blocked
    n_sub = max(1, math.ceil(abs(v) * dt / (substep_fraction * radius)))
    lo = 0.0
    for k in range(1, n_sub + 1):
        f = k / n_sub
        if _gap(f, x0, y0, yaw0, v, omega, dt, radius, segments, seg_poly, n_polys, circles) < 0.0:
            blocked = True
            hi = f
            for _ in range(bisections):
                mid = 0.5 * (lo + hi)
                if _gap(mid, x0, y0, yaw0, v, omega, dt, radius, segments, seg_poly, n_polys, circles) < 0.0:
                    hi = mid
                else:
                    lo = mid
            frac = lo
            break
        lo = f
    return frac, blocked


@njit(cache=True)
def _too_near(r, range_min):
    """Returns closer than ``range_min`` become NaN (in place)."""
    for i in range(r.shape[0]):
        if math.isfinite(r[i]) and r[i] < range_min:
            r[i] = np.nan
    return r


@njit(cache=True)
def _too_near_f32(r, range_min):
    """``_too_near`` and the float32 of the message in one pass."""
    out = np.empty(r.shape[0], np.float32)
    for i in range(r.shape[0]):
        v = r[i]
        out[i] = np.nan if math.isfinite(v) and v < range_min else v
    return out


class World:
    """One run of a scenario. Not thread-safe; one owner steps it (the sim service)."""

    def __init__(self, scenario: Scenario, seed: int = 0):
        self.scenario = scenario
        self.robot = scenario.robot
        self.lidar = scenario.lidar
        self._rng = np.random.default_rng(seed)
        static = geometry_from_shapes(scenario.obstacles)
        if scenario.map is not None:
            m = scenario.map
            static = static.concat(geometry_from_grid(~m.grid.world_passable(), m.cell_size))
        self.static = static
        self._x, self._y, self._yaw = scenario.start.x, scenario.start.y, wrap_angle(scenario.start.yaw)
        self.goal = scenario.goal  # the goal in force: the scenario's, until the sim adopts another
        self.time_s = 0.0
        # Actual wheel angular speeds (rad/s) after the limits: the motor's state.
        self._w = (0.0, 0.0)  # floats, not arrays: the same IEEE operations at a fraction of the cost
        self._ticks = [0.0, 0.0]  # float accumulators; ticks() rounds
        self._v = 0.0
        self._omega = 0.0
        self.collisions = 0
        self.events: list[dict] = []
        self._in_contact = False
        self.distance_travelled = 0.0
        rel = self.lidar.angle_min + np.arange(self.lidar.beams) * self.lidar.angle_increment
        self._beam_angles = rel.astype(np.float64)
        self._moving_at: tuple[float, Geometry] | None = None  # the last geometry_at with movers, by time

    # ------------------------------------------------------------------ state
    def snapshot(self) -> dict:
        """Everything that evolves, as plain data (JSON-able): a restarted simulator `restore`s it
        and the run goes on where it was, encoder counts included (docs/stack.md, restarts)."""
        return {"x": self._x, "y": self._y, "yaw": self._yaw, "time_s": self.time_s,
                "w": [float(v) for v in self._w], "ticks": [float(v) for v in self._ticks],
                "v": self._v, "omega": self._omega, "collisions": self.collisions, "events": list(self.events),
                "in_contact": self._in_contact, "distance_travelled": self.distance_travelled,
                "rng": self._rng.bit_generator.state}

    def restore(self, state: dict) -> None:
        """Continue from a `snapshot` of a world of the same scenario."""
        self._x, self._y, self._yaw = float(state["x"]), float(state["y"]), float(state["yaw"])
        self.time_s = float(state["time_s"])
        w0, w1 = (float(v) for v in state["w"])
        self._w = (w0, w1)
        self._ticks = [float(v) for v in state["ticks"]]
        if len(self._ticks) != 2:
            raise ValueError(f"ticks must hold two counts, got {state['ticks']!r}")
        self._v, self._omega = float(state["v"]), float(state["omega"])
        self.collisions = int(state["collisions"])
        self.events = list(state["events"])
        self._in_contact = bool(state["in_contact"])
        self.distance_travelled = float(state["distance_travelled"])
        self._rng.bit_generator.state = state["rng"]

    @property
    def pose(self) -> tuple[float, float, float]:
        """Ground-truth ``(x, y, yaw)`` in the world frame."""
        return (self._x, self._y, self._yaw)

    @property
    def velocity(self) -> tuple[float, float]:
        """Ground-truth body ``(v, omega)`` of the last step (after limits and slip)."""
        return (self._v, self._omega)

    @property
    def wheel_speeds(self) -> tuple[float, float]:
        """Actual wheel angular speeds (rad/s) after the speed and acceleration limits."""
        return self._w

    def ticks(self) -> tuple[int, int]:
        """Cumulative encoder ticks (left, right) as int64 counts; forward is positive."""
        t = np.rint(self._ticks).astype(np.int64)
        return (t[0], t[1])

    @property
    def distance_to_goal(self) -> float:
        return math.hypot(self.goal.x - self._x, self.goal.y - self._y)

    @property
    def reached_goal(self) -> bool:
        return self.distance_to_goal <= self.goal.tolerance

    @property
    def timed_out(self) -> bool:
        return self.time_s >= self.scenario.time_limit_s

    @property
    def beam_angles(self) -> np.ndarray:
        """Beam angles in the robot frame, counter-clockwise from +x (``angle_min + i * increment``)."""
        return self._beam_angles.copy()

    def moving_shapes(self, t: float | None = None):
        """The moving obstacles as ``Circle``/``Box`` at time ``t`` (default: now)."""
        t = self.time_s if t is None else t
        return [m.shape_at(t) for m in self.scenario.moving_obstacles]

    def geometry_at(self, t: float | None = None) -> Geometry:
        """Static plus moving obstacles at time ``t`` (default: now), as ray-cast arrays.

        The arrays are those of ``static.concat(geometry_from_shapes(moving_shapes(t)))``, built
        directly (the movers' rings and circles in their order after the static ones); the last
        time's are kept, since a step's end is the next scan's time."""
        if not self.scenario.moving_obstacles:
            return self.static
        t = self.time_s if t is None else t
        if self._moving_at is not None and self._moving_at[0] == t:
            return self._moving_at[1]
        rows, circles, seg_poly = [], [], []
        n_polys = self.static.n_polys
        for m in self.scenario.moving_obstacles:
            shape = m.shape_at(t)
            if isinstance(shape, Circle):
                circles.append((shape.center[0], shape.center[1], shape.radius))
                continue
            pts = shape.corners()  # a Box (a mover is a circle or a box): its closed ring of edges
            for i in range(len(pts)):
                a, b = pts[i], pts[(i + 1) % len(pts)]
                rows.append((a[0], a[1], b[0], b[1]))
                seg_poly.append(n_polys)
            n_polys += 1
        st = self.static
        g = Geometry(
            np.concatenate([st.segments, np.array(rows, dtype=float).reshape(-1, 4)]),
            np.concatenate([st.seg_poly, np.array(seg_poly, dtype=np.int64)]),
            n_polys,
            np.concatenate([st.circles, np.array(circles, dtype=float).reshape(-1, 3)]),
        )
        self._moving_at = (t, g)
        return g

    def clearance(self, x: float, y: float, t: float | None = None) -> float:
        """Gap between the robot disc centred at ``(x, y)`` and the nearest obstacle (negative: overlap)."""
        g = self.geometry_at(t)
        return signed_distance(x, y, g.segments, g.seg_poly, g.n_polys, g.circles) - self.robot.radius

    # ------------------------------------------------------------------ motion
    def _limit(self, dt: float, wheel_left: float, wheel_right: float) -> tuple[float, float]:
        """Commanded wheel speeds -> actual ones: body speed limits, then wheel acceleration limit."""
        rb = self.robot
        r, b = rb.wheel_radius, rb.wheel_base
        v = r * (wheel_left + wheel_right) / 2.0
        omega = r * (wheel_right - wheel_left) / b
        v = min(max(v, -rb.v_max), rb.v_max)
        omega = min(max(omega, -rb.omega_max), rb.omega_max)
        # a_max bounds each wheel's rim acceleration, which bounds dv by a_max dt
        # and d(omega) by 2 a_max dt / b. (Scalars: the same operations, in the same order, as
        # the former two-element arrays; np.clip is min(max(x, lo), hi) and lo < 0 < hi here.)
        dw = rb.a_max * dt / r
        w0, w1 = self._w
        t0 = (v - omega * b / 2.0) / r
        t1 = (v + omega * b / 2.0) / r
        return w0 + min(max(t0 - w0, -dw), dw), w1 + min(max(t1 - w1, -dw), dw)

    def _slip_factors(self) -> tuple[float, float]:
        """Per-wheel fraction of rim speed that reaches the ground, for this step.

        Slip is uniform on an interval symmetric about the configured mean (so its
        mean is exactly ``slip``): [0, 2 slip] for slip <= 0.5, [2 slip - 1, 1] above.
        """
        m = self.robot.slip
        if m <= 0.0:
            return 1.0, 1.0
        lo, hi = max(0.0, 2.0 * m - 1.0), min(1.0, 2.0 * m)
        u = self._rng.uniform(lo, hi, size=2)
        return 1.0 - float(u[0]), 1.0 - float(u[1])

    def step(self, dt: float, wheel_left: float, wheel_right: float) -> bool:
        """Advance ``dt`` seconds with commanded wheel angular speeds (rad/s).

        Returns True when the robot touched an obstacle during this step (it is then
        stopped at contact and its wheels stall; a new contact is counted in
        ``collisions`` and logged in ``events``).
        """
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f"dt must be a positive finite number of seconds, got {dt!r}")
        if not (math.isfinite(wheel_left) and math.isfinite(wheel_right)):
            raise ValueError(f"wheel speeds must be finite, got {wheel_left!r}, {wheel_right!r}")
        rb = self.robot
        w0, w1 = self._limit(dt, wheel_left, wheel_right)
        s0, s1 = self._slip_factors()
        g0, g1 = w0 * rb.wheel_radius * s0, w1 * rb.wheel_radius * s1
        v = (g0 + g1) / 2.0
        omega = (g1 - g0) / rb.wheel_base
        t1 = self.time_s + dt

        x0, y0, yaw0 = self._x, self._y, self._yaw
        g = self.geometry_at(t1)
        frac, blocked = _motion(x0, y0, yaw0, v, omega, dt, rb.radius, _SUBSTEP_FRACTION, _BISECTIONS,
                                g.segments, g.seg_poly, g.n_polys, g.circles)

        x, y, yaw = integrate_arc(x0, y0, yaw0, v, omega, frac * dt)
        self.distance_travelled += math.hypot(x - x0, y - y0) if frac > 0 else 0.0
        self._x, self._y, self._yaw = x, y, wrap_angle(yaw)
        # Encoders count wheel rotation (not ground motion): slip fools odometry, as on the robot.
        step_s = frac * dt
        inc0 = w0 * step_s * rb.ticks_per_rev / (2.0 * math.pi)
        inc1 = w1 * step_s * rb.ticks_per_rev / (2.0 * math.pi)
        if rb.encoder_noise > 0.0:
            noise = self._rng.normal(0.0, rb.encoder_noise, size=2)
            inc0, inc1 = inc0 + float(noise[0]), inc1 + float(noise[1])
        self._ticks[0] += inc0
        self._ticks[1] += inc1
        self.time_s = t1
        if frac < 1.0:
            self._w = (0.0, 0.0)  # stalled against the obstacle
            self._v, self._omega = 0.0, 0.0
        else:
            self._w = (w0, w1)
            self._v, self._omega = v, omega
        if blocked:
            if not self._in_contact:
                self.collisions += 1
                self.events.append(self._collision_event(x, y, t1))
            self._in_contact = True
        elif self._in_contact:
            # Turning in place or sliding along the obstacle is still the same contact;
            # it ends once the robot has moved clear of it.
            self._in_contact = _gap(frac, x0, y0, yaw0, v, omega, dt, rb.radius, g.segments, g.seg_poly,
                                    g.n_polys, g.circles) < _CONTACT_RELEASE_M
        return blocked

    def _collision_event(self, x: float, y: float, t: float) -> dict:
        static_gap = signed_distance(
            x, y, self.static.segments, self.static.seg_poly, self.static.n_polys, self.static.circles
        ) - self.robot.radius
        moving_gap = math.inf
        which = "static"
        for i, shape in enumerate(self.moving_shapes(t)):
            g = geometry_from_shapes([shape])
            d = signed_distance(x, y, g.segments, g.seg_poly, g.n_polys, g.circles) - self.robot.radius
            if d < moving_gap:
                moving_gap = d
                if d < static_gap:
                    which = f"moving[{i}]"
        return {"type": "collision", "time_s": t, "x": x, "y": y, "yaw": self._yaw, "with": which}

    # ------------------------------------------------------------------ sensing
    def scan(self) -> np.ndarray:
        """One LiDAR sweep at the current pose and time: float32 ranges (beams,).

        Beams CCW from the robot's +x (``beam_angles``). ``inf``: no return within
        ``range_max`` (also when noise pushes a return beyond it); ``nan``: a dropped
        beam (probability ``dropout``) or a return closer than ``range_min``;
        Gaussian noise of ``noise_std`` on every return. The sweep is taken at one
        instant (no motion skew).
        """
        g = self.geometry_at()
        lidar = self.lidar
        r = cast_rays(self._x, self._y, self._beam_angles + self._yaw, g.segments, g.circles, lidar.range_max)
        if lidar.noise_std > 0.0:
            r = np.where(np.isfinite(r), r + self._rng.normal(0.0, lidar.noise_std, size=r.shape), r)
            r = np.where(r > lidar.range_max, np.inf, r)
        if lidar.dropout > 0.0:
            r = _too_near(r, lidar.range_min)
            r = np.where(self._rng.random(r.shape) < lidar.dropout, np.nan, r)
            return r.astype(np.float32)
        return _too_near_f32(r, lidar.range_min)


def check_placement(scenario: Scenario) -> None:
    """The start and the goal must be places the robot can be: inside a map's extent, the
    robot's disc at the start clear of every obstacle (moving ones at time 0), the goal point
    not inside an obstacle. Raises ScenarioError naming which."""
    world = World(scenario)
    for what, x, y in (("start", scenario.start.x, scenario.start.y), ("goal", scenario.goal.x, scenario.goal.y)):
        if scenario.map is not None:
            m = scenario.map
            half = m.cell_size / 2.0
            w, h = m.grid.width * m.cell_size - half, m.grid.height * m.cell_size - half
            if not (-half <= x <= w and -half <= y <= h):
                raise ScenarioError(f"{what}: ({x:g}, {y:g}) is outside the map ({-half:g}..{w:g}, {-half:g}..{h:g} m)")
        gap = world.clearance(x, y, 0.0)
        if what == "start" and gap < 0.0:
            raise ScenarioError(f"start: the robot at ({x:g}, {y:g}) overlaps an obstacle by {-gap:.3f} m")
        if what == "goal" and gap + scenario.robot.radius < 0.0:
            raise ScenarioError(f"goal: ({x:g}, {y:g}) is inside an obstacle")
