# The paper's real experiment 1: a 2.1 m corridor with 0.6 m cubes, robot radius 0.203 m,
# safety distance 0.2 m, LiDAR range 1.2 m, 0.2 m/s, scans at 5 Hz.
name: corridor
description: >
  A 2.1 m wide, 12 m long corridor (walls 0.1 m thick, closed behind the start) with three
  0.6 m cubes staggered against the left and right walls; each leaves a free passage of 1.5 m
  beside it.
start: {x: 0.0, y: 0.0, yaw: 0.0}
goal: {x: 10.0, y: 0.0, tolerance: 0.3}
obstacles:
  # Inner faces at y = +-1.05 (2.1 m apart).
  - {type: wall, from: [-1.0, 1.1], to: [11.0, 1.1], thickness: 0.1}
  - {type: wall, from: [-1.0, -1.1], to: [11.0, -1.1], thickness: 0.1}
  - {type: wall, from: [-1.0, -1.15], to: [-1.0, 1.15], thickness: 0.1}
  # Cubes against alternate walls (y from 0.45 to 1.05, or mirrored), leaving 1.5 m to the
  # opposite wall: the robot's 0.403 m radius plus safety, rounded up to 0.5 m on a 0.1 m
  # grid, needs about 1.2 m.
  - {type: box, center: [2.0, 0.75], size: [0.6, 0.6]}
  - {type: box, center: [4.5, -0.75], size: [0.6, 0.6]}
  - {type: box, center: [7.0, 0.75], size: [0.6, 0.6]}
robot: {radius: 0.203, v_max: 0.2}
lidar: {beams: 720, fov_deg: 360, range_max: 1.2, rate_hz: 5}
time_limit_s: 150
stack:
  perception: {resolution: 0.1, robot_radius: 0.203, safety_distance: 0.2}
  follower: {v_max: 0.2}
