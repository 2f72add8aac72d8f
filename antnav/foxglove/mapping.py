"""antnav message -> Foxglove: one table of pure functions (docs/foxglove.md has the table and its reasons).

`ROUTES` maps an antnav type name to the Foxglove outputs of one message of that type. Each
`Route` names a Foxglove topic (``{topic}`` stands for the antnav topic, e.g. ``scan`` or
``sim/scan``), a schema, a message encoding, and a pure function message -> payload bytes. The
live bridge and the export both go through `routes_for`, so a viewer sees the same channels live
and in a recording.

- Well-known Foxglove schemas (protobuf, built and encoded by foxglove-sdk) where one fits:
  Scan -> foxglove.LaserScan, Grid and Map -> foxglove.Grid, Odometry -> foxglove.FrameTransforms
  (odom -> base_link, and the fixed base_link -> laser) and foxglove.PoseInFrame, Path / SubGoal /
  Goal -> foxglove.SceneUpdate, Event -> foxglove.Log, SimState -> foxglove.PoseInFrame (ground truth).
- Every type, in addition, as JSON with a JSON Schema on ``/antnav/{topic}``, so that every field
  can be plotted. JSON cannot carry NaN or +-inf: they are written as null (msgspec's JSON encoder
  does so, as serde_json behind foxglove-sdk's own JSON encoding does), and each such field's
  schema says so.

No transport and no file here: numpy and foxglove-sdk's message classes only.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any, Callable

import msgspec
import numpy as np
from foxglove import messages as fm

from antnav.messages import ALL_TYPES, BY_TOPIC, Message, Scan, WheelTicks
from antnav.services.common.grid import EXPANDED, FREE, OCCUPIED, UNKNOWN

ODOM_FRAME = "odom"  # the odometry frame: the frame of poses, grids, paths and goals
BASE_FRAME = "base_link"  # the robot's body: +x forward, +y left (docs/conventions.md)
LASER_FRAME = "laser"  # the LiDAR; antnav takes its readings at the robot's centre (Eq. 1)
JSON_PREFIX = "/antnav/"


@dataclass(frozen=True)
class SchemaSpec:
    """A schema as MCAP and the Foxglove WebSocket protocol both carry it."""

    name: str
    encoding: str  # "protobuf" (a FileDescriptorSet) or "jsonschema"
    data: bytes


@dataclass(frozen=True)
class Route:
    """One Foxglove output of an antnav message."""

    topic: str  # Foxglove topic; "{topic}" is replaced by the antnav topic
    schema: SchemaSpec
    encoding: str  # message encoding: "protobuf" or "json"
    convert: Callable[[Any], bytes]

    def topic_for(self, antnav_topic: str) -> str:
        return self.topic.replace("{topic}", antnav_topic)


def _well_known(cls) -> SchemaSpec:
    s = cls.get_schema()
    return SchemaSpec(name=s.name, encoding=s.encoding, data=bytes(s.data))


# ------------------------------------------------------------------------------ small builders
def timestamp(stamp_ns: int) -> fm.Timestamp:
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    return fm.Timestamp(sec=sec, nsec=nsec)


def yaw_quaternion(yaw: float) -> fm.Quaternion:
    return fm.Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0))


IDENTITY = fm.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)


def planar_pose(x: float, y: float, yaw: float = 0.0, z: float = 0.0) -> fm.Pose:
    return fm.Pose(position=fm.Vector3(x=float(x), y=float(y), z=z), orientation=yaw_quaternion(float(yaw)))


def color(r: float, g: float, b: float, a: float = 1.0) -> fm.Color:
    return fm.Color(r=r, g=g, b=b, a=a)


def _meta(**values) -> list:
    return [fm.KeyValuePair(key=k, value=str(v)) for k, v in values.items()]


# ------------------------------------------------------------------------------ Scan
def laser_scan(scan) -> bytes:
    """Scan -> foxglove.LaserScan in the scan's frame. Beam i of antnav is at angle_min + i * increment;
    Foxglove spaces the ranges evenly from start_angle to end_angle inclusive, so end_angle is the
    angle of the last beam. Ranges go as they are: inf (no return) and NaN (invalid) are doubles in
    protobuf, and the viewer draws no point for either."""
    n = int(scan.ranges.shape[0])
    end = scan.angle_min + max(n - 1, 0) * scan.angle_increment
    return fm.LaserScan(
        timestamp=timestamp(scan.stamp), frame_id=scan.frame or LASER_FRAME,
        pose=fm.Pose(position=fm.Vector3(x=0.0, y=0.0, z=0.0), orientation=IDENTITY),
        start_angle=float(scan.angle_min), end_angle=float(end),
        ranges=scan.ranges.astype(np.float64).tolist(), intensities=scan.intensities.astype(np.float64).tolist(),
    ).encode()


# ------------------------------------------------------------------------------ Grid (and the map memory)
# How the viewer shows the cell codes (services/common/grid.py): each cell carries the code itself
# (field "code", int8, for colouring by value or reading in a table) and a fixed colour (fields
# red, green, blue, alpha) for the 3D panel's "RGBA (separate fields)" colour mode.
GRID_PALETTE = {
    FREE: (235, 235, 235, 40),  # faint, so the grid's extent shows without hiding the scan
    OCCUPIED: (20, 20, 20, 255),  # black
    EXPANDED: (255, 140, 0, 150),  # orange: the safety margin around obstacles
    UNKNOWN: (110, 110, 170, 90),  # blue-grey: not seen
}
_OTHER_CODE = (255, 0, 255, 255)  # magenta: a code the palette does not know
_PALETTE = np.array([GRID_PALETTE.get(c - 256 if c > 127 else c, _OTHER_CODE) for c in range(256)], np.uint8)
GRID_CELL_FIELDS = ("code", "red", "green", "blue", "alpha")
GRID_CELL_STRIDE = len(GRID_CELL_FIELDS)
_GRID_FIELDS = [fm.PackedElementField(name=name, offset=i, type=fm.PackedElementFieldNumericType.Int8 if i == 0
                                      else fm.PackedElementFieldNumericType.Uint8)
                for i, name in enumerate(GRID_CELL_FIELDS)]


def occupancy_grid(grid) -> bytes:
    """A message with int8 code `cells[row, col]` (col along +x, row along +y, cell (r, c) centred at
    origin + (c, r) * resolution) -> foxglove.Grid in the odom frame. Foxglove's grid starts at the
    corner of cell (0, 0) and is row-major with rows along +y, as antnav's."""
    return _grid_message(grid.stamp, grid.cells, float(grid.resolution), grid.origin_x, grid.origin_y)


