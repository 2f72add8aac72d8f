# A real robot: an RPLIDAR and a ROSArduinoBridge motor controller on the robot's computer, the
# planning stages and the recorder on the laptop, over TLS with mutual authentication.
#   certificates, once:   antnav certs init tls --robot bot1 --laptop laptop --address bot1.local
#                         (then copy the files to /etc/antnav/tls on each host, as it prints)
#   on the robot:         antnav launch robot --host robot
#   on the laptop:        antnav launch robot --host laptop
#                         (another address: --set zenoh.robot_endpoint=tls/192.168.1.20:7448)
#   then, on the laptop:  antnav goal 2 0 --wait        and   antnav status
# Only the robot's router faces the network (zenoh.network); it lets the laptop send goal and
# cmd_vel, and no one else (access). A trusted LAN without certificates: --insecure on both hosts.
robot: bot1
zenoh:
  router: tcp/127.0.0.1:7447
  network: tls/0.0.0.0:7448
  robot_endpoint: tls/bot1.local:7448
  tls: {dir: /etc/antnav/tls, robot: bot1, laptop: laptop}
access:
  operators: [laptop]
  planners: [laptop]
  viewers: []
restart: {enabled: true, backoff_s: 0.5, max_backoff_s: 8.0, max_restarts: 50, stable_s: 10.0}
services:
  lidar:
    host: robot
    # Express scans: scan_mode: express, and express_mode: the id of the mode wanted (per model, in
    # Slamtec's documents); express or dense capsules are read, whichever the device answers.
    params: {backend: rplidar, port: /dev/ttyUSB0, baudrate: 115200, scan_mode: standard, motor: dtr,
             beams: 720, range_max: 12.0}
  motor:
    host: robot
    params: {backend: serial, port: /dev/ttyACM0, baudrate: 57600, ticks_per_rev: 1920, pid_rate_hz: 30,
             wheel_radius: 0.0625, wheel_base: 0.35, max_forward: 0.2, max_omega: 1.0, deadline_s: 0.3}
  odometry:
    host: robot
    params: {wheel_radius: 0.0625, wheel_base: 0.35, ticks_per_rev: 1920, counter_bits: 32}
  perception:
    host: laptop
    params: {resolution: 0.1, robot_radius: 0.203, safety_distance: 0.2, max_range: 1.2, n_sectors: 36}
  mapper:
    host: laptop
    params: {resolution: 0.1, robot_radius: 0.203, safety_distance: 0.2, max_range: 1.2, publish_period_s: 0.5}
  subgoal:
    host: laptop
    params: {alpha: 4.0, beta: 1.8, omega: 1.0}
  planner:
    host: laptop
    params:
      planner: improved_aco
      planner_params: {ants: 20, iterations: 30, delta: 0.7, zeta: 0.3}
      follower: {v_max: 0.2, omega_max: 1.0}
  recorder:
    host: laptop
    restart: false
    params: {path: recordings/bot1.mcap, split_duration: 600}
