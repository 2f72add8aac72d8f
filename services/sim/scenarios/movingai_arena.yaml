# A Moving AI benchmark map as the world: empty-16-16.map (copied unchanged from the Moving AI
# MAPF benchmark set, https://movingai.com/benchmarks/mapf/index.html; see docs/scenarios.md)
# at 0.5 m per cell, framed by walls, with one box in the middle.
name: movingai_arena
description: >
  The 16 x 16 cell empty Moving AI map at 0.5 m cells (an 8 m square arena; the map border is
  a wall) with a 1 m box on the diagonal from start to goal.
map: {movingai: empty-16-16.map, cell_size: 0.5}
start: {x: 1.5, y: 1.5, yaw: 0.785}
goal: {x: 6.0, y: 6.0, tolerance: 0.3}
obstacles:
  - {type: box, center: [3.75, 3.75], size: [1.0, 1.0]}
robot: {v_max: 0.4}
lidar: {beams: 720, fov_deg: 360, range_max: 3.0, rate_hz: 10}
time_limit_s: 90
stack:
  perception: {resolution: 0.1, safety_distance: 0.2}
  follower: {v_max: 0.4}
