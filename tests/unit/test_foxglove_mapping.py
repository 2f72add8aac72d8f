"""The antnav -> Foxglove mapping table, checked with decoders built from the schemas it declares."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from antnav.foxglove import mapping
from antnav.foxglove.mapping import ROUTES, routes_for
from antnav.messages import ALL_TYPES, Scan
from antnav.examples import example_messages
from antnav.services.common.grid import EXPANDED, FREE, OCCUPIED, UNKNOWN
from antnav.services.sim.scenario import load_scenario
from antnav.services.sim.service import SimCore, SimParams
from antnav.stack.inprocess import run_inprocess
from tests.foxglove_util import Decoders, grid_codes, path_points, scan_ranges

DECODERS = Decoders()


def decoded(route, msg):
    s = route.schema
    return DECODERS.decode(s.name, s.encoding, s.data, route.convert(msg))


def well_known(msg, topic: str):
    """The decoded output of `msg` on Foxglove `topic`."""
    route = next(r for r in routes_for(msg.TYPE) if r.topic_for(msg.TOPIC) == topic)
    return decoded(route, msg)


@pytest.fixture(scope="module")
def run():
    """A short in-process lockstep run: real grids, sub-goals and paths."""
    return run_inprocess("default", max_cycles=25)


def test_every_type_has_a_json_route_and_only_known_types_have_well_known_ones():
    for cls in ALL_TYPES:
        routes = routes_for(cls.TYPE)
        assert routes[-1].encoding == "json" and routes[-1].topic_for(cls.TOPIC) == f"/antnav/{cls.TOPIC}"
    assert set(ROUTES) <= {cls.TYPE for cls in ALL_TYPES}
    assert routes_for("NoSuchType") == ()


def test_the_map_memory_is_shown_as_a_grid_placed_at_its_known_part(run):
    assert ROUTES["Map"][0].schema.name == "foxglove.Grid"
    m = run.outputs["map"][-1]
    fg = well_known(m, "/map")
    np.testing.assert_array_equal(grid_codes(fg), m.cells)
    # the known part starts at window cell (row0, col0): its corner is half a cell from that centre
    assert math.isclose(fg.pose.position.x, m.origin_x + (m.col0 - 0.5) * m.resolution)
    assert math.isclose(fg.pose.position.y, m.origin_y + (m.row0 - 0.5) * m.resolution)
    assert fg.frame_id == "odom" and fg.column_count == m.cells.shape[1]


def test_scan_ranges_keep_inf_and_nan_and_the_beam_angles():
    core = SimCore(load_scenario("default"), SimParams(scenario="default"))
    scan = core.scan_msg(123_456_789_012)
    ranges = scan.ranges.copy()
    ranges[3] = np.nan
    ranges[5] = np.inf
    scan = Scan(stamp=scan.stamp, seq=scan.seq, angle_min=scan.angle_min, angle_increment=scan.angle_increment,
                range_min=scan.range_min, range_max=scan.range_max, ranges=ranges, frame="laser")
    fg = well_known(scan, "/scan")
    got = scan_ranges(fg)
    assert got.shape == ranges.shape
    assert np.isnan(got[3]) and got[5] == np.inf
    ok = np.isfinite(ranges)
    np.testing.assert_array_equal(got[ok], ranges[ok].astype(np.float64))
    assert fg.frame_id == "laser" and (fg.timestamp.seconds, fg.timestamp.nanos) == (123, 456_789_012)
    # Foxglove spaces beams evenly from start to end inclusive: beam i is at antnav's angle_min + i * increment
    step = (fg.end_angle - fg.start_angle) / (len(got) - 1)
    assert math.isclose(step, scan.angle_increment, rel_tol=1e-12)
    assert math.isclose(fg.start_angle, scan.angle_min)


def test_grid_cells_codes_and_placement(run):
    grid = run.outputs["grid"][-1]
    fg = well_known(grid, "/grid")
    np.testing.assert_array_equal(grid_codes(fg), grid.cells)
    # the corner of cell (0, 0) is half a cell from its centre; rows go along +y as antnav's
    assert math.isclose(fg.pose.position.x, grid.origin_x - grid.resolution / 2)
    assert math.isclose(fg.pose.position.y, grid.origin_y - grid.resolution / 2)
    assert fg.frame_id == "odom" and fg.column_count == grid.cells.shape[1]
    assert math.isclose(fg.cell_size.x, grid.resolution) and math.isclose(fg.cell_size.y, grid.resolution)
    assert [f.name for f in fg.fields] == ["code", "red", "green", "blue", "alpha"]


def test_grid_colours_follow_the_codes():
    cells = np.array([[FREE, OCCUPIED], [EXPANDED, UNKNOWN], [7, -1]], np.int8)
    grid = example_messages()[3]
    grid = type(grid)(stamp=1, source_stamp=1, odom_stamp=1, resolution=0.5, origin_x=0.0, origin_y=0.0,
                      robot_row=0, robot_col=0, x=0.0, y=0.0, yaw=0.0, cells=cells)
    fg = well_known(grid, "/grid")
    rgba = np.frombuffer(fg.data, np.uint8).reshape(3, 2, 5)[..., 1:]
    for code, colour in mapping.GRID_PALETTE.items():
        assert tuple(rgba[cells == code][0]) == colour
    assert tuple(rgba[2, 0]) == tuple(rgba[2, 1]) == (255, 0, 255, 255)  # unknown codes stand out


def test_path_subgoal_and_goal_scene_entities(run):
    path = next(p for p in reversed(run.outputs["path"]) if len(p.waypoints) > 1)
    fg = well_known(path, "/path")
    np.testing.assert_array_equal(path_points(fg), path.waypoints.astype(np.float64))
    entity = fg.entities[0]
    assert entity.frame_id == "odom" and {kv.key: kv.value for kv in entity.metadata}["status"] == "ok"
    sub = next(s for s in reversed(run.outputs["subgoal"]) if s.status == "ok")
    sphere = well_known(sub, "/subgoal").entities[0].spheres[0]
    assert (sphere.pose.position.x, sphere.pose.position.y) == (sub.x, sub.y)
    goal = example_messages()[4]
    disc = well_known(goal, "/goal").entities[0].cylinders[0]
    assert (disc.pose.position.x, disc.pose.position.y) == (goal.x, goal.y)
    assert math.isclose(disc.size.x, 2 * goal.tolerance)


def test_a_failed_path_clears_the_line_and_says_why(run):
    ok = run.outputs["path"][-1]
    failed = type(ok)(stamp=ok.stamp, source_stamp=ok.source_stamp, scan_stamp=ok.scan_stamp, planner=ok.planner,
                      status="no_path", cells=np.zeros((0, 2), np.int32), waypoints=np.zeros((0, 2), np.float32),
                      length=0.0, corners=0, plan_time_us=10, reason="boxed in")
    entity = well_known(failed, "/path").entities[0]
    assert entity.id == "path" and not entity.lines
    assert {kv.key: kv.value for kv in entity.metadata}["reason"] == "boxed in"


def test_odometry_gives_the_transform_tree_and_a_pose():
    odom = example_messages()[2]
    tf = well_known(odom, "/tf").transforms
    assert [(t.parent_frame_id, t.child_frame_id) for t in tf] == [("odom", "base_link"), ("base_link", "laser")]
    assert (tf[0].translation.x, tf[0].translation.y) == (odom.x, odom.y)
    assert math.isclose(2 * math.atan2(tf[0].rotation.z, tf[0].rotation.w), odom.yaw)
    assert (tf[1].rotation.w, tf[1].translation.x) == (1.0, 0.0)
    pose = well_known(odom, "/pose")
    assert pose.frame_id == "odom" and pose.pose.position.x == odom.x


def test_events_become_log_lines_with_levels_and_short_values():
    ev = example_messages()[8]
    log = well_known(ev, "/log")
    assert log.name == "motor" and log.message.startswith("deadline_stop: no cmd_vel")
    assert log.level == 3  # foxglove.LogLevel.Warning
    big = type(ev)(stamp=1, source="sim", kind="scenario", severity="info", text="", data={"yaml": "x" * 10_000})
    text = well_known(big, "/log").message
    assert len(text) < 400 and "(10000 chars)" in text


def _check_json(value, schema: dict, where: str):
    """A small validator for the JSON forms: types, required keys, items; null only where floats go."""
    kind = schema.get("type")
    if value is None:
        assert kind == "number", f"{where}: null in a {kind} field"
        return
    expected = {"number": (int, float), "integer": int, "string": str, "boolean": bool, "object": dict,
                "array": list}[kind]
    assert isinstance(value, expected) and not (kind in ("number", "integer") and isinstance(value, bool)), where
    if kind == "object":
        for key in schema.get("required", []):
            assert key in value, f"{where}.{key} missing"
        for key, sub in value.items():
            if key in schema.get("properties", {}):
                _check_json(sub, schema["properties"][key], f"{where}.{key}")
    elif kind == "array":
        for i, item in enumerate(value):
            _check_json(item, schema["items"], f"{where}[{i}]")


@pytest.mark.parametrize("msg", example_messages(), ids=lambda m: m.TYPE)
def test_every_type_as_json_matches_its_schema_and_writes_non_finite_as_null(msg):
    route = routes_for(msg.TYPE)[-1]
    schema = json.loads(route.schema.data)
    assert schema["title"] == f"antnav.{msg.TYPE}" and schema["type"] == "object"
    raw = route.convert(msg)
    assert b"NaN" not in raw and b"Infinity" not in raw
    obj = json.loads(raw)
    _check_json(obj, schema, msg.TYPE)
    assert set(obj) == set(schema["properties"])
    if msg.TYPE == "Scan":  # the example has inf and NaN beams: null in JSON, the rest exact
        bad = ~np.isfinite(msg.ranges)
        assert bad.any()
        assert [obj["ranges"][i] for i in np.flatnonzero(bad)] == [None] * int(bad.sum())
        assert obj["ranges"][1] == float(msg.ranges[1])


def test_json_schemas_give_one_type_per_node_for_the_viewer():
    """Foxglove derives the plottable fields from the JSON Schema and reads one `type` per node."""
    def walk(node, where):
        assert isinstance(node.get("type"), str), where
        for key, sub in node.get("properties", {}).items():
            walk(sub, f"{where}.{key}")
        if "items" in node:
            walk(node["items"], f"{where}[]")

    for name, route in mapping.JSON_ROUTES.items():
        walk(json.loads(route.schema.data), name)
