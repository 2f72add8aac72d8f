# The default course with time to spare: the kill test stops the robot eight times on the way.
name: faults_kills
description: >
  The default scenario's five boxes and goal, with a time limit long enough for eight service
  restarts on a busy machine.
start: {x: 0.0, y: 0.0, yaw: 0.0}
goal: {x: 7.5, y: 0.0, tolerance: 0.3}
obstacles:
  - {type: box, center: [2.0, 0.2], size: [0.6, 0.6]}
  - {type: box, center: [3.8, -0.9], size: [0.6, 0.6]}
  - {type: box, center: [4.2, 1.0], size: [0.8, 0.4]}
  - {type: box, center: [5.8, -0.1], size: [0.5, 0.5], yaw: 0.3}
  - {type: box, center: [1.0, -1.3], size: [0.6, 0.3]}
robot: {v_max: 0.4}
lidar: {beams: 720, fov_deg: 360, range_max: 3.0, rate_hz: 10}
time_limit_s: 400
stack:
  perception: {resolution: 0.1, safety_distance: 0.2, max_range: 1.25}
  follower: {v_max: 0.4}
