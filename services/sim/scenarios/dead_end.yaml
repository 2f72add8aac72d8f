# A long corridor pointing at the goal and closed at its end; the way out is back the way the
# robot came.
name: dead_end
description: >
  The robot starts 0.8 m inside a corridor 1.4 m wide and 6 m long (walls 0.1 m thick) that
  points straight at the goal and is closed at its far end; the goal lies 2 m beyond that end.
  The LiDAR (3 m) shows the end wall only once the robot is half way in: it must drive back out
  of the corridor and round its outside. A method that keeps no memory stays at the end wall.
start: {x: 0.8, y: 0.0, yaw: 0.0}
goal: {x: 8.0, y: 0.0, tolerance: 0.3}
obstacles:
  - {type: wall, from: [0.0, 0.75], to: [6.0, 0.75], thickness: 0.1}
  - {type: wall, from: [0.0, -0.75], to: [6.0, -0.75], thickness: 0.1}
  - {type: wall, from: [6.0, -0.8], to: [6.0, 0.8], thickness: 0.1}
robot: {v_max: 0.4}
lidar: {beams: 720, fov_deg: 360, range_max: 3.0, rate_hz: 10}
time_limit_s: 90
stack:
  perception: {resolution: 0.1, safety_distance: 0.2}
  follower: {v_max: 0.4}
