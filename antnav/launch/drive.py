"""`antnav drive V W [--duration S]`: drive the robot by hand for a moment (V m/s forward, W rad/s
counter-clockwise), to try the motors or move it out of a corner, and say whether the motor got it.

It publishes `cmd_vel` at `--rate` (default 20 Hz) for `--duration` seconds (default 1), then one
zero command; the motor service clamps to its limits and stops by itself 0.3 s after the last
command anyway. While a planner drives the robot its commands mix with these: cancel the goal first
(`antnav goal --cancel`). The motor's status report counts the `cmd_vel` it received: none of
them means the robot's access control denies this host's `cmd_vel` (or the link drops them), and
is reported as such. Exit codes: 0 the motor received them, 2 no way to reach the robot, 4 the
motor is not in sight or received none, 130 Ctrl-C (a zero command is sent first).
"""
from __future__ import annotations

import argparse
import math
import sys
import time

from antnav.messages import CmdVel
from antnav.messages.keys import alive_key, topic_key
from antnav.services.runtime.config import ConfigError

from .client import add_client_args, denied_hint, identity, open_client, received, robot_in_sight
from .network import LinkError

SETTLE_S = 0.5  # for the last commands to reach the motor before its count is read


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="antnav drive", description=__doc__.split("\n\n")[0])
    parser.add_argument("v", type=float, help="forward speed, m/s")
    parser.add_argument("w", type=float, help="yaw rate, rad/s (counter-clockwise)")
    parser.add_argument("--duration", type=float, default=1.0, metavar="S")
    parser.add_argument("--rate", type=float, default=20.0, metavar="HZ")
    add_client_args(parser)
    args = parser.parse_args(argv)
    if not (math.isfinite(args.v) and math.isfinite(args.w)) or not (0 < args.duration <= 60) or not (0 < args.rate <= 100):
        parser.error("V and W must be finite, 0 < --duration <= 60 and 0 < --rate <= 100")
    try:
        transport, profile, endpoint = open_client(args, "drive")
    except (LinkError, ConfigError) as exc:
        print(f"antnav drive: {exc}", file=sys.stderr)
        return 2
    with transport:
        try:
            robot = robot_in_sight(transport, args, profile)
        except LinkError as exc:
            print(f"antnav drive: {exc}", file=sys.stderr)
            return 2
        if not transport.alive(alive_key(robot, "motor"), timeout_s=2.0):
            print(f"antnav drive: no motor service of robot {robot!r} is in sight from here: is it running "
                  f"(antnav status --robot {robot})?", file=sys.stderr)
            return 4
        key = topic_key(robot, "cmd_vel")
        before = received(transport, robot, "motor", "cmd_vel")
        sent = 0
        try:
            t_end = time.monotonic() + args.duration
            while time.monotonic() < t_end:
                transport.publish(key, CmdVel(stamp=time.time_ns(), source_stamp=0, scan_stamp=0, v=args.v,
                                              omega=args.w, reason="drive").encode())
                sent += 1
                time.sleep(1.0 / args.rate)
        except KeyboardInterrupt:
            return_code = 130
        else:
            return_code = 0
        transport.publish(key, CmdVel(stamp=time.time_ns(), source_stamp=0, scan_stamp=0, v=0.0, omega=0.0,
                                      reason="stop").encode())
        if return_code:
            return return_code
        time.sleep(SETTLE_S)
        after = received(transport, robot, "motor", "cmd_vel")
    if before is None or after is None:
        print(f"antnav drive: sent {sent} commands; the motor's status did not answer, so whether it got them "
              "is unknown", file=sys.stderr)
        return 4
    got = after - before
    if got <= 0:
        print(f"antnav drive: the motor of robot {robot!r} received none of the {sent} commands: "
              f"{denied_hint('cmd_vel', identity(args, profile, endpoint))}", file=sys.stderr)
        return 4
    print(f"[drive] the motor of robot {robot} received {min(got, sent + 1)} of {sent + 1} commands")
    return 0


if __name__ == "__main__":
    sys.exit(main())
