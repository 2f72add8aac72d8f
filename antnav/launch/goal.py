"""`antnav goal X Y [--frame odom|robot] [--wait] [--timeout S]` and `antnav goal --cancel`: give a running
robot a goal from any host, and follow it.

X, Y are metres in the odometry frame (`--frame odom`, the default), or ahead and to the left of
the robot as it stands (`--frame robot`, read from its `odom`). The goal goes out on
`antnav/<robot>/goal` with a new `goal_id`; it counts as taken once the sub-goal stage has
received it (its status report counts its `goal` inputs, and its sub-goals name the goal in
force). A goal that is not taken within `--ack-timeout` is reported, with the likely reason: no
sub-goal stage in sight, or the robot's access control denies this host's goals.

With `--wait` it prints, once a second, the distance to the goal (from `odom`), the current
sub-goal and the planner's state, keeps the goal published (so a restarted sub-goal stage gets
it again), and ends:
  0  reached: the sub-goal stage says `reached`, or the simulator's `goal_reached` event for it
  1  abandoned, with the reason: a `goal_unreachable` event from the sub-goal stage (its `text`),
     another goal or a cancel from elsewhere, or the end of a simulated run
  3  `--timeout` passed
Without `--wait` it ends with 0 once the goal is taken. Other codes: 2 a bad command line or no
way to reach the robot (one line saying why), 4 the goal was not taken. Ctrl-C during `--wait`
cancels the goal (the robot stops where it is) and ends with 130.

`--cancel` sends a `Goal` with `cancel` set: the sub-goal stage drops the goal in force and answers
`no_goal` ("goal cancelled"), so the planner commands a stop, and the motor holds the wheels at
zero. A new goal may follow at any time.
"""
from __future__ import annotations

import argparse
import math
import sys
import threading
import time

from antnav.messages import CmdVel, Event, Goal, MessageError, Odometry, Path, SubGoal
from antnav.messages.keys import alive_key, topic_key
from antnav.services.runtime.config import ConfigError

from .client import add_client_args, denied_hint, identity, open_client, received, robot_in_sight
from .network import LinkError

REACHED, ABANDONED, ERROR, TIMEOUT, NOT_TAKEN, INTERRUPTED = 0, 1, 2, 3, 4, 130
SAME = 1e-6  # a sub-goal names our goal when its goal_x, goal_y are ours to this


class GoalWatch:
    """What the robot says about the goal: its odometry, sub-goals, paths, commands, events, goals."""

    def __init__(self, transport, robot: str):
        self.lock = threading.Lock()
        self.odom: Odometry | None = None
        self.subgoal: SubGoal | None = None
        self.path: Path | None = None
        self.cmd: CmdVel | None = None
        self.events: list[Event] = []
        self.goals: list[Goal] = []
        for topic, cls in (("odom", Odometry), ("subgoal", SubGoal), ("path", Path), ("cmd_vel", CmdVel),
                           ("event", Event), ("goal", Goal)):
            transport.subscribe(topic_key(robot, topic), self._on(topic, cls), with_key=False)

    def _on(self, topic: str, cls):
        def handler(payload: bytes) -> None:
            try:
                msg = cls.decode(payload)
            except MessageError:
                return
            with self.lock:
                if topic in ("event", "goal"):
                    getattr(self, topic + "s").append(msg)
                else:
                    setattr(self, "cmd" if topic == "cmd_vel" else topic, msg)

        return handler

    def take_events(self) -> tuple[list[Event], list[Goal]]:
        with self.lock:
            events, goals, self.events, self.goals = self.events, self.goals, [], []
        return events, goals

    def wait_odom(self, timeout_s: float) -> Odometry | None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self.lock:
                if self.odom is not None:
                    return self.odom
            time.sleep(0.05)
        return None


def names_goal(sg: SubGoal | None, goal: Goal) -> bool:
    """The sub-goal was chosen for `goal` (or, for a cancel, says the goal was cancelled)."""
    if sg is None:
        return False
    if goal.cancel:
        return sg.status == "no_goal" and sg.reason == "goal cancelled"
    return sg.status != "no_goal" and abs(sg.goal_x - goal.x) <= SAME and abs(sg.goal_y - goal.y) <= SAME


def to_odom(x: float, y: float, pose: Odometry) -> tuple[float, float]:
    """(x ahead, y to the left) of the robot at `pose` in the odometry frame."""
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    return pose.x + c * x - s * y, pose.y + s * x + c * y