def map_grid(msg) -> bytes:
    """Map (the mapper's memory) -> foxglove.Grid in the odom frame: its known part, `cells`, which
    starts at window cell (row0, col0), centred at origin + (col0, row0) * resolution; the rest of the
    window is unknown and not sent."""
    res = float(msg.resolution)
    return _grid_message(msg.stamp, msg.cells, res, msg.origin_x + msg.col0 * res, msg.origin_y + msg.row0 * res)


def _grid_message(stamp: int, cells, res: float, origin_x: float, origin_y: float) -> bytes:
    cells = np.ascontiguousarray(cells, dtype=np.int8)
    rows, cols = cells.shape
    packed = np.empty((rows, cols, GRID_CELL_STRIDE), np.uint8)
    codes = cells.view(np.uint8)
    packed[..., 0] = codes
    packed[..., 1:] = _PALETTE[codes]
    return fm.Grid(
        timestamp=timestamp(stamp), frame_id=ODOM_FRAME,
        pose=fm.Pose(position=fm.Vector3(x=origin_x - res / 2.0, y=origin_y - res / 2.0, z=0.0),
                     orientation=IDENTITY),
        column_count=cols, cell_size=fm.Vector2(x=res, y=res), row_stride=cols * GRID_CELL_STRIDE,
        cell_stride=GRID_CELL_STRIDE, fields=_GRID_FIELDS, data=packed.tobytes(),
    ).encode()


# ------------------------------------------------------------------------------ Odometry and ground truth
def transforms(odom) -> bytes:
    """Odometry -> foxglove.FrameTransforms: odom -> base_link (the pose) and base_link -> laser (fixed,
    identity: the scan is taken at the robot's centre), sent together so any moment has both."""
    ts = timestamp(odom.stamp)
    return fm.FrameTransforms(transforms=[
        fm.FrameTransform(timestamp=ts, parent_frame_id=ODOM_FRAME, child_frame_id=BASE_FRAME,
                          translation=fm.Vector3(x=odom.x, y=odom.y, z=0.0), rotation=yaw_quaternion(odom.yaw)),
        fm.FrameTransform(timestamp=ts, parent_frame_id=BASE_FRAME, child_frame_id=LASER_FRAME,
                          translation=fm.Vector3(x=0.0, y=0.0, z=0.0), rotation=IDENTITY),
    ]).encode()


def pose_in_odom(msg) -> bytes:
    """Any message with x, y, yaw in the odom frame (Odometry, SimState) -> foxglove.PoseInFrame."""
    return fm.PoseInFrame(timestamp=timestamp(msg.stamp), frame_id=ODOM_FRAME,
                          pose=planar_pose(msg.x, msg.y, msg.yaw)).encode()


