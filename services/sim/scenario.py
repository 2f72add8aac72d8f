"""Scenarios as data: a YAML file describes one simulated world (docs/scenarios.md).

A scenario holds static obstacles (shapes, or a Moving AI map), moving obstacles, the
robot's start and goal, the robot's body and wheels, the LiDAR, a time limit, and
free-form per-service parameter overrides (``stack``) that the simulator passes on
untouched. Parsing happens once, here, into frozen dataclasses; every bad value raises
``ScenarioError`` with the dotted path of the field (``lidar.beams: must be a positive
integer, got -3``).

Pure module: imports numpy, yaml and the Moving AI reader only.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import yaml

from antnav.services.sim.movingai import MapFormatError, MovingAIMap, cell_to_world, read_map, read_scen

SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"

# Sane limits: a value past them is a typo or a bomb, not a robot (one scan of 2,000,000 beams
# takes the ray caster seconds; a month-long time limit never ends a run).
MAX_BEAMS = 20_000
MAX_LIDAR_RATE_HZ = 100.0
MAX_RANGE_M = 200.0
MAX_TIME_LIMIT_S = 24 * 3600.0
MAX_MOVING_OBSTACLES = 500
_SAFE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]*$")  # a scenario name goes into file names


class ScenarioError(ValueError):
    """A scenario file or mapping is invalid; the message starts with the offending field."""


# --------------------------------------------------------------------------- shapes

Point = tuple[float, float]


@dataclass(frozen=True)
class Box:
    """A rectangle of ``size`` (length along its own x, width along its own y), rotated by ``yaw``."""

    center: Point
    size: Point
    yaw: float = 0.0

    def corners(self) -> tuple[Point, ...]:
        """Corners counter-clockwise, world frame."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        hx, hy = self.size[0] / 2.0, self.size[1] / 2.0
        out = []
        for lx, ly in ((hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)):
            out.append((self.center[0] + c * lx - s * ly, self.center[1] + s * lx + c * ly))
        return tuple(out)


@dataclass(frozen=True)
class Polygon:
    """A simple polygon (at least three vertices, either winding, implicitly closed)."""

    points: tuple[Point, ...]


@dataclass(frozen=True)
class Wall:
    """A straight wall from ``start`` to ``end`` with a ``thickness``; a box in disguise."""

    start: Point
    end: Point
    thickness: float

    def as_box(self) -> Box:
        dx, dy = self.end[0] - self.start[0], self.end[1] - self.start[1]
        return Box(
            center=((self.start[0] + self.end[0]) / 2.0, (self.start[1] + self.end[1]) / 2.0),
            size=(math.hypot(dx, dy), self.thickness),
            yaw=math.atan2(dy, dx),
        )


@dataclass(frozen=True)
class Circle:
    center: Point
    radius: float


StaticShape = Box | Polygon | Wall | Circle


@dataclass(frozen=True)
class MovingObstacle:
    """A circle or box that moves along ``waypoints`` at ``speed`` or with a constant ``velocity``.

    Waypoint mode: it starts at ``waypoints[0]``; with ``loop`` true it returns from the
    last waypoint to the first and goes round again, with ``loop`` false it goes back
    and forth along the polyline. Velocity mode: it starts at ``center`` and moves
    with ``velocity`` for ever. Boxes keep their ``yaw`` (no rotation).
    """

    shape: str  # "circle" or "box"
    radius: float = 0.0  # circle
    size: Point = (0.0, 0.0)  # box
    yaw: float = 0.0  # box
    waypoints: tuple[Point, ...] = ()
    speed: float = 0.0
    loop: bool = True
    center: Point | None = None
    velocity: Point | None = None

    def position(self, t: float) -> Point:
        """Centre at simulated time ``t`` seconds."""
        if self.velocity is not None:
            assert self.center is not None
            return (self.center[0] + self.velocity[0] * t, self.center[1] + self.velocity[1] * t)
        pts = list(self.waypoints)
        if self.loop:
            pts.append(pts[0])
        seg = [math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(pts[:-1], pts[1:])]
        total = sum(seg)
        if total <= 0.0 or self.speed <= 0.0:
            return pts[0]
        s = self.speed * max(t, 0.0)
        if self.loop:
            s = math.fmod(s, total)
        else:
            s = math.fmod(s, 2.0 * total)
            if s > total:  # on the way back
                s = 2.0 * total - s
        for (a, b), length in zip(zip(pts[:-1], pts[1:]), seg):
            if s <= length and length > 0.0:
                f = s / length
                return (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]))
            s -= length
        return pts[-1]

    def shape_at(self, t: float) -> Circle | Box:
        p = self.position(t)
        if self.shape == "circle":
            return Circle(center=p, radius=self.radius)
        return Box(center=p, size=self.size, yaw=self.yaw)


