"""Goals at any time, cancel, and how `antnav goal` reads the robot's answers (pure parts, no network)."""
from __future__ import annotations

import math
import threading

import numpy as np
import pytest

from antnav.launch.goal import ABANDONED, REACHED, ending, names_goal, progress, to_odom
from antnav.messages import Event, Goal, Grid, Odometry, SubGoal, WheelCmd
from antnav.services.planner.service import stage_from_params as planner_stage
from antnav.services.runtime import MemoryBus, ServiceConfig
from antnav.services.sim.service import SimService
from antnav.services.subgoal.service import stage_from_params as subgoal_stage

S = 1_000_000_000


def open_grid(stamp: int, x: float = 0.0, y: float = 0.0) -> Grid:
    n = 17
    return Grid(stamp=stamp, source_stamp=stamp, odom_stamp=stamp, resolution=0.1, origin_x=x - 0.8, origin_y=y - 0.8,
                robot_row=8, robot_col=8, x=x, y=y, yaw=0.0, cells=np.zeros((n, n), np.int8))


def test_the_subgoal_stage_takes_a_new_goal_at_any_time_and_a_cancel_stops_the_planner():
    sub, plan = subgoal_stage({}), planner_stage({"planner": "astar"})
    sub.on_goal(Goal(stamp=1, x=5.0, y=0.0, goal_id=1), 0)
    first = sub.on_grid(open_grid(S), S)[0]
    assert first.status == "ok" and (first.goal_x, first.goal_y) == (5.0, 0.0) and first.x > 0.3
    sub.on_goal(Goal(stamp=2, x=0.0, y=-5.0, goal_id=2), 0)  # mid-run: the next sub-goal is for it
    second = sub.on_grid(open_grid(2 * S), 2 * S)[0]
    assert (second.goal_x, second.goal_y) == (0.0, -5.0) and second.y < -0.3
    sub.on_goal(Goal(stamp=3, x=0.0, y=0.0, goal_id=3, cancel=True), 0)
    grid = open_grid(3 * S)
    cancelled = sub.on_grid(grid, 3 * S)[0]
    assert cancelled.status == "no_goal" and cancelled.reason == "goal cancelled"
    plan.on_grid(grid, 3 * S)
    _path, cmd = plan.on_subgoal(cancelled, 3 * S)
    assert (cmd.v, cmd.omega) == (0.0, 0.0)  # the planner answers with a stop
    sub.on_goal(Goal(stamp=4, x=3.0, y=3.0, goal_id=4), 0)  # and a new goal after a cancel drives again
    assert sub.on_grid(open_grid(4 * S), 4 * S)[0].status == "ok"


def test_robot_frame_goals_are_ahead_and_to_the_left_of_the_pose():
    pose = Odometry(stamp=1, source_stamp=1, x=1.0, y=2.0, yaw=math.pi / 2)
    x, y = to_odom(1.0, 0.5, pose)  # 1 m ahead (north), 0.5 m to the left (west)
    assert x == pytest.approx(0.5) and y == pytest.approx(3.0)


def sg(status="ok", gx=2.0, gy=1.0, reason=""):
    return SubGoal(stamp=1, source_stamp=1, scan_stamp=1, status=status, row=0, col=0, x=0.5, y=0.5, is_goal=False,
                   goal_x=gx, goal_y=gy, reason=reason)


def test_a_subgoal_names_the_goal_it_was_chosen_for():
    goal = Goal(stamp=1, x=2.0, y=1.0, goal_id=7)
    assert names_goal(sg(), goal) and names_goal(sg("reached"), goal)
    assert not names_goal(sg(gx=2.5), goal) and not names_goal(sg("no_goal"), goal) and not names_goal(None, goal)
    cancel = Goal(stamp=1, x=0.0, y=0.0, goal_id=8, cancel=True)
    assert names_goal(sg("no_goal", 0.0, 0.0, "goal cancelled"), cancel)
    assert not names_goal(sg("no_goal", 0.0, 0.0, "no goal received yet"), cancel)


