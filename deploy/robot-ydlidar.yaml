# The paper's kind of robot: an EAI base with a YDLIDAR (X4 at 128000 baud), everything on the robot.
#   antnav launch robot-ydlidar --host robot          (on the robot)
# A laptop with the certificate named "laptop" may give goals and watch, over TLS:
#   antnav goal 2 0 --wait --connect tls/eai.local:7448 --profile robot-ydlidar
robot: eai
zenoh:
  router: tcp/127.0.0.1:7447
  network: tls/0.0.0.0:7448
  tls: {dir: /etc/antnav/tls, robot: eai, laptop: laptop}
access:
  operators: [laptop]
services:
  lidar:
    host: robot
    # a model that reports intensity (three-byte samples): add intensity: true
    params: {backend: ydlidar, port: /dev/ttyUSB0, baudrate: 128000, beams: 720, range_max: 10.0}
  motor:
    host: robot
    params: {backend: serial, port: /dev/ttyACM0, wheel_radius: 0.0625, wheel_base: 0.35, max_forward: 0.2}
  odometry:
    host: robot
    params: {wheel_radius: 0.0625, wheel_base: 0.35, ticks_per_rev: 1920}
  perception:
    host: robot
    params: {resolution: 0.1, robot_radius: 0.203, safety_distance: 0.2, max_range: 1.2}
  mapper:
    host: robot
    params: {resolution: 0.1, robot_radius: 0.203, safety_distance: 0.2, max_range: 1.2, publish_period_s: 0.5}
  subgoal: {host: robot}
  planner:
    host: robot
    params: {planner: improved_aco, follower: {v_max: 0.2}}
  recorder:
    host: robot
    restart: false
    params: {path: recordings/eai.mcap}
