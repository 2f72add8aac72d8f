"""Every antnav message type (DESIGN.md, "Messages").

Stamps are integer nanoseconds from the producer's clock. A message derived from another
carries that message's stamp (`source_stamp`), and everything downstream of a scan carries
the scan's stamp (`scan_stamp`), so latency and staleness are measurable end to end and a
replay can pair each output with the inputs it came from.
"""
from __future__ import annotations

import numpy as np

from .codec import Message, array, field, message

STAMP = "time in ns from the producer's clock"


@message
class Scan(Message):
    """One full LiDAR revolution. Beam i points at angle_min + i * angle_increment, counter-clockwise
    from the robot's +x axis. ranges: metres; inf = no return within range_max; NaN = invalid reading."""

    TYPE = "Scan"
    TOPIC = "scan"
    stamp: int = field("int", STAMP + " at the end of the revolution", minimum=0)
    seq: int = field("int", "revolution counter of the driver", minimum=0)
    angle_min: float = field("float", "angle of beam 0, rad, CCW from +x")
    angle_increment: float = field("float", "angle between beams, rad (negative if clockwise)")
    range_min: float = field("float", "shortest valid range, m", minimum=0.0)
    range_max: float = field("float", "longest valid range, m", minimum=0.0)
    ranges: np.ndarray = array("<f4", 1, "ranges in m; inf no return, NaN invalid", finite=False)
    intensities: np.ndarray = array("<f4", 1, "return strength per beam, empty if the device has none",
                                    default=np.zeros(0, np.float32), finite=False)
    scan_time: float = field("float", "duration of the revolution, s", default=0.0, minimum=0.0)
    frame: str = field("str", "sensor frame name", default="laser")


@message
class WheelTicks(Message):
    """Cumulative encoder counts as the controller reports them (they may wrap or reset)."""

    TYPE = "WheelTicks"
    TOPIC = "wheel_ticks"
    stamp: int = field("int", STAMP, minimum=0)
    left: int = field("int", "left wheel cumulative ticks")
    right: int = field("int", "right wheel cumulative ticks")
    source_stamp: int = field("int", "stamp of the command in force (0 if none)", default=0, minimum=0)


@message
class Odometry(Message):
    """Robot pose in the odometry frame and body velocities."""

    TYPE = "Odometry"
    TOPIC = "odom"
    stamp: int = field("int", STAMP, minimum=0)
    source_stamp: int = field("int", "stamp of the WheelTicks (or source sample) it was integrated from", minimum=0)
    x: float = field("float", "m")
    y: float = field("float", "m")
    yaw: float = field("float", "rad, CCW from +x")
    v: float = field("float", "forward speed, m/s", default=0.0)
    omega: float = field("float", "yaw rate, rad/s", default=0.0)


@message
class Grid(Message):
    """The local grid of the paper (services/common/grid.py): codes 0 free, 1 occupied, 2 expanded,
    3 unknown; cells[row, col], col along +x, row along +y; cell (r, c) centred at
    (origin_x + c * resolution, origin_y + r * resolution)."""

    TYPE = "Grid"
    TOPIC = "grid"
    stamp: int = field("int", STAMP, minimum=0)
    source_stamp: int = field("int", "stamp of the Scan", minimum=0)
    odom_stamp: int = field("int", "stamp of the Odometry used for the pose", minimum=0)
    resolution: float = field("float", "m per cell", minimum=1e-6)
    origin_x: float = field("float", "world x of the centre of cell (0, 0), m")
    origin_y: float = field("float", "world y of the centre of cell (0, 0), m")
    robot_row: int = field("int", "row of the robot's cell", minimum=0)
    robot_col: int = field("int", "column of the robot's cell", minimum=0)
    x: float = field("float", "robot pose x used, m")
    y: float = field("float", "robot pose y used, m")
    yaw: float = field("float", "robot pose yaw used, rad")
    cells: np.ndarray = array("|i1", 2, "cell codes")
    points: np.ndarray = array("<f4", 2, "obstacle points in the world frame (Eq. 1)", inner=2,
                               default=np.zeros((0, 2), np.float32))
    scan_stamp: int = field("int", "stamp of the Scan (same as source_stamp)", default=0, minimum=0)


