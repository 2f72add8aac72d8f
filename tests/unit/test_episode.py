"""The grid-world runner: the sensor model, the loop's outcomes, determinism, the yardstick bound."""
from __future__ import annotations

import math

import numpy as np
import pytest

from antnav.services.common.grid import EXPANDED, FREE, OCCUPIED, UNKNOWN, path_length
from antnav.services.planner.astar import AStar
from antnav.services.planner.base import PlanResult, PlanStatus
from antnav.gridworld.episode import (
    COLLISION,
    NO_PLAN,
    PAPER40_GOAL,
    PAPER40_MAP,
    PAPER40_START,
    REACHED,
    STEP_LIMIT,
    EpisodeError,
    EpisodeParams,
    GridLidar,
    load_occupancy,
    run_episode,
)
from antnav.gridworld.fullmap import expand_obstacles, full_map_optimum
from antnav.services.planner.registry import make_planner
from antnav.services.subgoal.cost import SubgoalParams

SG = SubgoalParams()


def test_load_occupancy_flips_the_file_rows():
    occ = load_occupancy(PAPER40_MAP)
    lines = PAPER40_MAP.read_text().splitlines()[4:]
    assert occ.shape == (27, 27)
    assert [("@" if v else ".") for v in occ[26]] == list(lines[0])  # top file row = highest row
    assert [("@" if v else ".") for v in occ[0]] == list(lines[-1])
    assert not occ[PAPER40_START] and not occ[PAPER40_GOAL]


def test_local_grid_codes_by_hand():
    # 11x11 map, robot at (5, 5), an obstacle two cells east at (5, 7).
    occ = np.zeros((11, 11), dtype=bool)
    occ[5, 7] = True
    grid = GridLidar(occ, EpisodeParams(lidar_radius=4, cell_size=1.5)).local_grid((5, 5))
    c = grid.cells  # local (4, 4) is the robot; local = map - (1, 1)
    assert c.shape == (9, 9) and (grid.robot_row, grid.robot_col) == (4, 4)
    assert c[4, 6] == OCCUPIED
    assert c[4, 7] == UNKNOWN and c[4, 8] == UNKNOWN  # behind the obstacle
    assert c[4, 5] == EXPANDED and c[3, 5] == EXPANDED and c[5, 7] == EXPANDED  # eight neighbours
    assert c[4, 4] == FREE and c[4, 3] == FREE and c[0, 0] == FREE
    assert grid.resolution == 1.5 and grid.origin_x == 1.5 and grid.origin_y == 1.5
    x, y = grid.cell_center(4, 4)
    assert (x, y) == (7.5, 7.5)


def test_outside_the_map_is_wall():
    occ = np.zeros((11, 11), dtype=bool)
    grid = GridLidar(occ, EpisodeParams()).local_grid((1, 1))
    c = grid.cells  # local (4, 4) is map (1, 1): local rows/cols 0..2 are map -3..-1
    assert (c[:3, :] == OCCUPIED).all() and (c[:, :3] == OCCUPIED).all()
    assert (c[3, 3:] == EXPANDED).all() and (c[3:, 3] == EXPANDED).all()  # map row 0 / col 0
    assert c[4, 4] == FREE


def test_straight_run_on_an_open_map_by_hand():
    occ = np.zeros((13, 13), dtype=bool)
    result = run_episode(occ, (2, 2), (2, 10), AStar(), SG, seed=0)
    assert result.reached and result.reason == REACHED
    assert result.trajectory.tolist() == [[2, c] for c in range(2, 11)]
    assert result.steps == 8 and result.length_cells == 8.0 and result.corners == 0
    assert result.length_m == pytest.approx(12.0)  # 8 cells of 1.5 m
    assert result.distance_to_goal_m.tolist() == pytest.approx([1.5 * (8 - k) for k in range(9)])
    assert len(result.subgoals) == 8 and len(result.subpaths) == 8
    assert tuple(result.subgoals[-1]) == (2, 10)


