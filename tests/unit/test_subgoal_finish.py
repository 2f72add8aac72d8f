"""The finish rule of the sub-goal stage (services/subgoal/finish.py): inside the goal's tolerance the
robot drives on to the goal's cell and is "reached" within `finish_fraction` of the tolerance, or
where the grid brings it no closer; it never hovers."""
from __future__ import annotations

import math

import numpy as np
import pytest

from antnav.messages import Goal, Grid, SubGoal
from antnav.services.common.grid import EXPANDED, FREE, OCCUPIED, UNKNOWN
from antnav.services.planner.service import stage_from_params as planner_stage
from antnav.services.runtime.config import ConfigError
from antnav.services.subgoal.cost import SubgoalParams
from antnav.services.subgoal.service import SubgoalStageParams, replay, stage_from_params, subgoal_message

S = 1_000_000_000
HALF = 8  # 17 x 17 cells


def grid_at(x: float, y: float, yaw: float = 0.0, res: float = 0.1, stamp: int = S, cells=None) -> Grid:
    """A grid on the world lattice of `res` with the robot's cell in the middle (as perception builds it)."""
    ox, oy = (round(x / res) - HALF) * res, (round(y / res) - HALF) * res
    if cells is None:
        cells = np.full((2 * HALF + 1, 2 * HALF + 1), FREE, np.int8)
    return Grid(stamp=stamp, source_stamp=stamp, odom_stamp=stamp, resolution=res, origin_x=ox, origin_y=oy,
                robot_row=HALF, robot_col=HALF, x=x, y=y, yaw=yaw, cells=cells)


def goal(x: float, y: float, tolerance: float = 0.3) -> Goal:
    return Goal(stamp=1, x=x, y=y, tolerance=tolerance, goal_id=1)


def answer(grid: Grid, g: Goal, fraction: float = 0.5) -> SubGoal:
    return subgoal_message(grid, g, SubgoalParams(), grid.stamp, finish_fraction=fraction)


def test_inside_the_tolerance_but_outside_the_finish_radius_the_robot_drives_on_to_the_goal_cell():
    sg = answer(grid_at(0.0, 0.0), goal(0.24, 0.06))  # 0.247 m: inside 0.3, outside the finish radius 0.15
    assert sg.status == "ok" and sg.is_goal and sg.reason == ""
    assert (sg.row, sg.col) == (HALF + 1, HALF + 2)
    assert (sg.x, sg.y) == pytest.approx((0.2, 0.1))
    assert (sg.goal_x, sg.goal_y) == (0.24, 0.06)


def test_within_the_finish_radius_the_goal_is_reached():
    sg = answer(grid_at(0.0, 0.0), goal(0.14, 0.02))  # 0.141 m <= 0.5 * 0.3
    assert sg.status == "reached" and sg.is_goal and sg.reason == ""
    assert answer(grid_at(0.0, 0.0), goal(0.14, 0.02), fraction=0.4).status == "ok"  # the radius is the parameter's


def test_outside_the_tolerance_the_cost_function_chooses():
    sg = answer(grid_at(0.0, 0.0), goal(0.5, 0.0))
    assert sg.status == "ok" and len(sg.candidates) > 0  # select_subgoal's answer, with its candidates


def test_fraction_one_is_the_earlier_rule_reached_as_soon_as_inside_the_tolerance():
    g = goal(0.29, 0.0)
    assert answer(grid_at(0.0, 0.0), g, fraction=1.0).status == "reached"
    assert answer(grid_at(0.0, 0.0), g).status == "ok"
    assert answer(grid_at(0.0, 0.0), goal(0.31, 0.0), fraction=1.0).status == "ok"


@pytest.mark.parametrize("code", [EXPANDED, OCCUPIED, UNKNOWN])
def test_inside_the_tolerance_with_the_goal_cell_blocked_it_is_reached_not_a_hover(code):
    cells = np.full((2 * HALF + 1, 2 * HALF + 1), FREE, np.int8)
    cells[:, HALF + 2:] = code  # a wall's safety margin (or the wall, or unseen space) from 0.2 m on
    sg = answer(grid_at(0.0, 0.0, cells=cells), goal(0.24, 0.06))
    assert sg.status == "reached" and "no closer" in sg.reason


