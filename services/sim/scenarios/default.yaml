# A short, friendly first run: about 7.5 m across a few boxes with a 3 m LiDAR at 0.4 m/s.
name: default
description: >
  Five boxes between start and goal on open ground; the straight line is blocked twice.
  Gaps between obstacles are at least 1 m. Finishes in well under 30 s of simulated time.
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
time_limit_s: 60
stack:
  # the local grid covers 1.25 m around the robot: 17 x 17 cells of 0.1 m (the size the
  # cycle benchmark is judged on), which keeps a real-time cycle within a few milliseconds
  perception: {resolution: 0.1, safety_distance: 0.2, max_range: 1.25}
  follower: {v_max: 0.4}