def test_same_seed_same_trajectory():
    occ = load_occupancy(PAPER40_MAP)
    planner = make_planner("improved_aco")
    a = run_episode(occ, PAPER40_START, PAPER40_GOAL, planner, SG, seed=4)
    b = run_episode(occ, PAPER40_START, PAPER40_GOAL, planner, SG, seed=4)
    assert np.array_equal(a.trajectory, b.trajectory)
    assert np.array_equal(a.subgoals, b.subgoals)
    assert all(np.array_equal(p, q) for p, q in zip(a.subpaths, b.subpaths))
    bfo = make_planner("bfo")
    c = run_episode(occ, PAPER40_START, PAPER40_GOAL, bfo, SG, seed=4)
    d = run_episode(occ, PAPER40_START, PAPER40_GOAL, bfo, SG, seed=4)
    assert np.array_equal(c.trajectory, d.trajectory) and c.reason == d.reason


@pytest.mark.parametrize("name", ["astar", "improved_aco", "apf", "bfo"])
def test_trajectory_is_safe_and_not_shorter_than_the_full_map_optimum(name):
    occ = load_occupancy(PAPER40_MAP)
    result = run_episode(occ, PAPER40_START, PAPER40_GOAL, make_planner(name), SG, seed=1)
    traj = result.trajectory
    blocked = expand_obstacles(occ)
    steps = np.abs(np.diff(traj, axis=0))
    assert (steps.max(axis=1) == 1).all()
    assert not occ[traj[:, 0], traj[:, 1]].any()
    assert not blocked[traj[1:, 0], traj[1:, 1]].any()  # never inside the margin after the start
    assert result.length_cells == pytest.approx(path_length(traj))
    for k, sub in enumerate(result.subpaths):
        if len(sub):
            assert tuple(sub[0]) == tuple(traj[k]) and tuple(sub[1]) == tuple(traj[k + 1])
    if result.reached:
        optimum, _ = full_map_optimum(occ, PAPER40_START, PAPER40_GOAL)
        assert result.length_cells >= optimum - 1e-9
        assert result.distance_to_goal_m[-1] == 0.0
    if name == "astar":
        assert result.reached


class _EastPlanner:
    """Always plans one move east, whatever the grid says (drives into walls)."""

    name = "east"

    def plan(self, cells, start, goal, rng):
        return PlanResult.success(np.array([start, (start[0], start[1] + 1)]), iterations=1)


class _FailingPlanner:
    name = "failing"

    def plan(self, cells, start, goal, rng):
        return PlanResult.failure(PlanStatus.BUDGET_EXCEEDED, "out of ants")


def test_collision_and_no_plan_outcomes():
    occ = np.zeros((11, 11), dtype=bool)
    occ[5, 8] = True
    hit = run_episode(occ, (5, 5), (9, 9), _EastPlanner(), SG, seed=0)
    assert hit.reason == COLLISION and not hit.reached
    assert hit.trajectory.tolist() == [[5, 5], [5, 6], [5, 7]]
    failed = run_episode(occ, (2, 2), (9, 9), _FailingPlanner(), SG, seed=0)
    assert failed.reason == NO_PLAN and failed.steps == 0
    assert "budget_exceeded" in failed.detail and "out of ants" in failed.detail
    assert failed.plan_failures == {"budget_exceeded": 1}


def test_step_limit():
    occ = np.zeros((20, 20), dtype=bool)
    result = run_episode(occ, (2, 2), (17, 17), AStar(), SG, seed=0, params=EpisodeParams(max_steps=3))
    assert result.reason == STEP_LIMIT and result.steps == 3 and not result.reached


def test_bad_episodes_raise():
    occ = np.zeros((11, 11), dtype=bool)
    occ[5, 5] = True
    with pytest.raises(EpisodeError):
        run_episode(occ, (5, 5), (1, 1), AStar(), SG, seed=0)  # start on an obstacle
    with pytest.raises(EpisodeError):
        run_episode(occ, (1, 1), (5, 6), AStar(), SG, seed=0)  # goal in the margin
    with pytest.raises(EpisodeError):
        run_episode(occ, (1, 1), (20, 6), AStar(), SG, seed=0)
    with pytest.raises(EpisodeError):
        EpisodeParams(lidar_radius=0)
    with pytest.raises(EpisodeError):
        EpisodeParams(expansion_cells=4)
    with pytest.raises(EpisodeError):
        EpisodeParams(cell_size=-1.0)
    with pytest.raises(EpisodeError):
        EpisodeParams(start_yaw=math.inf)