# ------------------------------------------------------------------------------ Path, SubGoal, Goal
PATH_COLOR = (0.1, 0.8, 0.2, 1.0)
SUBGOAL_COLOR = (1.0, 0.55, 0.0, 0.9)
GOAL_COLOR = (0.2, 0.4, 1.0, 0.35)
_Z = 0.02  # a little above the grid, so lines and markers are not hidden in it


def _entity(msg, entity_id: str, **primitives) -> bytes:
    return fm.SceneUpdate(entities=[fm.SceneEntity(timestamp=timestamp(msg.stamp), frame_id=ODOM_FRAME,
                                                   id=entity_id, **primitives)]).encode()


def path_scene(path) -> bytes:
    """Path -> foxglove.SceneUpdate: entity "path", a line strip through the waypoints; a path that is not
    ok replaces it with no primitives (the status in metadata)."""
    xy = path.waypoints.astype(np.float64).tolist()
    lines = []
    if xy:
        lines = [fm.LinePrimitive(type=fm.LinePrimitiveLineType.LineStrip, thickness=0.03,
                                  points=[fm.Point3(x=x, y=y, z=_Z) for x, y in xy], color=color(*PATH_COLOR))]
    meta = _meta(planner=path.planner, status=path.status, length_m=f"{path.length:.3f}", corners=path.corners,
                 plan_time_us=path.plan_time_us, reason=path.reason)
    return _entity(path, "path", lines=lines, metadata=meta)


def subgoal_scene(sub) -> bytes:
    """SubGoal -> foxglove.SceneUpdate: entity "subgoal", a sphere at the chosen cell when there is one."""
    spheres = []
    if sub.status == "ok":
        spheres = [fm.SpherePrimitive(pose=planar_pose(sub.x, sub.y, z=_Z), size=fm.Vector3(x=0.15, y=0.15, z=0.15),
                                      color=color(*SUBGOAL_COLOR))]
    meta = _meta(status=sub.status, is_goal=sub.is_goal, row=sub.row, col=sub.col, reason=sub.reason)
    return _entity(sub, "subgoal", spheres=spheres, metadata=meta)


def goal_scene(goal) -> bytes:
    """Goal -> foxglove.SceneUpdate: entity "goal", a flat disc of the goal's tolerance and a label."""
    disc = fm.CylinderPrimitive(pose=planar_pose(goal.x, goal.y, z=0.01),
                                size=fm.Vector3(x=2 * goal.tolerance, y=2 * goal.tolerance, z=0.02),
                                bottom_scale=1.0, top_scale=1.0, color=color(*GOAL_COLOR))
    label = fm.TextPrimitive(pose=planar_pose(goal.x, goal.y, z=0.3), billboard=True, font_size=14.0,
                             scale_invariant=True, color=color(1.0, 1.0, 1.0, 1.0), text=f"goal {goal.goal_id}")
    return _entity(goal, "goal", cylinders=[disc], texts=[label],
                   metadata=_meta(goal_id=goal.goal_id, tolerance=goal.tolerance))


# ------------------------------------------------------------------------------ Event
LOG_LEVELS = {"debug": fm.LogLevel.Debug, "info": fm.LogLevel.Info, "warning": fm.LogLevel.Warning,
              "error": fm.LogLevel.Error, "fatal": fm.LogLevel.Fatal}
LOG_VALUE_CHARS = 200  # a long value (the scenario's YAML, a whole map) is cut in the log line


def _short(value) -> str:
    text = str(value)
    return text if len(text) <= LOG_VALUE_CHARS else f"{text[:LOG_VALUE_CHARS]}... ({len(text)} chars)"


def log_line(event) -> bytes:
    """Event -> foxglove.Log: name = the service, message = "kind: text" and the data (long values cut;
    the JSON form on /antnav/event has them whole)."""
    message = f"{event.kind}: {event.text}" if event.text else event.kind
    if event.data:
        message += " " + " ".join(f"{k}={_short(v)}" for k, v in sorted(event.data.items()))
    return fm.Log(timestamp=timestamp(event.stamp), level=LOG_LEVELS.get(event.severity, fm.LogLevel.Unknown),
                  message=message, name=event.source).encode()


# ------------------------------------------------------------------------------ every type as JSON
NULL_NOTE = "NaN and +-inf are written as null"


