"""The `moving` scenario (the paper's experiment 2) makes the stack give way to moving obstacles.

Its two movers are timed to cross the robot's route as the robot gets there. The test drives
the whole stack in one process (antnav/stack/inprocess.py, the same stages as `antnav sim
--lockstep`) twice: once with the movers taken out, to get the route the stack drives when
nothing moves, and once as shipped. On the first route each mover would hit the robot; in the
real run the robot comes close to each (it met them) and still reaches the goal untouched.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from antnav.services.sim.scenario import MovingObstacle, load_scenario
from antnav.stack.inprocess import run_inprocess


def clearance(mover: MovingObstacle, t: float, x: float, y: float, robot_radius: float) -> float:
    """Gap between the robot disc at (x, y) and the mover at time t (negative: they overlap)."""
    cx, cy = mover.position(t)
    if mover.shape == "circle":
        return math.hypot(x - cx, y - cy) - mover.radius - robot_radius
    assert mover.yaw == 0.0  # the shipped box is axis-aligned
    dx = max(abs(x - cx) - mover.size[0] / 2, 0.0)
    dy = max(abs(y - cy) - mover.size[1] / 2, 0.0)
    return math.hypot(dx, dy) - robot_radius


def closest(run, mover, robot_radius):
    gaps = [clearance(mover, s.stamp / 1e9, s.x, s.y, robot_radius) for s in run.states]
    i = int(np.argmin(gaps))
    return gaps[i], run.states[i].stamp / 1e9


@pytest.fixture(scope="module")
def runs():
    scn = load_scenario("moving")
    still = dataclasses.replace(scn, moving_obstacles=())
    return scn, run_inprocess(still), run_inprocess(scn)


def test_each_mover_would_hit_the_robot_on_the_route_driven_when_nothing_moves(runs):
    scn, still, _real = runs
    assert still.summary["reached"] and still.summary["collisions"] == 0
    assert len(scn.moving_obstacles) == 2
    for mover in scn.moving_obstacles:
        gap, _t = closest(still, mover, scn.robot.radius)
        assert gap < -0.1, f"{mover.shape} misses the undisturbed route by {gap:.2f} m"


def test_the_stack_gives_way_and_reaches_the_goal_untouched(runs):
    scn, still, real = runs
    assert real.summary["reached"] and real.summary["collisions"] == 0
    for mover in scn.moving_obstacles:
        gap, t = closest(real, mover, scn.robot.radius)
        assert 0.0 < gap < 0.5, f"{mover.shape}: closest gap {gap:.2f} m at t = {t:.1f} s"
    # giving way costs time and distance against the undisturbed route
    assert real.summary["sim_time_s"] > still.summary["sim_time_s"]
    assert real.summary["path_length_m"] > still.summary["path_length_m"]
