# The simulated stack of `antnav sim` (default scenario, real time) as a plain launch profile:
#   antnav launch sim        (then, from another terminal: antnav status --robot sim)
# Everything on loopback; the simulator publishes its scenario's goal (publish_goal: false, to give
# goals with `antnav goal X Y` instead).
# Swap the planner by editing services.planner.params.planner (improved_aco, aco, astar, apf, bfo).
robot: sim
zenoh:
  router: tcp/127.0.0.1:7447
  listen: tcp/127.0.0.1:0
  multicast: false
restart:
  enabled: true
  backoff_s: 0.5
  max_backoff_s: 4.0
  max_restarts: 5
services:
  sim:
    host: robot
    params:
      scenario: default
      lockstep: false
      seed: 0
      wait_for:
      - lidar
      - motor
      - odometry
      - perception
      - mapper
      - subgoal
      - planner
      - recorder
    args: []
  lidar:
    host: robot
    params:
      backend: sim
    args: []
  motor:
    host: robot
    params:
      backend: sim
      wheel_radius: 0.0625
      wheel_base: 0.35
      max_forward: 0.4
      max_omega: 2.0
    args: []
  odometry:
    host: robot
    params:
      wheel_radius: 0.0625
      wheel_base: 0.35
      ticks_per_rev: 1024.0
      initial_pose:
      - 0.0
      - 0.0
      - 0.0
    args: []
  perception:
    host: laptop
    params:
      robot_radius: 0.203
      resolution: 0.1
      safety_distance: 0.2
      pairing: latest
    args: []
  mapper:
    host: laptop
    params:
      resolution: 0.1
      robot_radius: 0.203
      safety_distance: 0.2
      publish_period_s: 0.5
    args: []
  subgoal:
    host: laptop
    params: {}
    args: []
  planner:
    host: laptop
    params:
      planner: improved_aco
      planner_params: {}
      follower:
        v_max: 0.4
        omega_max: 1.5
    args:
    - --seed
    - '0'
  recorder:
    host: laptop
    params:
      path: antnav-default.mcap
    restart: false