def _json_property(prop: dict) -> dict:
    """The JSON form of one property of an antnav JSON Schema (messages/codec.py): an array field
    (dtype, shape and raw bytes on the wire) becomes nested JSON arrays of numbers."""
    inner = prop.get("properties") or {}
    if prop.get("type") == "object" and "dtype" in inner:
        dtype = np.dtype(inner["dtype"]["const"])
        ndim = int(inner["shape"]["minItems"])
        kind = {"f": "number", "b": "boolean"}.get(dtype.kind, "integer")
        out: dict = {"type": kind}
        for _ in range(ndim):
            out = {"type": "array", "items": out}
        note = f"; {NULL_NOTE}" if dtype.kind == "f" else ""
        out["description"] = f"{prop.get('description', '')} (shape {ndim}-d, {dtype.name}{note})"
        return out
    out = {k: v for k, v in prop.items() if k in ("type", "description", "minimum", "maximum", "items")}
    if out.get("type") == "number":
        out["description"] = f"{out.get('description', '')} ({NULL_NOTE})"
    if out.get("type") == "object":  # a free-form map (Event.data, Health.msgs_in): keys are not known
        out.setdefault("properties", {})
    return out


def json_form_schema(cls: type[Message]) -> dict:
    """The JSON Schema of `cls`'s JSON form, derived from the type's own JSON Schema."""
    src = cls.json_schema()
    props = {name: _json_property(p) for name, p in src["properties"].items() if not name.startswith("_")}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": src["title"],
        "description": f"{src.get('description', '')} JSON form: arrays as nested lists; {NULL_NOTE}.",
        "type": "object",
        "properties": props,
        "required": [r for r in src.get("required", []) if not r.startswith("_")],
    }


def plain(value):
    """A field value as JSON holds it: an array as nested lists (msgspec writes NaN and +-inf as null)."""
    return value.tolist() if isinstance(value, np.ndarray) else value


_JSON_FIELDS: dict[type, tuple[str, ...]] = {}


def json_fields(cls) -> tuple[str, ...]:
    names = _JSON_FIELDS.get(cls)
    if names is None:
        names = _JSON_FIELDS[cls] = tuple(n for n in cls.json_schema()["properties"] if not n.startswith("_"))
    return names


def json_form(msg) -> dict:
    return {name: plain(getattr(msg, name)) for name in json_fields(type(msg))}


def json_bytes(msg) -> bytes:
    return msgspec.json.encode(json_form(msg))


def json_route(cls: type[Message]) -> Route:
    schema = SchemaSpec(name=f"antnav.{cls.TYPE}", encoding="jsonschema",
                        data=json.dumps(json_form_schema(cls)).encode())
    return Route(JSON_PREFIX + "{topic}", schema, "json", json_bytes)


# ------------------------------------------------------------------------------ the table
LASER_SCAN = _well_known(fm.LaserScan)
GRID = _well_known(fm.Grid)
FRAME_TRANSFORMS = _well_known(fm.FrameTransforms)
POSE_IN_FRAME = _well_known(fm.PoseInFrame)
SCENE_UPDATE = _well_known(fm.SceneUpdate)
LOG = _well_known(fm.Log)

ROUTES: dict[str, tuple[Route, ...]] = {
    "Scan": (Route("/{topic}", LASER_SCAN, "protobuf", laser_scan),),
    "Grid": (Route("/{topic}", GRID, "protobuf", occupancy_grid),),
    "Map": (Route("/{topic}", GRID, "protobuf", map_grid),),
    "Odometry": (Route("/tf", FRAME_TRANSFORMS, "protobuf", transforms),
                 Route("/pose", POSE_IN_FRAME, "protobuf", pose_in_odom)),
    "Path": (Route("/{topic}", SCENE_UPDATE, "protobuf", path_scene),),
    "SubGoal": (Route("/{topic}", SCENE_UPDATE, "protobuf", subgoal_scene),),
    "Goal": (Route("/{topic}", SCENE_UPDATE, "protobuf", goal_scene),),
    "Event": (Route("/log", LOG, "protobuf", log_line),),
    "SimState": (Route("/sim/true_pose", POSE_IN_FRAME, "protobuf", pose_in_odom),),
}

JSON_ROUTES: dict[str, Route] = {cls.TYPE: json_route(cls) for cls in ALL_TYPES}

# The antnav topics and the type each carries: every message type's own topic (Health is a status
# reply, never a topic) and the simulator's raw sensor topics (services/sim/service.py).
TOPICS: dict[str, type[Message]] = {**{t: cls for t, cls in BY_TOPIC.items() if t != "health"},
                                    "sim/scan": Scan, "sim/wheel_ticks": WheelTicks}


def routes_for(type_name: str) -> tuple[Route, ...]:
    """Every Foxglove output of a message of `type_name`: its well-known ones, then its JSON form."""
    json_one = JSON_ROUTES.get(type_name)
    return ROUTES.get(type_name, ()) + ((json_one,) if json_one is not None else ())
