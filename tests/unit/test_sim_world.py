"""World kinematics, encoders, collisions, moving obstacles, LiDAR readings and determinism."""
from __future__ import annotations

import math

import numpy as np
import pytest

from antnav.services.sim.scenario import MovingObstacle, scenario_from_dict
from antnav.services.sim.world import World, integrate_arc, wrap_angle

R = 0.0625  # default wheel radius
B = 0.35  # default wheel base


def make(obstacles=(), moving=(), robot=None, lidar=None, start=(0.0, 0.0, 0.0), goal=(20.0, 0.0)):
    data = {
        "name": "t",
        "start": {"x": start[0], "y": start[1], "yaw": start[2]},
        "goal": {"x": goal[0], "y": goal[1]},
        "obstacles": list(obstacles),
        "moving_obstacles": list(moving),
        # Large accelerations and speed limits unless a test is about them.
        "robot": {"a_max": 1000.0, "v_max": 5.0, "omega_max": 50.0, **(robot or {})},
        "lidar": {"range_max": 10.0, **(lidar or {})},
    }
    return scenario_from_dict(data)


def test_straight_line_x_equals_v_t():
    w = World(make(), seed=0)
    v = 0.5
    for _ in range(40):
        w.step(0.05, v / R, v / R)
    x, y, yaw = w.pose
    assert x == pytest.approx(v * 2.0, abs=1e-9) and y == pytest.approx(0.0, abs=1e-12) and yaw == 0.0
    assert w.time_s == pytest.approx(2.0)
    assert w.velocity == pytest.approx((v, 0.0))


def test_spin_in_place():
    w = World(make(), seed=0)
    wheel = 2.0
    omega = 2 * R * wheel / B  # (v_r - v_l) / b
    for _ in range(10):
        w.step(0.1, -wheel, wheel)
    x, y, yaw = w.pose
    assert (x, y) == pytest.approx((0.0, 0.0), abs=1e-12)
    assert yaw == pytest.approx(wrap_angle(omega * 1.0), abs=1e-9)


def test_arc_of_known_radius():
    wl, wr = 4.0, 6.0
    v = R * (wl + wr) / 2
    omega = R * (wr - wl) / B
    radius = v / omega  # = (b/2) (wr + wl) / (wr - wl) = 0.875 m
    assert radius == pytest.approx(0.875)
    w = World(make(start=(1.0, 2.0, 0.0)), seed=0)
    for k in range(1, 31):
        w.step(0.1, wl, wr)
        x, y, yaw = w.pose
        # The centre of the circle is radius to the left of the start heading.
        assert math.hypot(x - 1.0, y - (2.0 + radius)) == pytest.approx(radius, abs=1e-9)
        assert yaw == pytest.approx(wrap_angle(omega * 0.1 * k), abs=1e-9)


def test_integrate_arc_limits_to_straight():
    a = integrate_arc(0.0, 0.0, 0.3, 1.0, 1e-12, 2.0)
    assert a == pytest.approx((2 * math.cos(0.3), 2 * math.sin(0.3), 0.3))


def test_speed_and_acceleration_limits():
    w = World(make(robot={"v_max": 0.4, "a_max": 0.5, "omega_max": 1.0}), seed=0)
    w.step(0.1, 100.0, 100.0)
    assert w.velocity[0] == pytest.approx(0.05)  # a_max * dt
    for _ in range(20):
        w.step(0.1, 100.0, 100.0)
    assert w.velocity[0] == pytest.approx(0.4)
    w2 = World(make(robot={"omega_max": 1.0}), seed=0)
    w2.step(0.1, -100.0, 100.0)
    assert w2.velocity[1] == pytest.approx(1.0)
    assert w2.velocity[0] == pytest.approx(0.0, abs=1e-12)


def test_ticks_count_wheel_revolutions():
    w = World(make(robot={"ticks_per_rev": 1000}), seed=0)
    # 1 m straight = 1 / (2 pi r) revolutions.
    for _ in range(20):
        w.step(0.1, 0.5 / R, 0.5 / R)
    left, right = w.ticks()
    expected = 1.0 / (2 * math.pi * R) * 1000
    assert abs(left - expected) <= 0.5 and abs(right - expected) <= 0.5
    assert isinstance(left, np.int64)
    # Backwards counts down.
    w2 = World(make(), seed=0)
    w2.step(0.1, -3.0, -3.0)
    assert w2.ticks()[0] < 0