class FakeWatch:
    def __init__(self, subgoal=None, events=(), goals=()):
        self.lock = threading.Lock()
        self.subgoal, self.odom, self.path, self.cmd = subgoal, None, None, None
        self.events, self.goals = list(events), list(goals)

    def take_events(self):
        events, goals, self.events, self.goals = self.events, self.goals, [], []
        return events, goals


def event(kind, text="", source="subgoal", **data):
    return Event(stamp=1, source=source, kind=kind, severity="info", text=text, data=data)


def test_the_wait_ends_on_reached_unreachable_or_another_goal():
    goal = Goal(stamp=1, x=2.0, y=1.0, tolerance=0.3, goal_id=7)
    assert ending(FakeWatch(sg("ok")), goal, {7}) is None
    assert ending(FakeWatch(sg("reached")), goal, {7})[0] == REACHED
    assert ending(FakeWatch(sg("reached", gx=9.0)), goal, {7}) is None  # someone else's goal reached
    code, text = ending(FakeWatch(events=[event("goal_unreachable", "no frontier cell leads to the goal")]), goal, {7})
    assert code == ABANDONED and text == "unreachable: no frontier cell leads to the goal"
    assert ending(FakeWatch(events=[event("goal_reached", source="sim", x=2.1, y=1.1)]), goal, {7})[0] == REACHED
    assert ending(FakeWatch(events=[event("goal_reached", source="sim", x=7.5, y=0.0)]), goal, {7}) is None
    code, text = ending(FakeWatch(goals=[Goal(stamp=2, x=0.0, y=0.0, goal_id=9, cancel=True)]), goal, {7})
    assert code == ABANDONED and text.startswith("cancelled from elsewhere")
    assert ending(FakeWatch(goals=[goal]), goal, {7}) is None  # our own, republished
    code, text = ending(FakeWatch(events=[event("run_finished", source="sim", reached=False, reason="collision")]),
                        goal, {7})
    assert code == ABANDONED and "collision" in text


def test_progress_shows_distance_subgoal_and_planner():
    watch = FakeWatch(sg("ok"))
    watch.odom = Odometry(stamp=1, source_stamp=1, x=0.0, y=1.0, yaw=0.0)
    text = progress(watch, Goal(stamp=1, x=2.0, y=1.0))
    assert text.startswith("2.00 m to go | sub-goal (0.50, 0.50) | planner: -")


def sim_service(publish_goal: bool):
    bus = MemoryBus()
    cfg = ServiceConfig(service="sim", robot="s", params={"scenario": "default", "lockstep": True,
                                                          "publish_goal": publish_goal, "start_delay_s": 0.0})
    svc = SimService(cfg, bus.transport())
    svc.start_in_memory()
    svc.tick_start()
    svc.tick_start()  # ready, then started (no services to wait for)
    return bus, svc


def test_the_simulator_leaves_goals_to_antnav_goal_when_asked():
    for publish in (True, False):
        bus, svc = sim_service(publish)
        assert svc.started
        assert any(k == "antnav/s/goal" for k, _ in bus.published) is publish


def test_the_simulator_reports_a_reached_goal_and_when_the_wheels_stopped():
    bus, svc = sim_service(False)
    peer = bus.transport()
    for left in (2.0, 0.0):
        peer.publish("antnav/s/sim/wheel_cmd", WheelCmd(stamp=1, source_stamp=0, scan_stamp=0, left=left,
                                                        right=left).encode())
        svc.drain()
    extra = svc.health().extra
    assert extra["wheel_stops"] == 1 and not extra["wheels_moving"]
    assert 0 < extra["wheel_last_move_ns"] <= extra["wheel_stop_ns"]
    svc.finish("reached")
    kinds = [Event.decode(p).kind for k, p in bus.published if k == "antnav/s/event"]
    assert kinds.count("goal_reached") == 1 and kinds[-1] == "run_finished"
