# A U-shaped room open towards the robot, the goal behind its closed side: the classic trap of a
# method that keeps nothing between steps.
name: u_trap
description: >
  A U 3 m wide and 3 m deep (walls 0.1 m thick) on the straight line from start to goal, its
  opening facing the robot and its closed side facing the goal 2.5 m beyond. From the start the
  LiDAR (3 m) does not reach the back wall, so the way through the U looks open: the robot
  drives in, sees the back wall, and must turn back out and go round. A method that keeps no
  memory circles at the back wall.
start: {x: 0.0, y: 0.0, yaw: 0.0}
goal: {x: 6.5, y: 0.0, tolerance: 0.3}
obstacles:
  - {type: wall, from: [4.0, -1.55], to: [4.0, 1.55], thickness: 0.1}
  - {type: wall, from: [1.0, 1.5], to: [4.0, 1.5], thickness: 0.1}
  - {type: wall, from: [1.0, -1.5], to: [4.0, -1.5], thickness: 0.1}
robot: {v_max: 0.4}
lidar: {beams: 720, fov_deg: 360, range_max: 3.0, rate_hz: 10}
time_limit_s: 90
stack:
  perception: {resolution: 0.1, safety_distance: 0.2}
  follower: {v_max: 0.4}