@message
class Goal(Message):
    """Where the robot should go, in the odometry frame."""

    TYPE = "Goal"
    TOPIC = "goal"
    stamp: int = field("int", STAMP, minimum=0)
    x: float = field("float", "m")
    y: float = field("float", "m")
    tolerance: float = field("float", "reached when closer than this, m", default=0.2, minimum=0.0)
    goal_id: int = field("int", "increments with every new goal", default=0, minimum=0)


@message
class SubGoal(Message):
    """The sub-goal chosen by the multi-constraint cost (Eq. 2-4), with every candidate's terms.
    candidates: rows of (row, col, ds, theta1, theta2, nor_ds, nor_theta1, nor_theta2, cost)."""

    TYPE = "SubGoal"
    TOPIC = "subgoal"
    stamp: int = field("int", STAMP, minimum=0)
    source_stamp: int = field("int", "stamp of the Grid", minimum=0)
    scan_stamp: int = field("int", "stamp of the Scan behind the Grid", minimum=0)
    status: str = field("str", "ok, no_subgoal, no_goal, reached")
    row: int = field("int", "cell row (-1 when status is not ok)")
    col: int = field("int", "cell column (-1 when status is not ok)")
    x: float = field("float", "cell centre, m")
    y: float = field("float", "cell centre, m")
    is_goal: bool = field("bool", "the goal itself lies in reachable free space")
    goal_x: float = field("float", "goal in force, m", default=0.0)
    goal_y: float = field("float", "goal in force, m", default=0.0)
    candidates: np.ndarray = array("<f4", 2, "candidate terms, 9 columns", inner=9,
                                   default=np.zeros((0, 9), np.float32))
    reason: str = field("str", "why status is not ok", default="")


@message
class Path(Message):
    """A planned sub-path on the grid, or the typed reason there is none (STYLE.md 3)."""

    TYPE = "Path"
    TOPIC = "path"
    stamp: int = field("int", STAMP, minimum=0)
    source_stamp: int = field("int", "stamp of the SubGoal", minimum=0)
    scan_stamp: int = field("int", "stamp of the Scan behind it", minimum=0)
    planner: str = field("str", "planner name")
    status: str = field("str", "ok, start_blocked, goal_blocked, no_path, budget_exceeded, no_subgoal")
    cells: np.ndarray = array("<i4", 2, "(row, col) cells from start to sub-goal", inner=2)
    waypoints: np.ndarray = array("<f4", 2, "cell centres in the world frame, m", inner=2)
    length: float = field("float", "path length, m", minimum=0.0)
    corners: int = field("int", "heading changes along the path", minimum=0)
    plan_time_us: int = field("int", "planning time, microseconds", minimum=0)
    reason: str = field("str", "detail when status is not ok", default="")


@message
class CmdVel(Message):
    """Velocity command for a differential-drive base."""

    TYPE = "CmdVel"
    TOPIC = "cmd_vel"
    stamp: int = field("int", STAMP, minimum=0)
    source_stamp: int = field("int", "stamp of the Path it follows (0 for a stop)", minimum=0)
    scan_stamp: int = field("int", "stamp of the Scan it answers (0 if none)", minimum=0)
    v: float = field("float", "forward speed, m/s")
    omega: float = field("float", "yaw rate, rad/s")
    reason: str = field("str", "why this command (follow, stop, reached, deadline)", default="follow")


@message
class Event(Message):
    """Something worth a line in the log and the recording: a collision, a safety stop, a goal reached."""

    TYPE = "Event"
    TOPIC = "event"
    stamp: int = field("int", STAMP, minimum=0)
    source: str = field("str", "service that raised it")
    kind: str = field("str", "machine-readable kind, e.g. collision, deadline_stop, goal_reached")
    severity: str = field("str", "info, warning or error")
    text: str = field("str", "human-readable detail", default="")
    data: dict = field("map", "scalar details", default={})


