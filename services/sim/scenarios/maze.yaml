# A small maze: maze-32-32-2.map (copied unchanged from the Moving AI MAPF benchmark set,
# https://movingai.com/benchmarks/mapf/index.html; see docs/scenarios.md) at 0.6 m per cell.
name: maze
description: >
  maze-32-32-2.map at 0.6 m cells: corridors 1.2 m wide between 0.6 m walls. Start and goal lie
  4.65 m apart in the top-left part of the maze (file cells about (1.75, 4.5) and (9.5, 4.5)),
  on one corridor's line; the corridor ends in a wall between them, and the way from one to the
  other winds about 10 m through the maze. A method that keeps no memory turns in the first
  dead end; the robot with the map's distance backs out of each dead end it has seen.
map: {movingai: maze-32-32-2.map, cell_size: 0.6}
start: {x: 1.05, y: 15.9, yaw: 0.0}
goal: {x: 5.7, y: 15.9, tolerance: 0.3}
robot: {v_max: 0.4}
lidar: {beams: 720, fov_deg: 360, range_max: 3.0, rate_hz: 10}
time_limit_s: 90
stack:
  perception: {resolution: 0.1, safety_distance: 0.2}
  follower: {v_max: 0.4}
