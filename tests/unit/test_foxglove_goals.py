"""What a viewer may publish through the bridge, and the goals it becomes."""
from __future__ import annotations

import json
import math

import pytest

from antnav.foxglove.goals import GOAL_TOPIC, GoalRefused, check_channel, parse_goal


def pose_in_frame(x, y, frame="odom"):
    return json.dumps({"timestamp": {"sec": 0, "nsec": 0}, "frame_id": frame,
                       "pose": {"position": {"x": x, "y": y, "z": 0}, "orientation": {"w": 1}}}).encode()


@pytest.mark.parametrize("schema", ["foxglove.PoseInFrame", "antnav.Goal", "geometry_msgs/PoseStamped"])
def test_the_goal_topic_in_json_is_accepted(schema):
    check_channel(GOAL_TOPIC, "json", schema)


@pytest.mark.parametrize("topic,encoding,schema", [
    ("/cmd_vel", "json", "antnav.CmdVel"),
    ("/goal", "json", "foxglove.PoseInFrame"),  # the server's own goal display, not the goal input
    (GOAL_TOPIC, "protobuf", "foxglove.PoseInFrame"),
    (GOAL_TOPIC, "json", "std_msgs/String"),
])
def test_every_other_client_channel_is_refused(topic, encoding, schema):
    with pytest.raises(GoalRefused) as err:
        check_channel(topic, encoding, schema)
    assert err.value.kind == "channel"


def test_each_form_gives_the_goal_in_the_odom_frame():
    g = parse_goal("foxglove.PoseInFrame", pose_in_frame(1.5, -2), None, 0.2)
    assert (g.x, g.y, g.tolerance) == (1.5, -2.0, 0.2)
    g = parse_goal("antnav.Goal", b'{"x": 3, "y": 4, "tolerance": 0.5, "goal_id": 99}', None, 0.2)
    assert (g.x, g.y, g.tolerance) == (3.0, 4.0, 0.5)
    stamped = {"header": {"frame_id": "/odom", "stamp": {"sec": 1, "nsec": 0}},
               "pose": {"position": {"x": -1, "y": 0.25, "z": 0}, "orientation": {"w": 1}}}
    g = parse_goal("geometry_msgs/PoseStamped", json.dumps(stamped).encode(), None, 0.3)
    assert (g.x, g.y, g.tolerance) == (-1.0, 0.25, 0.3)


def test_a_goal_relative_to_the_robot_is_placed_with_its_pose():
    g = parse_goal("foxglove.PoseInFrame", pose_in_frame(1.0, 0.0, "base_link"), (2.0, 3.0, math.pi / 2), 0.2)
    assert math.isclose(g.x, 2.0, abs_tol=1e-12) and math.isclose(g.y, 4.0)
    with pytest.raises(GoalRefused, match="no odometry"):
        parse_goal("foxglove.PoseInFrame", pose_in_frame(1.0, 0.0, "base_link"), None, 0.2)


@pytest.mark.parametrize("schema,data,why", [
    ("foxglove.PoseInFrame", b"not json", "not JSON"),
    ("foxglove.PoseInFrame", b"[1, 2]", "JSON object"),
    ("foxglove.PoseInFrame", pose_in_frame(1.0, 0.0, "map"), "frame 'map'"),
    ("foxglove.PoseInFrame", b'{"pose": {"position": {"x": 1}}}', "missing pose.position.y"),
    ("antnav.Goal", b'{"x": 1, "y": NaN}', "finite"),
    ("antnav.Goal", b'{"x": 1, "y": "2"}', "finite"),
    ("antnav.Goal", b'{"x": 1, "y": 2, "tolerance": 0}', "tolerance"),
    ("antnav.Goal", b'{"x": true, "y": 2}', "finite"),
])
def test_unusable_goals_are_refused_with_a_reason(schema, data, why):
    with pytest.raises(GoalRefused, match=why) as err:
        parse_goal(schema, data, None, 0.2)
    assert err.value.kind == "content"
