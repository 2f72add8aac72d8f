# A U-shaped obstacle between start and goal, its opening facing away from the robot.
name: u_shape
description: >
  A U 1.2 m wide and 1.0 m deep (walls 0.1 m thick) on the straight line from start to goal,
  closed side towards the robot, opening towards the goal. The robot must go round it; the
  goal lies 2.5 m beyond the opening.
start: {x: 0.0, y: 0.0, yaw: 0.0}
goal: {x: 6.0, y: 0.0, tolerance: 0.3}
obstacles:
  - {type: wall, from: [2.5, -0.65], to: [2.5, 0.65], thickness: 0.1}
  - {type: wall, from: [2.5, 0.6], to: [3.5, 0.6], thickness: 0.1}
  - {type: wall, from: [2.5, -0.6], to: [3.5, -0.6], thickness: 0.1}
robot: {v_max: 0.4}
lidar: {beams: 720, fov_deg: 360, range_max: 3.0, rate_hz: 10}
time_limit_s: 90
stack:
  perception: {resolution: 0.1, safety_distance: 0.2}
  follower: {v_max: 0.4}
