# An L-shaped obstacle between start and goal.
name: l_shape
description: >
  An L of 0.15 m thick walls: a 2.4 m wall across the straight line from start to goal and a
  1.2 m arm running back towards the robot from its upper end, forming a corner pocket on the
  robot's side. The open way round is below the long wall.
start: {x: 0.0, y: 0.0, yaw: 0.0}
goal: {x: 6.0, y: 0.0, tolerance: 0.3}
obstacles:
  - {type: wall, from: [3.0, -1.2], to: [3.0, 1.275], thickness: 0.15}
  - {type: wall, from: [3.0, 1.2], to: [1.8, 1.2], thickness: 0.15}
robot: {v_max: 0.4}
lidar: {beams: 720, fov_deg: 360, range_max: 3.0, rate_hz: 10}
time_limit_s: 90
stack:
  perception: {resolution: 0.1, safety_distance: 0.2}
  follower: {v_max: 0.4}
