"""Every antnav message type (DESIGN.md, "Messages").

Stamps are integer nanoseconds from the producer's clock. A message derived from another
carries that message's stamp (`source_stamp`), and everything downstream of a scan carries
the scan's stamp (`scan_stamp`), so latency and staleness are measurable end to end and a
replay can pair each output with the inputs it came from.
"""
from .codec import Array, Bool, Float, Int, Message, Str, Table, empty

STAMP = "time in ns from the producer's clock"


class Scan(Message):
    """One full LiDAR revolution. Beam i points at angle_min + i * angle_increment, counter-clockwise
    from the robot's +x axis. ranges: metres; inf = no return within range_max; NaN = invalid reading."""
    TOPIC = "scan"
    stamp: Int(STAMP + " at the end of the revolution", ge=0)
    seq: Int("revolution counter of the driver", ge=0)
    angle_min: Float("angle of beam 0, rad, CCW from +x")
    angle_increment: Float("angle between beams, rad (negative if clockwise)")
    range_min: Float("shortest valid range, m", ge=0.0)
    range_max: Float("longest valid range, m", ge=0.0)
    ranges: Array("<f4", 1, "ranges in m; inf no return, NaN invalid", finite=False)
    intensities: Array("<f4", 1, "return strength per beam, empty if the device has none",
                       finite=False) = empty("<f4", 0)
    scan_time: Float("duration of the revolution, s", ge=0.0) = 0.0
    frame: Str("sensor frame name") = "laser"


class WheelTicks(Message):
    """Cumulative encoder counts as the controller reports them (they may wrap or reset)."""
    TOPIC = "wheel_ticks"
    stamp: Int(STAMP, ge=0)
    left: Int("left wheel cumulative ticks")
    right: Int("right wheel cumulative ticks")
    source_stamp: Int("stamp of the command in force (0 if none)", ge=0) = 0


class Odometry(Message):
    """Robot pose in the odometry frame and body velocities."""
    TOPIC = "odom"
    stamp: Int(STAMP, ge=0)
    source_stamp: Int("stamp of the WheelTicks (or source sample) it was integrated from", ge=0)
    x: Float("m")
    y: Float("m")
    yaw: Float("rad, CCW from +x")
    v: Float("forward speed, m/s") = 0.0
    omega: Float("yaw rate, rad/s") = 0.0


class Grid(Message):
    """The local grid of the paper (services/common/grid.py): codes 0 free, 1 occupied, 2 expanded,
    3 unknown; cells[row, col], col along +x, row along +y; cell (r, c) centred at
    (origin_x + c * resolution, origin_y + r * resolution)."""
    TOPIC = "grid"
    stamp: Int(STAMP, ge=0)
    source_stamp: Int("stamp of the Scan", ge=0)
    odom_stamp: Int("stamp of the Odometry used for the pose", ge=0)
    resolution: Float("m per cell", ge=1e-6)
    origin_x: Float("world x of the centre of cell (0, 0), m")
    origin_y: Float("world y of the centre of cell (0, 0), m")
    robot_row: Int("row of the robot's cell", ge=0)
    robot_col: Int("column of the robot's cell", ge=0)
    x: Float("robot pose x used, m")
    y: Float("robot pose y used, m")
    yaw: Float("robot pose yaw used, rad")
    cells: Array("|i1", 2, "cell codes")
    points: Array("<f4", 2, "obstacle points in the world frame (Eq. 1)", inner=2) = empty("<f4", 0, 2)


class Goal(Message):
    """Where the robot should go, in the odometry frame."""
    TOPIC = "goal"
    stamp: Int(STAMP, ge=0)
    x: Float("m")
    y: Float("m")
    tolerance: Float("reached when closer than this, m", ge=0.0) = 0.2
    goal_id: Int("increments with every new goal", ge=0) = 0
    cancel: Bool("stop where you are: no goal in force (x, y and tolerance ignored)") = False


class SubGoal(Message):
    """The sub-goal chosen by the multi-constraint cost (Eq. 2-4), with every candidate's terms.
    candidates: rows of (row, col, ds, theta1, theta2, nor_ds, nor_theta1, nor_theta2, cost)."""
    TOPIC = "subgoal"
    stamp: Int(STAMP, ge=0)
    source_stamp: Int("stamp of the Grid", ge=0)
    scan_stamp: Int("stamp of the Scan behind the Grid", ge=0)
    status: Str("ok, no_subgoal, no_goal, reached")
    row: Int("cell row (-1 when status is not ok)")
    col: Int("cell column (-1 when status is not ok)")
    x: Float("cell centre, m")
    y: Float("cell centre, m")
    is_goal: Bool("the goal itself lies in reachable free space")
    goal_x: Float("goal in force, m") = 0.0
    goal_y: Float("goal in force, m") = 0.0
    candidates: Array("<f4", 2, "candidate terms, 9 columns", inner=9) = empty("<f4", 0, 9)
    reason: Str("why status is not ok") = ""
    map_stamp: Int("stamp of the Map whose goal-distance field gave ds (0: none, Euclidean ds)", ge=0) = 0