# --------------------------------------------------------------------------- parameters


@dataclass(frozen=True)
class RobotParams:
    """The differential-drive body. Defaults are the paper's robot.

    radius 0.203 m and 125 mm wheels (radius 0.0625 m) are from the paper; the
    wheel base 0.35 m, 1024 ticks per revolution, omega_max 2 rad/s and a_max
    1 m/s^2 are assumptions (the paper does not give them). ``slip`` is the mean
    fraction of wheel rim speed lost to the ground, drawn per wheel and per step
    uniformly on an interval centred on it; ``encoder_noise`` is the standard
    deviation of the Gaussian noise, in ticks, added to each wheel's tick count per step.
    """

    radius: float = 0.203
    wheel_base: float = 0.35
    wheel_radius: float = 0.0625
    ticks_per_rev: int = 1024
    v_max: float = 0.8
    omega_max: float = 2.0
    a_max: float = 1.0
    slip: float = 0.0
    encoder_noise: float = 0.0

    def __post_init__(self):
        for name in ("radius", "wheel_base", "wheel_radius", "v_max", "omega_max", "a_max"):
            _check_positive(f"robot.{name}", getattr(self, name))
        _check_positive_int("robot.ticks_per_rev", self.ticks_per_rev)
        _check_fraction("robot.slip", self.slip)
        _check_nonnegative("robot.encoder_noise", self.encoder_noise)


@dataclass(frozen=True)
class LidarParams:
    """The ray-cast LiDAR, mounted at the robot's centre. Defaults: 720 beams over 360 degrees.

    Beam ``i`` points at ``angle_min + i * angle_increment`` counter-clockwise from the
    robot's +x (docs/conventions.md). A full circle (fov 360) has no duplicated beam:
    increment = 2 pi / beams starting at -pi; a partial fan spans -fov/2 .. +fov/2
    inclusive.
    """

    beams: int = 720
    fov_deg: float = 360.0
    range_min: float = 0.15
    range_max: float = 8.0
    rate_hz: float = 10.0
    noise_std: float = 0.0
    dropout: float = 0.0

    def __post_init__(self):
        _check_positive_int("lidar.beams", self.beams)
        if self.beams > MAX_BEAMS:
            raise ScenarioError(f"lidar.beams: {self.beams} is over the limit of {MAX_BEAMS}")
        if not (0.0 < self.fov_deg <= 360.0):
            raise ScenarioError(f"lidar.fov_deg: must be in (0, 360], got {self.fov_deg!r}")
        _check_nonnegative("lidar.range_min", self.range_min)
        _check_positive("lidar.range_max", self.range_max)
        if self.range_max <= self.range_min:
            raise ScenarioError(
                f"lidar.range_max: must exceed range_min ({self.range_min}), got {self.range_max!r}"
            )
        _check_positive("lidar.rate_hz", self.rate_hz)
        if self.rate_hz > MAX_LIDAR_RATE_HZ:
            raise ScenarioError(f"lidar.rate_hz: {self.rate_hz} is over the limit of {MAX_LIDAR_RATE_HZ}")
        if self.range_max > MAX_RANGE_M:
            raise ScenarioError(f"lidar.range_max: {self.range_max} m is over the limit of {MAX_RANGE_M} m")
        _check_nonnegative("lidar.noise_std", self.noise_std)
        _check_fraction("lidar.dropout", self.dropout)

    @property
    def full_circle(self) -> bool:
        return self.fov_deg >= 360.0

    @property
    def angle_increment(self) -> float:
        fov = math.radians(self.fov_deg)
        if self.full_circle:
            return fov / self.beams
        return fov / (self.beams - 1) if self.beams > 1 else 0.0

    @property
    def angle_min(self) -> float:
        return -math.pi if self.full_circle else -math.radians(self.fov_deg) / 2.0

    @property
    def angle_max(self) -> float:
        return self.angle_min + (self.beams - 1) * self.angle_increment


