# An open course for the kill test: the robot is stopped nine times on the way, and each stop
# must leave it where it can drive on (two boxes beside the route, none across it).
name: faults_kills
description: >
  8 m across open ground with a box on either side of the route, a 3 m LiDAR at 0.4 m/s, and a
  time limit long enough for nine service restarts on a busy machine.
start: {x: 0.0, y: 0.0, yaw: 0.0}
goal: {x: 8.0, y: 0.0, tolerance: 0.3}
obstacles:
  - {type: box, center: [3.0, 1.4], size: [0.6, 0.6]}
  - {type: box, center: [5.5, -1.4], size: [0.6, 0.6]}
robot: {v_max: 0.4}
lidar: {beams: 720, fov_deg: 360, range_max: 3.0, rate_hz: 10}
time_limit_s: 600
stack:
  perception: {resolution: 0.1, safety_distance: 0.2, max_range: 1.25}
  follower: {v_max: 0.4}