def test_inside_the_tolerance_with_the_goal_cell_walled_off_it_is_reached():
    cells = np.full((2 * HALF + 1, 2 * HALF + 1), FREE, np.int8)
    cells[:, HALF + 1] = OCCUPIED  # a thin wall between the robot and the goal's free cell
    sg = answer(grid_at(0.0, 0.0, cells=cells), goal(0.24, 0.06))
    assert sg.status == "reached" and "walled off" in sg.reason


def test_inside_the_tolerance_in_the_goal_cell_it_is_reached_whatever_the_radius():
    # coarse cells: robot and goal 0.19 m apart in one 0.4 m cell; nothing on the grid is closer
    sg = answer(grid_at(0.0, 0.0, res=0.4), goal(0.19, 0.0, tolerance=0.3), fraction=0.1)
    assert sg.status == "reached" and "goal's cell" in sg.reason


def _drive(start, yaw: float, g: Goal, res: float, fraction: float, steps: int = 300):
    """The sub-goal and planner stages (A*, the shared follower) closing the loop on a unicycle with
    exact odometry; returns (status, reason, final distance, cycles)."""
    planner = planner_stage({"planner": "astar"})
    x, y = start
    for k in range(steps):
        stamp = (k + 1) * S // 10
        grid = grid_at(x, y, yaw, res, stamp)
        sg = subgoal_message(grid, g, SubgoalParams(distance="euclidean"), stamp, finish_fraction=fraction)
        if sg.status == "reached":
            return sg.status, sg.reason, math.hypot(g.x - x, g.y - y), k
        assert sg.status == "ok"
        _path, cmd = planner.compute(grid, sg, stamp)
        x, y, yaw = x + cmd.v * math.cos(yaw) * 0.1, y + cmd.v * math.sin(yaw) * 0.1, yaw + cmd.omega * 0.1
    return "hover", "", math.hypot(g.x - x, g.y - y), steps


@pytest.mark.parametrize("res", [0.05, 0.08, 0.1, 0.2])
@pytest.mark.parametrize("fraction", [0.0, 0.5])
def test_started_anywhere_inside_the_tolerance_the_loop_ends_reached_never_hovers(res, fraction):
    rng = np.random.default_rng(7)
    for _ in range(12):
        bearing, dist, yaw = rng.uniform(-math.pi, math.pi), rng.uniform(0.16, 0.3), rng.uniform(-math.pi, math.pi)
        g = goal(dist * math.cos(bearing) + 0.013, dist * math.sin(bearing) - 0.021)
        status, reason, final, cycles = _drive((0.013, -0.021), yaw, g, res, fraction)
        assert status == "reached", (res, fraction, bearing, dist, yaw, final)
        assert final <= 0.3
        if not reason:  # the finish radius, not the grid's limit
            assert final <= fraction * 0.3


def test_finish_fraction_is_validated():
    for bad in (-0.1, 1.5, float("nan"), "half", True):
        with pytest.raises(ValueError):
            SubgoalStageParams(finish_fraction=bad)
    with pytest.raises(ConfigError, match="finish_fraction"):
        stage_from_params({"finish_fraction": 2})
    assert stage_from_params({"finish_fraction": 1}).stage.finish_fraction == 1


def test_a_recording_of_the_earlier_rule_replays_exactly_with_fraction_one():
    """A sub-goal recorded "reached" at 0.25 m (the earlier rule) is a mismatch under the default
    rule and replays equal with `finish_fraction=1` (docs/perception_and_subgoal.md)."""
    grid, g = grid_at(0.0, 0.0), goal(0.25, 0.0)
    recorded = SubGoal(stamp=grid.stamp, source_stamp=grid.stamp, scan_stamp=grid.source_stamp, status="reached",
                       row=-1, col=-1, x=g.x, y=g.y, is_goal=True, goal_x=g.x, goal_y=g.y)
    rec = {"grid": [(grid.stamp, grid)], "goal": [(1, g)], "subgoal": [(grid.stamp + 1, recorded)]}
    params = {"distance": "euclidean"}
    [(_, default, _)] = replay(stage_from_params(params), rec)
    [(_, old, _)] = replay(stage_from_params({**params, "finish_fraction": 1}), rec)
    assert default.status == "ok"
    assert old == recorded