@dataclass(frozen=True)
class Pose:
    x: float
    y: float
    yaw: float = 0.0


@dataclass(frozen=True)
class Goal:
    x: float
    y: float
    tolerance: float = 0.3

    def __post_init__(self):
        _check_positive("goal.tolerance", self.tolerance)


@dataclass(frozen=True)
class MapSpec:
    """A Moving AI map as the static world; paths resolved against the scenario file's folder."""

    movingai: Path
    cell_size: float
    grid: MovingAIMap
    scen: Path | None = None
    entry: int | None = None


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    start: Pose
    goal: Goal
    obstacles: tuple[StaticShape, ...] = ()
    map: MapSpec | None = None
    moving_obstacles: tuple[MovingObstacle, ...] = ()
    robot: RobotParams = field(default_factory=RobotParams)
    lidar: LidarParams = field(default_factory=LidarParams)
    time_limit_s: float = 120.0
    stack: Mapping[str, Any] = field(default_factory=dict)
    source: Path | None = None  # the file it came from, if any


# --------------------------------------------------------------------------- parsing helpers


def _check_positive(where: str, value) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise ScenarioError(f"{where}: must be a positive number, got {value!r}")


def _check_positive_int(where: str, value) -> None:
    if not isinstance(value, int) or isinstance(value, bool) or value <= 0:
        raise ScenarioError(f"{where}: must be a positive integer, got {value!r}")


def _check_nonnegative(where: str, value) -> None:
    if not (math.isfinite(value) and value >= 0.0):
        raise ScenarioError(f"{where}: must be >= 0, got {value!r}")


def _check_fraction(where: str, value) -> None:
    if not 0.0 <= value <= 1.0:
        raise ScenarioError(f"{where}: must be in [0, 1], got {value!r}")


