"""What a viewer may publish through the bridge: goals on one topic, and nothing else.

A client of the Foxglove WebSocket protocol advertises a channel (topic, encoding, schema name)
and then sends messages on it. The bridge accepts exactly one topic, `GOAL_TOPIC`, in JSON, with
one of the `GOAL_SCHEMAS`:

- ``foxglove.PoseInFrame``: ``{"frame_id": "odom", "pose": {"position": {"x": .., "y": ..}, ...}}``;
- ``antnav.Goal``: the JSON form of antnav's Goal, ``{"x": .., "y": .., "tolerance": ..}`` (tolerance
  optional);
- ``geometry_msgs/PoseStamped`` (or ``geometry_msgs/msg/PoseStamped``): what Foxglove's 3D panel
  publishes with its pose tool, ``{"header": {"frame_id": ..}, "pose": {"position": ..}}``.

A pose in ``odom`` (or with no frame) is taken as is; one in ``base_link`` is relative to the robot
and placed with the newest odometry; any other frame is refused. Everything refused raises
`GoalRefused` with a reason the bridge counts and reports to the viewer. Pure module.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass

GOAL_TOPIC = "/set_goal"
GOAL_SCHEMAS = ("foxglove.PoseInFrame", "antnav.Goal", "geometry_msgs/PoseStamped", "geometry_msgs/msg/PoseStamped")
GOAL_ENCODING = "json"
ODOM_FRAMES = ("", "odom")
ROBOT_FRAMES = ("base_link",)


class GoalRefused(ValueError):
    """A client publication that does not become a goal. `kind`: channel (wrong topic, encoding or
    schema) or content (unreadable, missing or non-finite numbers, unknown frame)."""

    def __init__(self, kind: str, detail: str):
        super().__init__(detail)
        self.kind = kind


@dataclass(frozen=True)
class GoalRequest:
    x: float
    y: float
    tolerance: float


def check_channel(topic: str, encoding: str, schema_name: str) -> None:
    """Raise GoalRefused unless a client channel may carry goals."""
    if topic != GOAL_TOPIC:
        raise GoalRefused("channel", f"topic {topic!r} cannot be published through the bridge; only {GOAL_TOPIC}")
    if encoding != GOAL_ENCODING:
        raise GoalRefused("channel", f"{GOAL_TOPIC} takes {GOAL_ENCODING} messages, not {encoding!r}")
    if schema_name not in GOAL_SCHEMAS:
        raise GoalRefused("channel", f"{GOAL_TOPIC} takes {', '.join(GOAL_SCHEMAS)}, not {schema_name!r}")


def _number(obj, *path: str) -> float:
    value = obj
    for key in path:
        if not isinstance(value, dict) or key not in value:
            raise GoalRefused("content", f"missing {'.'.join(path)}")
        value = value[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise GoalRefused("content", f"{'.'.join(path)} must be a finite number, got {value!r}")
    return float(value)


def parse_goal(schema_name: str, data: bytes, robot_pose: tuple[float, float, float] | None,
               default_tolerance: float) -> GoalRequest:
    """The goal in the odom frame that a client message asks for (`robot_pose`: the newest odometry
    (x, y, yaw), for goals given relative to the robot)."""
    try:
        obj = json.loads(bytes(data))
    except (ValueError, UnicodeDecodeError) as exc:
        raise GoalRefused("content", f"not JSON: {exc}") from None
    if not isinstance(obj, dict):
        raise GoalRefused("content", "a goal must be a JSON object")
    if schema_name == "antnav.Goal":
        x, y, frame = _number(obj, "x"), _number(obj, "y"), ""
        tolerance = _number(obj, "tolerance") if "tolerance" in obj else default_tolerance
    else:
        if schema_name == "foxglove.PoseInFrame":
            frame = obj.get("frame_id", "")
        else:
            frame = (obj.get("header") or {}).get("frame_id", "") if isinstance(obj.get("header"), dict) else ""
        x, y = _number(obj, "pose", "position", "x"), _number(obj, "pose", "position", "y")
        tolerance = default_tolerance
    if not tolerance > 0:
        raise GoalRefused("content", f"tolerance must be > 0, got {tolerance}")
    if not isinstance(frame, str):
        raise GoalRefused("content", f"frame_id must be a string, got {frame!r}")
    frame = frame.lstrip("/")
    if frame in ODOM_FRAMES:
        return GoalRequest(x, y, tolerance)
    if frame in ROBOT_FRAMES:
        if robot_pose is None:
            raise GoalRefused("content", f"a goal in {frame} needs the robot's pose, and no odometry has arrived")
        rx, ry, ryaw = robot_pose
        c, s = math.cos(ryaw), math.sin(ryaw)
        return GoalRequest(rx + c * x - s * y, ry + s * x + c * y, tolerance)
    raise GoalRefused("content", f"frame {frame!r} is not one of odom, base_link")
