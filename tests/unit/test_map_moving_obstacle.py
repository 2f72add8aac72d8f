"""Moving obstacles leave no wall in the memory: an obstacle crosses a corridor the robot has
already mapped, the map shows it there, then clears, and the robot drives through where it was.

The whole stack runs in one process (antnav.stack.inprocess, the stages of `antnav sim --lockstep`).
"""
from __future__ import annotations

import numpy as np
import pytest

from antnav.services.common.grid import EXPANDED, FREE, OCCUPIED
from antnav.services.sim.scenario import load_scenario
from antnav.stack.inprocess import run_inprocess

SCENARIO = """
name: crossing
description: a corridor 1.5 m wide with a side opening at x = 2.5 through which a box crosses once
start: {x: 0.0, y: 0.0, yaw: 0.0}
goal: {x: 7.0, y: 0.0, tolerance: 0.3}
obstacles:
  - {type: wall, from: [-1.0, 0.8], to: [2.0, 0.8], thickness: 0.1}
  - {type: wall, from: [3.0, 0.8], to: [8.0, 0.8], thickness: 0.1}
  - {type: wall, from: [-1.0, -0.8], to: [2.0, -0.8], thickness: 0.1}
  - {type: wall, from: [3.0, -0.8], to: [8.0, -0.8], thickness: 0.1}
moving_obstacles:
  - {shape: box, size: [0.5, 0.5], center: [2.5, -1.6], velocity: [0.0, 0.8]}
robot: {v_max: 0.4}
lidar: {beams: 720, fov_deg: 360, range_max: 3.0, rate_hz: 10}
time_limit_s: 60
stack:
  perception: {resolution: 0.1, safety_distance: 0.2}
  follower: {v_max: 0.4}
"""
STRIP_X = (2.25, 2.75)  # where the box crosses the corridor
STRIP_Y = 0.6


def strip_codes(msg) -> np.ndarray:
    """The map's codes of the corridor cells the box crossed."""
    xs = msg.origin_x + (msg.col0 + np.arange(msg.cells.shape[1])) * msg.resolution
    ys = msg.origin_y + (msg.row0 + np.arange(msg.cells.shape[0])) * msg.resolution
    cols = np.flatnonzero((xs >= STRIP_X[0]) & (xs <= STRIP_X[1]))
    rows = np.flatnonzero(np.abs(ys) <= STRIP_Y)
    return msg.cells[np.ix_(rows, cols)]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    path = tmp_path_factory.mktemp("crossing") / "crossing.yaml"
    path.write_text(SCENARIO)
    return run_inprocess(load_scenario(str(path)))


def test_the_box_enters_the_map_and_leaves_it_again(run):
    maps = run.outputs["map"]
    first = strip_codes(maps[0])
    # the robot has mapped the corridor free (the margins of the walls' ends aside)
    assert not (first == OCCUPIED).any() and (first == FREE).sum() > 0.8 * first.size
    occupied = [m.source_stamp for m in maps if (strip_codes(m) == OCCUPIED).any()]
    assert occupied, "the crossing box never showed in the map"
    last = max(occupied)
    after = [m for m in maps if m.source_stamp > last]
    assert after and (strip_codes(after[0]) != OCCUPIED).all()


def test_the_robot_drives_through_where_the_box_was(run):
    assert run.summary["reached"] and run.summary["collisions"] == 0
    maps = run.outputs["map"]
    last_seen = max(m.source_stamp for m in maps if (strip_codes(m) == OCCUPIED).any())
    inside = [s for s in run.states if STRIP_X[0] <= s.x <= STRIP_X[1] and abs(s.y) <= STRIP_Y]
    assert inside and min(s.stamp for s in inside) > last_seen
    # when the robot passes, the map has nothing left of the box on its way
    passing = max((m for m in maps if m.source_stamp <= inside[0].stamp), key=lambda m: m.source_stamp)
    codes = strip_codes(passing)
    assert not (codes == OCCUPIED).any() and (codes == FREE).sum() > 0.5 * codes.size
    assert EXPANDED in codes  # the corridor walls' margin is still there