@message
class Health(Message):
    """A service's status report, returned by its status queryable."""

    TYPE = "Health"
    TOPIC = "health"
    stamp: int = field("int", STAMP, minimum=0)
    service: str = field("str", "service name")
    robot: str = field("str", "robot name")
    pid: int = field("int", "OS process id", minimum=0)
    uptime_s: float = field("float", "s since start", minimum=0.0)
    msgs_in: dict = field("map", "messages received per topic")
    msgs_out: dict = field("map", "messages published per topic")
    decode_errors: int = field("int", "payloads refused by the decoder", minimum=0)
    stale_drops: int = field("int", "inputs refused as too old", minimum=0)
    last_proc_ms: float = field("float", "processing time of the last input, ms", minimum=0.0)
    max_proc_ms: float = field("float", "longest processing time so far, ms", default=0.0, minimum=0.0)
    state: str = field("str", "ok, degraded, error", default="ok")
    extra: dict = field("map", "service-specific counters", default={})


@message
class WheelCmd(Message):
    """Wheel speed set-points from the motor service to its device (the simulator's `sim` backend)."""

    TYPE = "WheelCmd"
    TOPIC = "sim/wheel_cmd"
    stamp: int = field("int", STAMP, minimum=0)
    source_stamp: int = field("int", "stamp of the CmdVel it executes (0 for a safety stop)", minimum=0)
    scan_stamp: int = field("int", "stamp of the Scan the command answers (0 if none)", minimum=0)
    left: float = field("float", "left wheel speed, rad/s")
    right: float = field("float", "right wheel speed, rad/s")
    reason: str = field("str", "follow, deadline_stop, shutdown", default="follow")


@message
class SimState(Message):
    """Ground truth from the simulator: the robot's true pose and the moving obstacles, for plots and scoring."""

    TYPE = "SimState"
    TOPIC = "sim/state"
    stamp: int = field("int", "simulation time, ns", minimum=0)
    x: float = field("float", "true x, m")
    y: float = field("float", "true y, m")
    yaw: float = field("float", "true yaw, rad")
    distance_to_goal: float = field("float", "m", minimum=0.0)
    collisions: int = field("int", "collisions so far", minimum=0)
    path_length: float = field("float", "distance driven so far, m", minimum=0.0)
    movers: np.ndarray = array("<f4", 2, "moving obstacles' centres (x, y), m", inner=2,
                               default=np.zeros((0, 2), np.float32))
    step: int = field("int", "world step counter", default=0, minimum=0)


# -- the mapper's memory (services/mapper) ------------------------------------------------------

@message
class Map(Message):
    """The mapper's memory: an occupancy map in the odometry frame, the square window of `size` x `size`
    cells that follows the robot. Codes as in Grid: 0 free, 1 occupied, 2 expanded (within the robot's
    margin of an occupied cell, unknown cells included), 3 unknown. Window cell (r, c) is centred at
    (origin_x + c * resolution, origin_y + r * resolution); `cells` holds the window's rows row0.. and
    columns col0.., the part that is known; every other window cell is unknown."""

    TYPE = "Map"
    TOPIC = "map"
    stamp: int = field("int", STAMP, minimum=0)
    source_stamp: int = field("int", "stamp of the last Scan integrated", minimum=0)
    odom_stamp: int = field("int", "stamp of the Odometry that Scan was paired with", minimum=0)
    scan_stamp: int = field("int", "stamp of the last Scan integrated (same as source_stamp)", minimum=0)
    resolution: float = field("float", "m per cell", minimum=1e-6)
    origin_x: float = field("float", "world x of the centre of window cell (0, 0), m")
    origin_y: float = field("float", "world y of the centre of window cell (0, 0), m")
    size: int = field("int", "side of the window, cells", minimum=1)
    row0: int = field("int", "window row of cells[0, 0]", minimum=0)
    col0: int = field("int", "window column of cells[0, 0]", minimum=0)
    cells: np.ndarray = array("|i1", 2, "cell codes of the known part of the window")
    x: float = field("float", "robot pose x of the last Scan, m")
    y: float = field("float", "robot pose y of the last Scan, m")
    yaw: float = field("float", "robot pose yaw of the last Scan, rad")
    scans: int = field("int", "scans integrated since the mapper started", minimum=0)


ALL_TYPES: tuple[type[Message], ...] = (
    Scan, WheelTicks, Odometry, Grid, Goal, SubGoal, Path, CmdVel, Event, Health, WheelCmd, SimState, Map,
)
BY_NAME: dict[str, type[Message]] = {t.TYPE: t for t in ALL_TYPES}
BY_TOPIC: dict[str, type[Message]] = {t.TOPIC: t for t in ALL_TYPES}