def test_slip_shortens_the_ground_distance_not_the_ticks():
    slip = 0.2
    w = World(make(robot={"slip": slip}), seed=3)
    w0 = World(make(), seed=3)
    for _ in range(400):
        w.step(0.05, 0.5 / R, 0.5 / R)
        w0.step(0.05, 0.5 / R, 0.5 / R)
    # Mean ground fraction is 1 - slip; 800 wheel draws average it to within ~1 %.
    assert w.distance_travelled == pytest.approx((1 - slip) * w0.distance_travelled, rel=0.02)
    assert w.ticks() == w0.ticks()
    assert w.pose[1] != 0.0  # unequal per-wheel slip bends the path


def test_encoder_noise_changes_ticks_only():
    w = World(make(robot={"encoder_noise": 2.0}), seed=1)
    w0 = World(make(), seed=1)
    for _ in range(100):
        w.step(0.05, 4.0, 4.0)
        w0.step(0.05, 4.0, 4.0)
    assert w.pose == w0.pose
    diff = np.array(w.ticks()) - np.array(w0.ticks())
    assert np.any(diff != 0) and np.all(np.abs(diff) < 2.0 * 10 * 5)  # random walk: std 20 ticks


def test_collision_stops_at_contact_and_counts_once():
    wall = {"type": "box", "center": [3.0, 0.0], "size": [0.2, 4.0]}
    w = World(make(obstacles=[wall]), seed=0)
    hit_steps = [w.step(0.1, 1.0 / R, 1.0 / R) for _ in range(50)]
    x, _, _ = w.pose
    radius = w.robot.radius
    assert any(hit_steps)
    assert x <= 2.9 - radius + 1e-9 and x == pytest.approx(2.9 - radius, abs=1e-5)
    assert w.clearance(*w.pose[:2]) >= 0.0
    assert w.collisions == 1  # pushing on against the wall is the same contact
    ev = w.events[0]
    assert ev["type"] == "collision" and ev["with"] == "static"
    assert ev["x"] == pytest.approx(2.9 - radius, abs=1e-5) and 2.0 < ev["time_s"] < 3.0
    assert w.velocity == (0.0, 0.0)
    # Turning in place against the wall, then pushing again, is still the same contact.
    for _ in range(3):
        w.step(0.1, -2.0, 2.0)
    w.step(0.1, 1.0 / R, 1.0 / R)
    assert w.collisions == 1
    # Back off, then drive in again: a second collision.
    for _ in range(5):
        w.step(0.1, -1.0 / R, -1.0 / R)
    assert w.pose[0] < 2.9 - radius - 0.1
    for _ in range(10):
        w.step(0.1, 1.0 / R, 1.0 / R)
    assert w.collisions == 2


def test_fast_robot_does_not_tunnel_through_a_thin_wall():
    wall = {"type": "wall", "from": [1.0, -2.0], "to": [1.0, 2.0], "thickness": 0.01}
    w = World(make(obstacles=[wall]), seed=0)
    w.step(1.0, 3.0 / R, 3.0 / R)  # 3 m in one step
    assert w.pose[0] < 1.0 - w.robot.radius + 1e-9 and w.collisions == 1


def test_moving_obstacle_positions():
    pp = MovingObstacle(shape="circle", radius=0.2, waypoints=((0.0, 0.0), (2.0, 0.0), (2.0, 1.0)),
                        speed=0.5, loop=False)
    assert pp.position(0.0) == (0.0, 0.0)
    assert pp.position(2.0) == pytest.approx((1.0, 0.0))
    assert pp.position(5.0) == pytest.approx((2.0, 0.5))
    assert pp.position(6.0) == pytest.approx((2.0, 1.0))  # end of the polyline (length 3)
    assert pp.position(7.0) == pytest.approx((2.0, 0.5))  # on the way back
    assert pp.position(12.0) == pytest.approx((0.0, 0.0))
    lp = MovingObstacle(shape="circle", radius=0.2, waypoints=((0.0, 0.0), (2.0, 0.0), (2.0, 1.0)),
                        speed=0.5, loop=True)
    # Closed loop of length 3 + sqrt 5; at s = 3 + sqrt(5)/2 it is half way back to the start.
    t = (3.0 + math.sqrt(5.0) / 2) / 0.5
    assert lp.position(t) == pytest.approx((1.0, 0.5))
    vel = MovingObstacle(shape="box", size=(0.4, 0.4), center=(1.0, 2.0), velocity=(0.3, -0.1))
    assert vel.position(10.0) == pytest.approx((4.0, 1.0))