class Path(Message):
    """A planned sub-path on the grid, or the typed reason there is none (STYLE.md 3)."""
    TOPIC = "path"
    stamp: Int(STAMP, ge=0)
    source_stamp: Int("stamp of the SubGoal", ge=0)
    scan_stamp: Int("stamp of the Scan behind it", ge=0)
    planner: Str("planner name")
    status: Str("ok, start_blocked, goal_blocked, no_path, budget_exceeded, no_subgoal")
    cells: Array("<i4", 2, "(row, col) cells from start to sub-goal", inner=2)
    waypoints: Array("<f4", 2, "cell centres in the world frame, m", inner=2)
    length: Float("path length, m", ge=0.0)
    corners: Int("heading changes along the path", ge=0)
    plan_time_us: Int("planning time, microseconds", ge=0)
    reason: Str("detail when status is not ok") = ""


class CmdVel(Message):
    """Velocity command for a differential-drive base."""
    TOPIC = "cmd_vel"
    stamp: Int(STAMP, ge=0)
    source_stamp: Int("stamp of the Path it follows (0 for a stop)", ge=0)
    scan_stamp: Int("stamp of the Scan it answers (0 if none)", ge=0)
    v: Float("forward speed, m/s")
    omega: Float("yaw rate, rad/s")
    reason: Str("why this command (follow, stop, reached, deadline)") = "follow"


class Event(Message):
    """Something worth a line in the log and the recording: a collision, a safety stop, a goal reached."""
    TOPIC = "event"
    stamp: Int(STAMP, ge=0)
    source: Str("service that raised it")
    kind: Str("machine-readable kind, e.g. collision, deadline_stop, goal_reached")
    severity: Str("info, warning or error")
    text: Str("human-readable detail") = ""
    data: Table("scalar details") = {}


class Health(Message):
    """A service's status report, returned by its status queryable."""
    TOPIC = "health"
    stamp: Int(STAMP, ge=0)
    service: Str("service name")
    robot: Str("robot name")
    pid: Int("OS process id", ge=0)
    uptime_s: Float("s since start", ge=0.0)
    msgs_in: Table("messages received per topic")
    msgs_out: Table("messages published per topic")
    decode_errors: Int("payloads refused by the decoder", ge=0)
    stale_drops: Int("inputs refused as too old", ge=0)
    last_proc_ms: Float("processing time of the last input, ms", ge=0.0)
    max_proc_ms: Float("longest processing time so far, ms", ge=0.0) = 0.0
    state: Str("ok, degraded, error") = "ok"
    extra: Table("service-specific counters") = {}


class WheelCmd(Message):
    """Wheel speed set-points from the motor service to its device (the simulator's `sim` backend)."""
    TOPIC = "sim/wheel_cmd"
    stamp: Int(STAMP, ge=0)
    source_stamp: Int("stamp of the CmdVel it executes (0 for a safety stop)", ge=0)
    scan_stamp: Int("stamp of the Scan the command answers (0 if none)", ge=0)
    left: Float("left wheel speed, rad/s")
    right: Float("right wheel speed, rad/s")
    reason: Str("follow, deadline_stop, shutdown") = "follow"


class SimState(Message):
    """Ground truth from the simulator: the robot's true pose and the moving obstacles, for plots and scoring."""
    TOPIC = "sim/state"
    stamp: Int("simulation time, ns", ge=0)
    x: Float("true x, m")
    y: Float("true y, m")
    yaw: Float("true yaw, rad")
    distance_to_goal: Float("m", ge=0.0)
    collisions: Int("collisions so far", ge=0)
    path_length: Float("distance driven so far, m", ge=0.0)
    movers: Array("<f4", 2, "moving obstacles' centres (x, y), m", inner=2) = empty("<f4", 0, 2)
    step: Int("world step counter", ge=0) = 0


class Map(Message):
    """The mapper's memory: an occupancy map in the odometry frame, the square window of `size` x `size`
    cells that follows the robot. Codes as in Grid: 0 free, 1 occupied, 2 expanded (within the robot's
    margin of an occupied cell, unknown cells included), 3 unknown. Window cell (r, c) is centred at
    (origin_x + c * resolution, origin_y + r * resolution); `cells` holds the window's rows row0.. and
    columns col0.., the part that is known; every other window cell is unknown."""
    TOPIC = "map"
    stamp: Int(STAMP, ge=0)
    source_stamp: Int("stamp of the last Scan integrated", ge=0)
    odom_stamp: Int("stamp of the Odometry that Scan was paired with", ge=0)
    resolution: Float("m per cell", ge=1e-6)
    origin_x: Float("world x of the centre of window cell (0, 0), m")
    origin_y: Float("world y of the centre of window cell (0, 0), m")
    size: Int("side of the window, cells", ge=1)
    row0: Int("window row of cells[0, 0]", ge=0)
    col0: Int("window column of cells[0, 0]", ge=0)
    cells: Array("|i1", 2, "cell codes of the known part of the window")
    x: Float("robot pose x of the last Scan, m")
    y: Float("robot pose y of the last Scan, m")
    yaw: Float("robot pose yaw of the last Scan, rad")
    scans: Int("scans integrated since the mapper started", ge=0)


ALL_TYPES: tuple[type[Message], ...] = (
    Scan, WheelTicks, Odometry, Grid, Goal, SubGoal, Path, CmdVel, Event, Health, WheelCmd, SimState, Map,
)
BY_NAME: dict[str, type[Message]] = {t.TYPE: t for t in ALL_TYPES}
BY_TOPIC: dict[str, type[Message]] = {t.TOPIC: t for t in ALL_TYPES}
