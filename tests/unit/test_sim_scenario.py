"""Scenario files: every shipped one loads and is drivable; bad fields are named in the error."""
from __future__ import annotations

import math
import shutil
from collections import deque
from pathlib import Path

import numpy as np
import pytest
import yaml

from antnav.services.sim.movingai import cell_to_world, read_scen
from antnav.services.sim.raycast import signed_distance
from antnav.services.sim.scenario import (
    SCENARIO_DIR,
    Box,
    LidarParams,
    RobotParams,
    ScenarioError,
    Wall,
    list_scenarios,
    load_scenario,
    scenario_from_dict,
    scenario_from_movingai,
)
from antnav.services.sim.world import World

SHIPPED = {"default", "corridor", "u_shape", "l_shape", "moving", "movingai_arena", "paper_sim",
           "u_trap", "dead_end", "maze", "rooms"}
DATA = Path("/work/shared/data/movingai")

BASE = {"name": "t", "start": {"x": 0, "y": 0}, "goal": {"x": 5, "y": 0}}


def test_shipped_scenarios_are_listed():
    assert SHIPPED <= set(list_scenarios())


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_every_shipped_scenario_loads(name):
    sc = load_scenario(name)
    assert sc.name == name and sc.description
    assert sc.time_limit_s > 0
    assert sc.source == SCENARIO_DIR / f"{name}.yaml"
    w = World(sc, seed=0)
    # Start and goal clear of obstacles by the robot radius plus a 0.2 m safety distance.
    assert w.clearance(sc.start.x, sc.start.y) > 0.2
    assert w.clearance(sc.goal.x, sc.goal.y) > 0.2
    assert np.isfinite(w.scan()).any()


def _inflated_path_exists(world, start, goal, inflate, res=0.1) -> bool:
    """Breadth-first search over a res grid of points whose clearance exceeds ``inflate``."""
    g = world.static
    xs = np.arange(min(start[0], goal[0]) - 3.0, max(start[0], goal[0]) + 3.0, res)
    ys = np.arange(min(start[1], goal[1]) - 3.0, max(start[1], goal[1]) + 3.0, res)
    free = np.array([[signed_distance(x, y, g.segments, g.seg_poly, g.n_polys, g.circles) > inflate
                      for x in xs] for y in ys])
    s = (int(np.argmin(np.abs(ys - start[1]))), int(np.argmin(np.abs(xs - start[0]))))
    t = (int(np.argmin(np.abs(ys - goal[1]))), int(np.argmin(np.abs(xs - goal[0]))))
    seen = {s}
    queue = deque([s])
    while queue:
        r, c = queue.popleft()
        if (r, c) == t:
            return True
        for dr, dc in ((0, 1), (1, 0), (0, -1), (-1, 0)):
            n = (r + dr, c + dc)
            if 0 <= n[0] < free.shape[0] and 0 <= n[1] < free.shape[1] and free[n] and n not in seen:
                seen.add(n)
                queue.append(n)
    return False


@pytest.mark.parametrize("name", ["default", "corridor", "u_shape", "l_shape", "moving", "movingai_arena",
                                  "u_trap", "dead_end"])
def test_shipped_scenarios_are_drivable_with_the_safety_margin(name):
    sc = load_scenario(name)
    w = World(sc, seed=0)
    # Perception expands by ceil((0.203 + 0.2) / 0.1) = 5 cells of 0.1 m, and a return falls
    # in a cell up to half a cell nearer: 0.55 m; a free lane one cell wide more.
    assert _inflated_path_exists(w, (sc.start.x, sc.start.y), (sc.goal.x, sc.goal.y), 0.6)


@pytest.mark.parametrize("name", ["maze", "rooms"])
def test_map_scenarios_are_drivable_with_the_safety_margin(name):
    # Moving AI walls lie on the 0.1 m lattice (cells of 0.6 and 1.2 m): a return falls in the
    # wall's own cell, so 0.5 m of margin plus a lane is what the stack needs. The 1.2 m corridors
    # and doors leave 0.6 m either side of their middle.
    sc = load_scenario(name)
    w = World(sc, seed=0)
    assert _inflated_path_exists(w, (sc.start.x, sc.start.y), (sc.goal.x, sc.goal.y), 0.55)
    assert not _inflated_path_exists(w, (sc.start.x, sc.start.y), (sc.goal.x, sc.goal.y), 0.65)


