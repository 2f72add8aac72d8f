"""One well-formed example of every message type, for the demo talker and the tests."""
from __future__ import annotations

import math

import numpy as np

from antnav.messages import types as t


def example_scan(stamp: int, seq: int = 0, beams: int = 720, seed: int = 1) -> t.Scan:
    rng = np.random.default_rng(seed)
    ranges = rng.uniform(0.1, 8, beams).astype(np.float32)
    ranges[::50] = np.inf
    ranges[7 % beams] = np.nan
    return t.Scan(stamp=stamp, seq=seq, angle_min=-math.pi, angle_increment=2 * math.pi / beams, range_min=0.15,
                  range_max=8.0, ranges=ranges, intensities=np.ones(beams, np.float32), scan_time=0.2)


def example_messages(stamp: int = 10, seed: int = 1) -> list:
    """A list holding one example of each type of `antnav.messages.ALL_TYPES`, in that order."""
    rng = np.random.default_rng(seed)
    s = stamp
    return [
        example_scan(s, 3, seed=seed),
        t.WheelTicks(stamp=s + 1, left=-2**40, right=123456, source_stamp=s),
        t.Odometry(stamp=s + 2, source_stamp=s + 1, x=1.5, y=-2.0, yaw=0.3, v=0.2, omega=-0.1),
        t.Grid(stamp=s + 3, source_stamp=s, odom_stamp=s + 2, resolution=0.1, origin_x=-0.8, origin_y=-0.8,
               robot_row=8, robot_col=8, x=0.0, y=0.0, yaw=0.1,
               cells=rng.integers(0, 4, (17, 17)).astype(np.int8),
               points=rng.normal(size=(30, 2)).astype(np.float32)),
        t.Goal(stamp=s, x=5.0, y=6.0, tolerance=0.3, goal_id=2),
        t.SubGoal(stamp=s + 4, source_stamp=s + 3, scan_stamp=s, status="ok", row=3, col=16, x=1.2, y=0.4,
                  is_goal=False, goal_x=5.0, goal_y=6.0, candidates=rng.normal(size=(12, 9)).astype(np.float32)),
        t.Path(stamp=s + 5, source_stamp=s + 4, scan_stamp=s, planner="improved_aco", status="ok",
               cells=np.array([[8, 8], [9, 9], [9, 10]], np.int32),
               waypoints=np.array([[0, 0], [0.1, 0.1], [0.2, 0.1]], np.float32), length=0.241, corners=1,
               plan_time_us=800),
        t.CmdVel(stamp=s + 6, source_stamp=s + 5, scan_stamp=s, v=0.2, omega=0.05),
        t.Event(stamp=s + 7, source="motor", kind="deadline_stop", severity="warning", text="no cmd_vel",
                data={"age_ms": 312.5, "count": 3, "who": "planner"}),
        t.Health(stamp=s + 8, service="perception", robot="r1", pid=42, uptime_s=3.5, msgs_in={"scan": 10},
                 msgs_out={"grid": 10}, decode_errors=1, stale_drops=2, last_proc_ms=0.4, max_proc_ms=1.2,
                 extra={"superseded": 0}),
        t.WheelCmd(stamp=s + 9, source_stamp=s + 6, scan_stamp=s, left=3.2, right=3.4),
        t.SimState(stamp=s + 10, x=1.0, y=2.0, yaw=0.5, distance_to_goal=4.2, collisions=0, path_length=1.5,
                   movers=np.array([[1.0, 2.0], [3.0, 4.0]], np.float32), step=12),
        t.Map(stamp=s + 11, source_stamp=s, odom_stamp=s + 2, resolution=0.1, origin_x=-20.0,
              origin_y=-20.0, size=400, row0=190, col0=185, cells=rng.integers(0, 4, (21, 30)).astype(np.int8),
              x=1.5, y=-2.0, yaw=0.3, scans=7),
    ]
