"""Differential-drive odometry against hand-computed poses."""
import math

import pytest

from antnav.services.odometry.diffdrive import DiffDriveOdometry, DiffDriveParams, StampError

# 1000 ticks per revolution and r = 1/(2 pi) m make one tick exactly 1 mm of rim travel.
P = DiffDriveParams(wheel_radius=1.0 / (2.0 * math.pi), wheel_base=0.5, ticks_per_rev=1000.0)
S = 1_000_000_000


def test_first_sample_initialises_without_motion():
    odo = DiffDriveOdometry(P)
    assert odo.update(123456, -987, 5 * S) == (0.0, 0.0, 0.0, 0.0, 0.0)


def test_straight():
    odo = DiffDriveOdometry(P)
    odo.update(0, 0, 0)
    x, y, yaw, v, omega = odo.update(2000, 2000, 4 * S)  # 2 m in 4 s
    assert (x, y, yaw) == pytest.approx((2.0, 0.0, 0.0))
    assert (v, omega) == pytest.approx((0.5, 0.0))


def test_spin_in_place():
    odo = DiffDriveOdometry(P)
    odo.update(0, 0, 0)
    # Quarter turn: each wheel travels (pi/2) * b/2 = pi/8 m = 392.699 mm; use exact ticks.
    t = 1000.0 * math.pi / 8
    x, y, yaw, v, omega = odo.update(-round(t), round(t), S)
    expected_yaw = 2 * round(t) / 1000.0 / 0.5
    assert (x, y) == pytest.approx((0.0, 0.0), abs=1e-12)
    assert yaw == pytest.approx(expected_yaw)
    assert v == pytest.approx(0.0) and omega == pytest.approx(expected_yaw)


def test_arc_is_exact_for_a_quarter_circle():
    # Radius 1 m about a centre on +y: left wheel at R - b/2, right at R + b/2.
    odo = DiffDriveOdometry(DiffDriveParams(wheel_radius=1.0 / (2.0 * math.pi), wheel_base=0.5,
                                            ticks_per_rev=1e6))
    odo.update(0, 0, 0)
    quarter = math.pi / 2
    left, right = round(0.75 * quarter * 1e6), round(1.25 * quarter * 1e6)
    # One big step and many small steps land on the same point (1, 1, pi/2).
    x, y, yaw, _, _ = odo.update(left, right, S)
    assert (x, y, yaw) == pytest.approx((1.0, 1.0, quarter), abs=1e-6)
    fine = DiffDriveOdometry(odo.params)
    fine.update(0, 0, 0)
    for k in range(1, 101):
        out = fine.update(round(left * k / 100), round(right * k / 100), k * S // 100)
    assert out[:3] == pytest.approx((1.0, 1.0, quarter), abs=1e-6)


def test_counter_wraps_at_32_bits():
    odo = DiffDriveOdometry(P)
    near = 2**31 - 100
    odo.update(near, near, 0)
    # +300 ticks: 2^31 + 200 wraps the signed counter to -2^31 + 200.
    wrapped = -(2**31) + 200
    x, y, yaw, v, _ = odo.update(wrapped, wrapped, S)
    assert x == pytest.approx(0.3) and yaw == pytest.approx(0.0) and v == pytest.approx(0.3)


def test_reset_to_zero_is_not_a_jump():
    odo = DiffDriveOdometry(P)
    odo.update(0, 0, 0)
    odo.update(5_000_000, 5_000_000, 10_000 * S)  # 5 km over a long run
    x0 = odo.x
    # The controller reset: the counters read 20 ticks each, 0.1 s later.
    x, y, yaw, v, _ = odo.update(20, 20, 10_000 * S + S // 10)
    assert odo.resets == 2  # one per wheel
    assert x == pytest.approx(x0 + 0.02) and v == pytest.approx(0.2)
    x, *_ = odo.update(120, 120, 10_000 * S + 2 * S // 10)
    assert x == pytest.approx(x0 + 0.12)


def test_glitch_far_from_zero_is_ignored():
    odo = DiffDriveOdometry(P)
    odo.update(1000, 1000, 0)
    x, *_ = odo.update(90_000_000, 1000, S // 10)
    assert x == 0.0 and odo.glitches == 1
    x, *_ = odo.update(90_000_100, 1100, 2 * S // 10)
    assert x == pytest.approx(0.1)


def test_stamp_going_back_is_refused():
    odo = DiffDriveOdometry(P)
    odo.update(0, 0, S)
    with pytest.raises(StampError):
        odo.update(10, 10, S - 1)


def test_parameters_validated():
    with pytest.raises(ValueError):
        DiffDriveParams(wheel_base=0.0)
    with pytest.raises(ValueError):
        DiffDriveParams(counter_bits=4)