def test_corridor_matches_the_paper_experiment():
    sc = load_scenario("corridor")
    assert sc.robot.radius == 0.203 and sc.lidar.range_max == 1.2 and sc.lidar.rate_hz == 5
    assert sc.robot.v_max == 0.2 and sc.stack["perception"]["safety_distance"] == 0.2
    walls = [o for o in sc.obstacles if isinstance(o, Wall) and o.start[1] == o.end[1]]
    inner = sorted(abs(w.start[1]) - w.thickness / 2 for w in walls)
    assert sum(inner) == pytest.approx(2.1)
    cubes = [o for o in sc.obstacles if isinstance(o, Box)]
    assert len(cubes) >= 3 and all(c.size == (0.6, 0.6) for c in cubes)
    half = inner[0]
    for c in cubes:  # free passage from the cube's inner face to the opposite wall
        assert half + abs(c.center[1]) - 0.3 >= 1.4


def test_paper_sim_uses_the_paper_map():
    sc = load_scenario("paper_sim")
    assert sc.map is not None and sc.map.cell_size == 1.5
    assert (sc.map.grid.width, sc.map.grid.height) == (27, 27)
    assert sc.lidar.range_max == pytest.approx(4 * 1.5 * math.sqrt(2), abs=0.05)
    # Start and goal lie in free cells of the map.
    for p in (sc.start, sc.goal):
        col, row = sc.map.grid.world_to_cell(p.x, p.y, 1.5)
        assert sc.map.grid.passable[row, col]


def test_moving_speeds_match_experiment_2():
    sc = load_scenario("moving")
    assert sorted(m.speed for m in sc.moving_obstacles) == [0.4, 0.6]


def test_defaults_are_the_paper_robot():
    sc = scenario_from_dict(BASE)
    assert sc.robot == RobotParams()
    assert (sc.robot.radius, sc.robot.wheel_radius, sc.robot.v_max) == (0.203, 0.0625, 0.8)
    assert (sc.lidar.beams, sc.lidar.fov_deg) == (720, 360.0)
    assert sc.lidar == LidarParams()


def test_stack_passes_through_untouched():
    stack = {"perception": {"resolution": 0.1, "safety_distance": 0.2, "anything": [1, 2]},
             "planner": {"name": "aco"}}
    sc = scenario_from_dict({**BASE, "stack": stack})
    assert sc.stack == stack