def progress(watch: GoalWatch, goal: Goal) -> str:
    with watch.lock:
        odom, sg, path, cmd = watch.odom, watch.subgoal, watch.path, watch.cmd
    dist = "?" if odom is None else f"{math.hypot(goal.x - odom.x, goal.y - odom.y):.2f} m"
    if sg is None:
        sub = "no sub-goal yet"
    elif sg.status == "ok":
        sub = f"sub-goal ({sg.x:.2f}, {sg.y:.2f})"
    else:
        sub = f"sub-goal {sg.status}" + (f" ({sg.reason})" if sg.reason else "")
    plan = "planner: -" if path is None else f"planner {path.planner}: {path.status}"
    if path is not None and path.status == "ok":
        plan += f", {len(path.cells)} cells"
    drive = "" if cmd is None else f", v {cmd.v:.2f} m/s w {cmd.omega:.2f} rad/s ({cmd.reason})"
    return f"{dist} to go | {sub} | {plan}{drive}"


def ending(watch: GoalWatch, goal: Goal, own_ids: set[int]) -> tuple[int, str] | None:
    """The end of the wait, if it has come: (exit code, one line)."""
    events, goals = watch.take_events()
    for other in goals:
        if other.goal_id not in own_ids:
            what = "cancelled" if other.cancel else f"replaced by the goal ({other.x:.2f}, {other.y:.2f})"
            return ABANDONED, f"{what} from elsewhere (goal id {other.goal_id})"
    for ev in events:
        if ev.kind == "goal_unreachable":
            return ABANDONED, f"unreachable: {ev.text or 'the sub-goal stage gave up'}"
        if ev.kind == "goal_reached":
            gx, gy = ev.data.get("x"), ev.data.get("y")
            if gx is None or math.hypot(float(gx) - goal.x, float(gy) - goal.y) <= goal.tolerance:
                return REACHED, f"reached ({ev.source}: {ev.text or 'goal reached'})"
        if ev.kind == "run_finished" and not ev.data.get("reached"):
            return ABANDONED, f"the simulated run ended: {ev.data.get('reason', ev.text)}"
    with watch.lock:
        sg = watch.subgoal
    if sg is not None and sg.status == "reached" and names_goal(sg, goal):
        return REACHED, "reached (the sub-goal stage is within the goal's tolerance)"
    return None


def send_until_taken(transport, watch: GoalWatch, robot: str, goal: Goal, timeout_s: float) -> bool:
    """Publish `goal` every half second until the sub-goal stage has it (True) or `timeout_s` passed."""
    before = received(transport, robot, "subgoal", "goal")
    key = topic_key(robot, "goal")
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        transport.publish(key, goal.encode())
        t_next = time.monotonic() + 0.5
        while time.monotonic() < t_next:
            with watch.lock:
                sg = watch.subgoal
            if names_goal(sg, goal):
                return True
            time.sleep(0.05)
        now = received(transport, robot, "subgoal", "goal")
        if now is not None and before is not None and now > before:
            return True
    return False


def in_sight(transport, key: str, timeout_s: float) -> bool:
    """The liveliness token `key` is seen within `timeout_s` (a robot still starting up counts)."""
    deadline = time.monotonic() + timeout_s
    while True:
        if transport.alive(key, timeout_s=1.0):
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.25)


