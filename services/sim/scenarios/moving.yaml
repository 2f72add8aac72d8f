# The paper's real experiment 2: static boxes plus two obstacles moving at 0.4 and 0.6 m/s
# across the robot's path.
name: moving
description: >
  Three static 0.6 m boxes and two moving obstacles that shuttle back and forth across the
  straight line from start to goal: a 0.25 m radius cylinder at 0.4 m/s along x = 3.5 and a
  0.4 m box at 0.6 m/s along x = 6.6 (turning back just across the line). Each is timed to
  cross the robot's route just as the robot gets there: on the route the stack drives when it
  cannot see them, both would hit the robot (cylinder at t = 11.5 s, box at t = 23.2 s), so the
  stack has to give way to reach the goal. Static gaps are at least 1 m, also from the moving
  obstacles' lanes.
start: {x: 0.0, y: 0.0, yaw: 0.0}
goal: {x: 9.5, y: 0.0, tolerance: 0.3}
obstacles:
  - {type: box, center: [1.8, 1.0], size: [0.6, 0.6]}
  - {type: box, center: [5.1, -1.0], size: [0.6, 0.6]}
  - {type: box, center: [8.1, 1.3], size: [0.6, 0.6]}
moving_obstacles:
  - shape: circle
    radius: 0.25
    waypoints: [[3.5, -4.5], [3.5, 2.5]]  # at y = 0.7 at t = 13 s, going +y
    speed: 0.4
    loop: false
  - shape: box
    size: [0.4, 0.4]
    waypoints: [[6.6, 4.38], [6.6, -0.5]]  # turns back just across the route, at t = 8.1 s and 24.4 s
    speed: 0.6
    loop: false
robot: {v_max: 0.4}
lidar: {beams: 720, fov_deg: 360, range_max: 3.0, rate_hz: 10}
time_limit_s: 120
stack:
  perception: {resolution: 0.1, safety_distance: 0.2}
  follower: {v_max: 0.3}