def _number(where: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScenarioError(f"{where}: must be a finite number, got {value!r}")
    return float(value)


def _positive(where: str, value) -> float:
    _check_positive(where, value)
    return float(value)


def _point(where: str, value) -> Point:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ScenarioError(f"{where}: must be a pair [x, y], got {value!r}")
    return (_number(f"{where}[0]", value[0]), _number(f"{where}[1]", value[1]))


def _mapping(where: str, value, allowed: set[str], required: set[str] = frozenset()) -> dict:
    if not isinstance(value, Mapping):
        raise ScenarioError(f"{where}: must be a mapping, got {type(value).__name__}")
    for key in value:
        if key not in allowed:
            raise ScenarioError(f"{where}.{key}: unknown field (allowed: {', '.join(sorted(allowed))})")
    for key in sorted(required):
        if key not in value:
            raise ScenarioError(f"{where}.{key}: required field missing")
    return dict(value)


def _int(where: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ScenarioError(f"{where}: must be an integer, got {value!r}")
    return value


def _params(cls, where: str, value):
    """Build RobotParams/LidarParams from a mapping, naming unknown fields and bad types."""
    names = set(cls.__dataclass_fields__)
    raw = _mapping(where, value if value is not None else {}, names)
    kwargs = {}
    for key, v in raw.items():
        default = cls.__dataclass_fields__[key].default
        if isinstance(default, int) and not isinstance(default, bool):
            if isinstance(v, bool) or not isinstance(v, int):
                raise ScenarioError(f"{where}.{key}: must be a positive integer, got {v!r}")
            kwargs[key] = v
        else:
            kwargs[key] = _number(f"{where}.{key}", v)
    # The dataclasses validate ranges themselves and name their fields "robot.*" / "lidar.*".
    return cls(**kwargs)


def _static(where: str, value) -> StaticShape:
    if not isinstance(value, Mapping) or "type" not in value:
        raise ScenarioError(f"{where}.type: required field missing (box, polygon, wall or circle)")
    kind = value["type"]
    if kind == "box":
        d = _mapping(where, value, {"type", "center", "size", "yaw"}, {"center", "size"})
        size = _point(f"{where}.size", d["size"])
        if size[0] <= 0 or size[1] <= 0:
            raise ScenarioError(f"{where}.size: both sides must be positive, got {list(size)}")
        return Box(_point(f"{where}.center", d["center"]), size, _number(f"{where}.yaw", d.get("yaw", 0.0)))
    if kind == "polygon":
        d = _mapping(where, value, {"type", "points"}, {"points"})
        pts = d["points"]
        if not isinstance(pts, (list, tuple)) or len(pts) < 3:
            raise ScenarioError(f"{where}.points: needs at least 3 points, got {pts!r}")
        return Polygon(tuple(_point(f"{where}.points[{i}]", p) for i, p in enumerate(pts)))
    if kind == "wall":
        d = _mapping(where, value, {"type", "from", "to", "thickness"}, {"from", "to"})
        a, b = _point(f"{where}.from", d["from"]), _point(f"{where}.to", d["to"])
        if a == b:
            raise ScenarioError(f"{where}.to: must differ from 'from'")
        return Wall(a, b, _positive(f"{where}.thickness", d.get("thickness", 0.1)))
    if kind == "circle":
        d = _mapping(where, value, {"type", "center", "radius"}, {"center", "radius"})
        return Circle(_point(f"{where}.center", d["center"]), _positive(f"{where}.radius", d["radius"]))
    raise ScenarioError(f"{where}.type: must be box, polygon, wall or circle, got {kind!r}")


def _moving(where: str, value) -> MovingObstacle:
    d = _mapping(
        where, value,
        {"shape", "radius", "size", "yaw", "waypoints", "speed", "loop", "center", "velocity"},
        {"shape"},
    )
    shape = d["shape"]
    kw: dict[str, Any] = {"shape": shape}
    if shape == "circle":
        if "size" in d or "yaw" in d:
            raise ScenarioError(f"{where}.size: a circle takes 'radius', not 'size'/'yaw'")
        kw["radius"] = _positive(f"{where}.radius", d.get("radius"))
    elif shape == "box":
        if "radius" in d:
            raise ScenarioError(f"{where}.radius: a box takes 'size' (and 'yaw'), not 'radius'")
        size = _point(f"{where}.size", d.get("size"))
        if size[0] <= 0 or size[1] <= 0:
            raise ScenarioError(f"{where}.size: both sides must be positive, got {list(size)}")
        kw["size"] = size
        kw["yaw"] = _number(f"{where}.yaw", d.get("yaw", 0.0))
    else:
        raise ScenarioError(f"{where}.shape: must be circle or box, got {shape!r}")
    has_wp, has_vel = "waypoints" in d, "velocity" in d
    if has_wp == has_vel:
        raise ScenarioError(f"{where}: give either 'waypoints' (with 'speed') or 'velocity' (with 'center')")
    if has_wp:
        wps = d["waypoints"]
        if not isinstance(wps, (list, tuple)) or len(wps) < 1:
            raise ScenarioError(f"{where}.waypoints: must be a list of [x, y] points, got {wps!r}")
        kw["waypoints"] = tuple(_point(f"{where}.waypoints[{i}]", p) for i, p in enumerate(wps))
        if "center" in d:
            raise ScenarioError(f"{where}.center: not used with waypoints (it starts at waypoints[0])")
        speed = d.get("speed")
        if speed is None:
            raise ScenarioError(f"{where}.speed: required with waypoints")
        kw["speed"] = _number(f"{where}.speed", speed)
        if kw["speed"] < 0:
            raise ScenarioError(f"{where}.speed: must be >= 0, got {speed!r}")
        loop = d.get("loop", True)
        if not isinstance(loop, bool):
            raise ScenarioError(f"{where}.loop: must be true or false, got {loop!r}")
        kw["loop"] = loop
    else:
        for key in ("speed", "loop"):
            if key in d:
                raise ScenarioError(f"{where}.{key}: only used with waypoints")
        if "center" not in d:
            raise ScenarioError(f"{where}.center: required with velocity")
        kw["center"] = _point(f"{where}.center", d["center"])
        kw["velocity"] = _point(f"{where}.velocity", d["velocity"])
    return MovingObstacle(**kw)


def _resolve(base: Path | None, where: str, value) -> Path:
    if not isinstance(value, str) or not value:
        raise ScenarioError(f"{where}: must be a file name, got {value!r}")
    p = Path(value)
    if not p.is_absolute():
        p = (base or Path.cwd()) / p
    if not p.is_file():
        raise ScenarioError(f"{where}: file not found: {p}")
    return p


def _map(where: str, value, base: Path | None):
    d = _mapping(where, value, {"movingai", "cell_size", "scen", "entry"}, {"movingai", "cell_size"})
    path = _resolve(base, f"{where}.movingai", d["movingai"])
    cell = _positive(f"{where}.cell_size", d["cell_size"])
    try:
        grid = read_map(path)
    except MapFormatError as exc:
        raise ScenarioError(f"{where}.movingai: {exc}") from None
    scen_path, entry, scen_entry = None, None, None
    if "scen" in d:
        scen_path = _resolve(base, f"{where}.scen", d["scen"])
        entry = _int(f"{where}.entry", d.get("entry", 0))
        try:
            entries = read_scen(scen_path)
        except MapFormatError as exc:
            raise ScenarioError(f"{where}.scen: {exc}") from None
        if not 0 <= entry < len(entries):
            raise ScenarioError(f"{where}.entry: must be in 0..{len(entries) - 1}, got {entry}")
        scen_entry = entries[entry]
        if (scen_entry.width, scen_entry.height) != (grid.width, grid.height):
            raise ScenarioError(
                f"{where}.scen: entry {entry} is for a {scen_entry.width}x{scen_entry.height} map, "
                f"the map is {grid.width}x{grid.height}"
            )
    elif "entry" in d:
        raise ScenarioError(f"{where}.entry: only used with 'scen'")
    return MapSpec(path, cell, grid, scen_path, entry), scen_entry


TOP_FIELDS = {
    "name", "description", "obstacles", "map", "moving_obstacles", "start", "goal",
    "robot", "lidar", "time_limit_s", "stack",
}


def scenario_from_dict(data: Mapping[str, Any], base_dir: Path | None = None,
                       source: Path | None = None) -> Scenario:
    """Validate a parsed scenario mapping; relative file names resolve against ``base_dir``."""
    d = _mapping("scenario", data, TOP_FIELDS, {"name"})
    name = d["name"]
    if not isinstance(name, str) or not _SAFE_NAME.match(name):
        raise ScenarioError(f"name: {name!r} is not a plain name (letters, digits, '_', '-', '.'; it names "
                            f"the run's files)")
    description = d.get("description", "")
    if not isinstance(description, str):
        raise ScenarioError(f"description: must be a string, got {description!r}")

    raw_obs = d.get("obstacles") or []
    if not isinstance(raw_obs, list):
        raise ScenarioError("obstacles: must be a list")
    obstacles = tuple(_static(f"obstacles[{i}]", o) for i, o in enumerate(raw_obs))

    map_spec, scen_entry = (None, None)
    if d.get("map") is not None:
        map_spec, scen_entry = _map("map", d["map"], base_dir)

    raw_mov = d.get("moving_obstacles") or []
    if not isinstance(raw_mov, list):
        raise ScenarioError("moving_obstacles: must be a list")
    if len(raw_mov) > MAX_MOVING_OBSTACLES:
        raise ScenarioError(f"moving_obstacles: {len(raw_mov)} is over the limit of {MAX_MOVING_OBSTACLES}")
    moving = tuple(_moving(f"moving_obstacles[{i}]", o) for i, o in enumerate(raw_mov))

    # Start and goal: from the scen entry when there is one (YAML may still give yaw / tolerance).
    raw_start = d.get("start")
    raw_goal = d.get("goal")
    if scen_entry is not None:
        assert map_spec is not None
        s = _mapping("start", raw_start or {}, {"yaw"})
        g = _mapping("goal", raw_goal or {}, {"tolerance"})
        h, cs = map_spec.grid.height, map_spec.cell_size
        sx, sy = cell_to_world(scen_entry.start_x, scen_entry.start_y, cs, h)
        gx, gy = cell_to_world(scen_entry.goal_x, scen_entry.goal_y, cs, h)
        default_yaw = math.atan2(gy - sy, gx - sx)
        start = Pose(sx, sy, _number("start.yaw", s.get("yaw", default_yaw)))
        goal = Goal(gx, gy, _number("goal.tolerance", g.get("tolerance", min(0.3, cs / 2.0))))
    else:
        if raw_start is None:
            raise ScenarioError("start: required field missing")
        if raw_goal is None:
            raise ScenarioError("goal: required field missing")
        s = _mapping("start", raw_start, {"x", "y", "yaw"}, {"x", "y"})
        g = _mapping("goal", raw_goal, {"x", "y", "tolerance"}, {"x", "y"})
        start = Pose(_number("start.x", s["x"]), _number("start.y", s["y"]), _number("start.yaw", s.get("yaw", 0.0)))
        goal = Goal(_number("goal.x", g["x"]), _number("goal.y", g["y"]),
                    _number("goal.tolerance", g.get("tolerance", 0.3)))

    robot = _params(RobotParams, "robot", d.get("robot"))
    lidar = _params(LidarParams, "lidar", d.get("lidar"))
    time_limit = _positive("time_limit_s", d.get("time_limit_s", 120.0))
    if time_limit > MAX_TIME_LIMIT_S:
        raise ScenarioError(f"time_limit_s: {time_limit} is over the limit of {MAX_TIME_LIMIT_S:.0f} s")
    stack = d.get("stack") or {}
    if not isinstance(stack, Mapping):
        raise ScenarioError(f"stack: must be a mapping of service name to parameters, got {type(stack).__name__}")
    for key, v in stack.items():
        if not isinstance(v, Mapping):
            raise ScenarioError(f"stack.{key}: must be a mapping of parameters, got {v!r}")

    return Scenario(
        name=name, description=description, start=start, goal=goal, obstacles=obstacles,
        map=map_spec, moving_obstacles=moving, robot=robot, lidar=lidar, time_limit_s=time_limit,
        stack=dict(stack), source=source,
    )


def list_scenarios() -> list[str]:
    """Names of the scenarios shipped in ``services/sim/scenarios/``."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml"))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a shipped scenario by bare name (``"corridor"``) or any YAML file by path."""
    text = str(name_or_path)
    is_name = "/" not in text and "\\" not in text and not text.endswith((".yaml", ".yml"))
    path = SCENARIO_DIR / f"{text}.yaml" if is_name else Path(text)
    if not path.is_file():
        if is_name:
            raise ScenarioError(f"scenario {text!r}: no such shipped scenario (have: {', '.join(list_scenarios())})")
        raise ScenarioError(f"scenario file not found: {path}")
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{path}: not valid YAML: {exc}") from None
    if not isinstance(data, Mapping):
        raise ScenarioError(f"{path}: the top level must be a mapping")
    return scenario_from_dict(data, base_dir=path.resolve().parent, source=path.resolve())


def scenario_from_movingai(map_path: str | Path, scen_path: str | Path, entry: int,
                           cell_size: float, **overrides) -> Scenario:
    """A scenario straight from a Moving AI map and one of its ``.scen`` entries.

    ``overrides`` are further top-level scenario fields (``robot``, ``lidar``,
    ``time_limit_s``, ``stack``, ...) as plain mappings.
    """
    map_path = Path(map_path).resolve()
    data = {
        "name": f"{map_path.stem}-{entry}",
        "description": f"Moving AI map {map_path.name}, entry {entry} of {Path(scen_path).name}",
        "map": {"movingai": str(map_path), "cell_size": cell_size,
                "scen": str(Path(scen_path).resolve()), "entry": entry},
        **overrides,
    }
    return scenario_from_dict(data, base_dir=map_path.parent)