def test_moving_obstacle_seen_and_hits_a_standing_robot():
    mover = {"shape": "circle", "radius": 0.3, "waypoints": [[3.0, 0.0], [0.0, 0.0]], "speed": 1.0,
             "loop": False}
    w = World(make(moving=[mover]), seed=0)
    r = w.scan()
    i0 = int(np.argmin(np.abs(w.beam_angles)))
    assert r[i0] == pytest.approx(2.7, abs=1e-5)
    hits = [w.step(0.1, 0.0, 0.0) for _ in range(30)]
    assert any(hits) and w.collisions == 1 and w.events[0]["with"] == "moving[0]"
    # The robot is not moved into the obstacle; it only may move away from it.
    w.step(0.1, -4.0, -4.0)
    assert w.pose[0] <= 0.0


def test_scan_conventions_noise_dropout_range_min():
    box = {"type": "box", "center": [2.0, 0.0], "size": [0.2, 20.0]}
    sc = make(obstacles=[box], lidar={"beams": 360, "range_max": 5.0})
    w = World(sc, seed=0)
    r = w.scan()
    a = w.beam_angles
    assert r.dtype == np.float32 and r.shape == (360,)
    assert a[0] == pytest.approx(-math.pi) and a[1] - a[0] == pytest.approx(2 * math.pi / 360)
    front = np.abs(a) < 1.0
    assert np.allclose(r[front], 1.9 / np.cos(a[front]), atol=1e-5)
    assert np.all(np.isinf(r[np.abs(a) > math.pi / 2]))  # nothing behind within 5 m
    # CCW: with the robot turned +90 degrees the wall is on its right (negative angles).
    w2 = World(make(obstacles=[box], lidar={"beams": 360, "range_max": 5.0}, start=(0, 0, math.pi / 2)), 0)
    right = int(np.argmin(np.abs(a + math.pi / 2)))
    assert w2.scan()[right] == pytest.approx(1.9, abs=1e-5)
    # Dropout and noise.
    wn = World(make(obstacles=[box], lidar={"beams": 720, "range_max": 5.0, "noise_std": 0.05,
                                            "dropout": 0.3}), seed=1)
    rn = wn.scan()
    assert 0.2 < np.mean(np.isnan(rn)) < 0.4
    a = wn.beam_angles
    ok = (np.abs(a) < 0.5) & np.isfinite(rn)
    err = rn[ok] - 1.9 / np.cos(a[ok])
    assert 0.03 < np.std(err) < 0.07
    # Returns closer than range_min are invalid (nan).
    wm = World(make(obstacles=[box], lidar={"range_min": 2.5, "range_max": 5.0}), seed=0)
    rm = wm.scan()
    assert np.isnan(rm[np.argmin(np.abs(wm.beam_angles))])


def test_partial_fov_spans_symmetric_fan():
    w = World(make(lidar={"beams": 181, "fov_deg": 180}), seed=0)
    a = w.beam_angles
    assert a[0] == pytest.approx(-math.pi / 2) and a[-1] == pytest.approx(math.pi / 2)


def test_same_seed_same_trajectory():
    boxes = [{"type": "box", "center": [2.0, 0.5], "size": [0.5, 0.5]}]
    mover = {"shape": "box", "size": [0.4, 0.4], "center": [1.0, -2.0], "velocity": [0.0, 0.3]}
    sc = make(obstacles=boxes, moving=[mover],
              robot={"slip": 0.1, "encoder_noise": 1.0}, lidar={"noise_std": 0.02, "dropout": 0.05})

    def run(seed):
        w = World(sc, seed=seed)
        out = []
        for k in range(60):
            w.step(0.1, 5.0 + math.sin(k), 5.5)
            out.append((w.pose, w.ticks(), w.scan()))
        return out, w.collisions

    a, ca = run(7)
    b, cb = run(7)
    c, _ = run(8)
    assert ca == cb
    for (pa, ta, sa), (pb, tb, sb) in zip(a, b):
        assert pa == pb and ta == tb and np.array_equal(sa, sb, equal_nan=True)
    assert any(pa != pc for (pa, _, _), (pc, _, _) in zip(a, c))


def test_goal_reached_and_step_validation():
    w = World(make(goal=(1.0, 0.0)), seed=0)
    assert w.distance_to_goal == pytest.approx(1.0) and not w.reached_goal
    for _ in range(8):
        w.step(0.1, 1.0 / R, 1.0 / R)
    assert w.reached_goal
    with pytest.raises(ValueError, match="dt"):
        w.step(0.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="finite"):
        w.step(0.1, float("nan"), 1.0)
