# Rooms and doors: room-32-32-4.map (copied unchanged from the Moving AI MAPF benchmark set,
# https://movingai.com/benchmarks/mapf/index.html; see docs/scenarios.md) at 1.2 m per cell.
name: rooms
description: >
  room-32-32-4.map at 1.2 m cells: rooms 3.6 m square behind 1.2 m walls, joined by 1.2 m doors.
  The goal is two rooms to the west of the start (file cells about (17.25, 30.25) and
  (10, 28.75)); the straight line runs into a wall and the way, about 13 m, leaves through the
  door to the north and comes back down. A method that keeps no memory stays in the corner
  nearest the goal.
map: {movingai: room-32-32-4.map, cell_size: 1.2}
start: {x: 20.7, y: 2.1, yaw: 2.938}
goal: {x: 12.0, y: 3.9, tolerance: 0.3}
robot: {v_max: 0.4}
lidar: {beams: 720, fov_deg: 360, range_max: 3.0, rate_hz: 10}
time_limit_s: 90
stack:
  perception: {resolution: 0.1, safety_distance: 0.2}
  follower: {v_max: 0.4}