@pytest.mark.parametrize(
    "patch, message",
    [
        ({"lidar": {"beams": -3}}, "lidar.beams: must be a positive integer, got -3"),
        ({"lidar": {"beams": 2.5}}, "lidar.beams: must be a positive integer, got 2.5"),
        ({"lidar": {"dropout": 1.5}}, "lidar.dropout: must be in [0, 1], got 1.5"),
        ({"lidar": {"range_max": 0.1, "range_min": 0.2}}, "lidar.range_max: must exceed range_min"),
        ({"lidar": {"fov": 90}}, "lidar.fov: unknown field"),
        ({"robot": {"slip": -0.1}}, "robot.slip: must be in [0, 1], got -0.1"),
        ({"robot": {"radius": "big"}}, "robot.radius: must be a finite number, got 'big'"),
        ({"robot": {"ticks_per_rev": 0}}, "robot.ticks_per_rev: must be a positive integer, got 0"),
        ({"obstacles": [{"type": "box", "center": [1, 1], "size": [1, 1]},
                        {"type": "box", "center": [1, 1], "size": [1, -1]}]},
         "obstacles[1].size: both sides must be positive"),
        ({"obstacles": [{"type": "blob"}]}, "obstacles[0].type: must be box, polygon, wall or circle"),
        ({"obstacles": [{"type": "circle", "center": [1], "radius": 1}]}, "obstacles[0].center: must be a pair"),
        ({"obstacles": [{"type": "polygon", "points": [[0, 0], [1, 0]]}]}, "obstacles[0].points: needs at least 3"),
        ({"obstacles": [{"type": "wall", "from": [0, 0], "to": [1, 0], "thickness": 0}]},
         "obstacles[0].thickness: must be a positive number"),
        ({"moving_obstacles": [{"shape": "circle", "radius": 0.2, "waypoints": [[0, 0]], "speed": 1,
                                "velocity": [1, 0]}]}, "moving_obstacles[0]: give either 'waypoints'"),
        ({"moving_obstacles": [{"shape": "circle", "radius": 0.2, "waypoints": [[0, 0], [1, 0]]}]},
         "moving_obstacles[0].speed: required with waypoints"),
        ({"moving_obstacles": [{"shape": "triangle"}]}, "moving_obstacles[0].shape: must be circle or box"),
        ({"goal": {"x": 1, "y": 1, "tolerance": -1}}, "goal.tolerance: must be a positive number"),
        ({"start": {"x": 1}}, "start.y: required field missing"),
        ({"time_limit_s": 0}, "time_limit_s: must be a positive number"),
        ({"stack": {"perception": 3}}, "stack.perception: must be a mapping"),
        ({"colour": "red"}, "scenario.colour: unknown field"),
        ({"map": {"movingai": "nowhere.map", "cell_size": 1.0}}, "map.movingai: file not found"),
    ],
)
def test_error_names_the_field(patch, message):
    with pytest.raises(ScenarioError) as exc:
        scenario_from_dict({**BASE, **patch})
    assert str(exc.value).startswith(message), str(exc.value)


def test_unknown_name_lists_shipped():
    with pytest.raises(ScenarioError, match="no such shipped scenario.*default"):
        load_scenario("no_such_world")


@pytest.mark.skipif(not DATA.is_dir(), reason="Moving AI data folder not present")
def test_scenario_from_movingai_takes_start_and_goal_from_the_entry():
    map_path = DATA / "room-32-32-4.map"
    scen_path = DATA / "room-32-32-4-random-1.scen"
    sc = scenario_from_movingai(map_path, scen_path, 3, 0.5, lidar={"range_max": 4.0})
    e = read_scen(scen_path)[3]
    assert (sc.start.x, sc.start.y) == cell_to_world(e.start_x, e.start_y, 0.5, 32)
    assert (sc.goal.x, sc.goal.y) == cell_to_world(e.goal_x, e.goal_y, 0.5, 32)
    assert sc.start.yaw == pytest.approx(math.atan2(sc.goal.y - sc.start.y, sc.goal.x - sc.start.x))
    assert sc.lidar.range_max == 4.0
    w = World(sc, seed=0)
    assert w.clearance(sc.start.x, sc.start.y) > 0.0  # start cell is free: the robot fits in it
    with pytest.raises(ScenarioError, match=r"map.entry: must be in 0..340, got 999"):
        scenario_from_movingai(map_path, scen_path, 999, 0.5)


@pytest.mark.skipif(not DATA.is_dir(), reason="Moving AI data folder not present")
def test_relative_map_paths_resolve_against_the_scenario_file(tmp_path):
    shutil.copy(DATA / "empty-16-16.map", tmp_path / "arena.map")
    shutil.copy(DATA / "empty-16-16-random-1.scen", tmp_path / "arena.scen")
    doc = {"name": "rel", "map": {"movingai": "arena.map", "cell_size": 1.0, "scen": "arena.scen", "entry": 0},
           "start": {"yaw": 0.5}}
    path = tmp_path / "rel.yaml"
    path.write_text(yaml.safe_dump(doc))
    sc = load_scenario(path)
    # Entry 0: start (8, 13), goal (7, 8) in file cells of a 16-row map with 1 m cells.
    assert (sc.start.x, sc.start.y, sc.start.yaw) == (8.0, 2.0, 0.5)
    assert (sc.goal.x, sc.goal.y) == (7.0, 7.0)
    doc["start"] = {"x": 1.0, "y": 1.0}
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ScenarioError, match=r"start.x: unknown field"):
        load_scenario(path)
