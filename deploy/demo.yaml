# A first profile: two demo services that exchange every message type.
#   antnav launch deploy/demo.yaml          (Ctrl-C stops everything)
#   antnav status --robot demo              (from another terminal)
robot: demo
zenoh:
  router: tcp/127.0.0.1:7447
  listen: tcp/127.0.0.1:0
  multicast: false
restart: {enabled: true, backoff_s: 0.5, max_backoff_s: 8.0, max_restarts: 20}
services:
  talker:
    host: robot
    params: {period_s: 0.1}
  listener:
    host: laptop
