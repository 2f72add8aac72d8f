# The paper's simulation: a 40 m square map of 1.5 m cells (27 x 27), LiDAR radius four cells,
# the eight neighbours of an occupied cell excluded.
name: paper_sim
description: >
  paper40.map at 1.5 m per cell. Start in the bottom-left corner (file cell x=1, y=25), goal in
  the top-right corner (file cell x=25, y=1); the straight line between them crosses several
  blocks. The LiDAR reaches 4 cells * 1.5 m * sqrt(2) = 8.5 m so that its circle covers the
  9 x 9 cell local square; perception works on 1.5 m cells with a one-cell (Chebyshev, eight
  neighbour) expansion.
map: {movingai: paper40.map, cell_size: 1.5}
start: {x: 1.5, y: 1.5, yaw: 0.785}
goal: {x: 37.5, y: 37.5, tolerance: 0.75}
robot: {v_max: 0.8}
lidar: {beams: 720, fov_deg: 360, range_max: 8.5, rate_hz: 10}
time_limit_s: 300
stack:
  perception:
    resolution: 1.5
    grid_cells: 9
    robot_radius: 0.203
    safety_distance: 0.2
    expansion_metric: chebyshev
  follower: {v_max: 0.8}