def new_goal_id() -> int:
    """Changes with every goal (milliseconds of the wall clock, within the field's int range)."""
    return time.time_ns() // 1_000_000 % (2 ** 31)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="antnav goal", description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog=__doc__.split("\n\n", 1)[1])
    parser.add_argument("x", type=float, nargs="?", help="metres (odometry frame, or ahead of the robot)")
    parser.add_argument("y", type=float, nargs="?", help="metres (odometry frame, or to the robot's left)")
    parser.add_argument("--frame", choices=("odom", "robot"), default="odom")
    parser.add_argument("--tolerance", type=float, default=0.2, help="reached within this distance, m (default 0.2)")
    parser.add_argument("--cancel", action="store_true", help="stop the robot where it is (no goal in force)")
    parser.add_argument("--wait", action="store_true", help="follow the goal until reached, abandoned or --timeout")
    parser.add_argument("--timeout", type=float, default=None, metavar="S", help="give up waiting after S seconds")
    parser.add_argument("--ack-timeout", type=float, default=5.0, metavar="S",
                        help="seconds for the sub-goal stage to take the goal (default 5)")
    add_client_args(parser)
    args = parser.parse_args(argv)
    if args.cancel == (args.x is not None) or (args.x is None) != (args.y is None):
        parser.error("give X Y, or --cancel")
    if not args.cancel and not (math.isfinite(args.x) and math.isfinite(args.y) and args.tolerance >= 0):
        parser.error("X, Y must be finite numbers and --tolerance >= 0")
    try:
        transport, profile, endpoint = open_client(args, "goal")
    except (LinkError, ConfigError) as exc:
        print(f"antnav goal: {exc}", file=sys.stderr)
        return ERROR
    with transport:
        try:
            robot = robot_in_sight(transport, args, profile)
        except LinkError as exc:
            print(f"antnav goal: {exc}", file=sys.stderr)
            return ERROR
        return run(args, transport, robot, identity(args, profile, endpoint))


def run(args, transport, robot: str, who: str) -> int:
    say = lambda text: print(f"[goal] {text}", flush=True)  # noqa: E731
    watch = GoalWatch(transport, robot)
    if not in_sight(transport, alive_key(robot, "subgoal"), args.ack_timeout):
        print(f"antnav goal: no sub-goal stage of robot {robot!r} is in sight from here: is it running "
              f"(antnav status --robot {robot})?", file=sys.stderr)
        return NOT_TAKEN
    x, y = (0.0, 0.0) if args.cancel else (args.x, args.y)
    if args.frame == "robot" and not args.cancel:
        pose = watch.wait_odom(args.ack_timeout)
        if pose is None:
            print(f"antnav goal: no odom from robot {robot!r} within {args.ack_timeout:.0f} s, so --frame robot "
                  "has no pose to start from: is the odometry service running?", file=sys.stderr)
            return NOT_TAKEN
        x, y = to_odom(x, y, pose)
    goal = Goal(stamp=time.time_ns(), x=float(x), y=float(y), tolerance=args.tolerance, goal_id=new_goal_id(),
                cancel=args.cancel)
    own = {goal.goal_id}
    if not send_until_taken(transport, watch, robot, goal, args.ack_timeout):
        print(f"antnav goal: the sub-goal stage of robot {robot!r} did not receive the goal within "
              f"{args.ack_timeout:.0f} s: {denied_hint('goal', who)}", file=sys.stderr)
        return NOT_TAKEN
    if args.cancel:
        say(f"cancelled: robot {robot} stops where it is")
        return REACHED
    say(f"goal ({goal.x:.2f}, {goal.y:.2f}) taken by robot {robot} (id {goal.goal_id})")
    if not args.wait:
        return REACHED
    watch.take_events()  # what came before the goal was taken is not about it
    deadline = None if args.timeout is None else time.monotonic() + args.timeout
    tty = sys.stdout.isatty()
    key = topic_key(robot, "goal")
    last_pub = last_print = time.monotonic()
    try:
        while True:
            end = ending(watch, goal, own)
            if end is not None:
                code, text = end
                print(("\n" if tty else "") + f"[goal] {text}", flush=True)
                return code
            now = time.monotonic()
            if deadline is not None and now >= deadline:
                print(("\n" if tty else "") + f"[goal] not reached within {args.timeout:.0f} s ({progress(watch, goal)})",
                      flush=True)
                return TIMEOUT
            if now - last_pub >= 1.0:  # keep it in force: a restarted sub-goal stage gets it again
                transport.publish(key, Goal(stamp=time.time_ns(), x=goal.x, y=goal.y, tolerance=goal.tolerance,
                                            goal_id=goal.goal_id).encode())
                last_pub = now
            if now - last_print >= 1.0:
                text = progress(watch, goal)
                print(f"\r[goal] {text}\x1b[K" if tty else f"[goal] {text}", end="" if tty else "\n", flush=True)
                last_print = now
            time.sleep(0.05)
    except KeyboardInterrupt:
        stop = Goal(stamp=time.time_ns(), x=0.0, y=0.0, goal_id=new_goal_id(), cancel=True)
        for _ in range(3):
            transport.publish(key, stop.encode())
            time.sleep(0.05)
        print(("\n" if tty else "") + "[goal] interrupted: goal cancelled, the robot stops where it is", flush=True)
        return INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
