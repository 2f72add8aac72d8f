"""The shared path follower: limits, steering direction, stopping, and the grid step."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from antnav.services.planner.follower import FollowerError, FollowerParams, follow, grid_step

P = FollowerParams()  # v_max 0.4, omega_max 1.5, a_max 0.5, alpha_max 3.0
DT = 0.1


def _line(x0, y0, x1, y1, n=20):
    t = np.linspace(0.0, 1.0, n)
    return np.stack([x0 + t * (x1 - x0), y0 + t * (y1 - y0)], axis=1)


finite = st.floats(-5.0, 5.0, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(
    pts=st.lists(st.tuples(finite, finite), min_size=0, max_size=8),
    x=finite, y=finite, yaw=st.floats(-math.pi, math.pi),
    v_prev=st.floats(0.0, 0.4), w_prev=st.floats(-1.5, 1.5),
    dt=st.floats(0.01, 0.5),
)
def test_limits_hold_for_any_path(pts, x, y, yaw, v_prev, w_prev, dt):
    path = np.array(pts, dtype=float).reshape(-1, 2)
    v, w = follow(path, (x, y, yaw), (v_prev, w_prev), dt, P)
    assert 0.0 <= v <= P.v_max
    assert -P.omega_max <= w <= P.omega_max
    assert abs(v - v_prev) <= P.a_max * dt + 1e-12
    assert abs(w - w_prev) <= P.alpha_max * dt + 1e-12


def test_straight_path_ahead_gives_no_turn():
    v, w = follow(_line(0, 0, 3, 0), (0.0, 0.0, 0.0), (P.v_max, 0.0), DT, P)
    assert v == pytest.approx(P.v_max)
    assert w == pytest.approx(0.0, abs=1e-12)


def test_path_to_the_left_turns_left_and_to_the_right_turns_right():
    left = follow(_line(0, 0, 1, 1), (0.0, 0.0, 0.0), (0.2, 0.0), DT, P)
    right = follow(_line(0, 0, 1, -1), (0.0, 0.0, 0.0), (0.2, 0.0), DT, P)
    assert left[1] > 0.0
    assert right[1] < 0.0
    assert left[1] == pytest.approx(-right[1])


def test_pure_pursuit_command_hand_computed():
    # Target (1, 1) from (0, 0) heading +x: error 45 deg, L = sqrt 2,
    # kappa = 2 sin(45 deg) / sqrt 2 = 1; v = v_max cos 45 = 0.4 * 0.7071 = 0.28284;
    # omega = kappa * v. Generous acceleration limits so the target is reached in one step.
    params = FollowerParams(a_max=100.0, alpha_max=100.0, lookahead_cells=1)
    v, w = follow(np.array([[0.0, 0.0], [1.0, 1.0]]), (0.0, 0.0, 0.0), (0.0, 0.0), DT, params)
    assert v == pytest.approx(0.4 / math.sqrt(2.0))
    assert w == pytest.approx(0.4 / math.sqrt(2.0))


def test_acceleration_limit_from_standstill():
    v, w = follow(_line(0, 0, 3, 0), (0.0, 0.0, 0.0), (0.0, 0.0), DT, P)
    assert v == pytest.approx(P.a_max * DT)  # 0.05 m/s after 0.1 s at 0.5 m/s^2
    assert w == pytest.approx(0.0, abs=1e-12)


def test_large_heading_error_turns_in_place():
    # The path runs along +y, the robot faces -y turned 0.3 rad toward +x: the error is
    # pi - 0.3 (the shorter way round is counter-clockwise); rotate, no forward speed.
    v, w = follow(_line(0, 0, 0, 2), (0.0, 0.0, -math.pi / 2 + 0.3), (0.0, 0.0), DT, P)
    assert v == 0.0
    assert w == pytest.approx(P.alpha_max * DT)  # limited by angular acceleration, turning left


def test_at_goal_the_command_goes_to_zero():
    path = _line(0, 0, 1, 0)
    assert follow(path, (1.0, 0.0, 0.0), (0.0, 0.0), DT, P) == (0.0, 0.0)
    # Moving when it arrives: decelerate at the limits, 0.3 - 0.5 * 0.1 and 1.0 - 3.0 * 0.1.
    v, w = follow(path, (1.0, 0.0, 0.0), (0.3, 1.0), DT, P)
    assert v == pytest.approx(0.25)
    assert w == pytest.approx(0.7)
    # Repeated cycles reach standstill.
    cmd = (0.3, 1.0)
    for _ in range(20):
        cmd = follow(path, (1.0, 0.0, 0.0), cmd, DT, P)
    assert cmd == (0.0, 0.0)


def test_empty_path_means_stop():
    v, w = follow(np.zeros((0, 2)), (0.0, 0.0, 0.0), (0.4, -0.5), DT, P)
    assert v == pytest.approx(0.35)
    assert w == pytest.approx(-0.2)


def test_speed_near_the_end_allows_stopping():
    # 0.01 m from the end with a_max = 2: v <= sqrt(2 * 2 * 0.01) = 0.2, half of v_max
    # (and exactly what one cycle of deceleration from 0.4 allows: 0.4 - 2 * 0.1).
    v, _ = follow(np.array([[0.0, 0.0], [0.06, 0.0]]), (0.05, 0.0, 0.0), (0.4, 0.0), DT,
                  FollowerParams(goal_tolerance=0.0, a_max=2.0))
    assert v == pytest.approx(0.2)


@pytest.mark.parametrize(
    "kwargs",
    [dict(v_max=0.0), dict(omega_max=-1.0), dict(a_max=float("nan")), dict(alpha_max=float("inf")),
     dict(lookahead_cells=0), dict(goal_tolerance=-0.1), dict(turn_in_place_angle=0.0),
     dict(turn_in_place_angle=4.0)],
)
def test_bad_params_raise(kwargs):
    with pytest.raises(FollowerError):
        FollowerParams(**kwargs)


@pytest.mark.parametrize(
    "path,pose,prev,dt",
    [(np.zeros((3, 3)), (0, 0, 0), (0, 0), 0.1), (np.array([[0.0, np.nan]]), (0, 0, 0), (0, 0), 0.1),
     (np.zeros((2, 2)), (0, 0), (0, 0), 0.1), (np.zeros((2, 2)), (0, 0, 0), (0, 0), 0.0),
     (np.zeros((2, 2)), (0, 0, float("inf")), (0, 0), 0.1)],
)
def test_bad_inputs_raise(path, pose, prev, dt):
    with pytest.raises(FollowerError):
        follow(path, pose, prev, dt, P)


def test_grid_step():
    assert grid_step(np.array([[4, 4], [5, 5], [5, 6]])) == (5, 5)
    assert grid_step(np.array([[4, 4]])) == (4, 4)
    with pytest.raises(FollowerError):
        grid_step(np.zeros((0, 2), dtype=np.int64))
    with pytest.raises(FollowerError):
        grid_step(np.array([[0.5, 1.0], [1.0, 1.0]]))
