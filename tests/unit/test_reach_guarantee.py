"""The argument of docs/mapper.md ("Why the robot reaches the goal"), step by step and end to end.

With ``distance: map`` the least ds over the candidates is the field's distance at the robot
(lemma 1), and a first move along a shortest sub-path to the sub-goal lowers the field's distance
by at least one move less the slack (lemma 2); so in a static world the robot reaches every goal
it can reach (a shortest-path planner behind the sub-goal: A*).
"""
from __future__ import annotations

import numpy as np
import pytest

from antnav.gridworld.episode import REACHED, EpisodeParams, run_episode
from antnav.gridworld.fullmap import full_map_optimum
from antnav.services.common.field import field_on_map
from antnav.services.common.grid import FREE, OCCUPIED, UNKNOWN, LocalGrid, path_length
from antnav.services.planner.astar import astar
from antnav.services.planner.registry import make_planner
from antnav.services.common.reach import reachable
from antnav.services.subgoal import GoalUnreachable, NoSubgoal, SubgoalParams, select_subgoal


def random_world(rng: np.random.Generator, size: int = 26) -> np.ndarray:
    """Walls with gaps and blobs: dead ends and pockets a greedy robot falls into."""
    occ = np.zeros((size, size), dtype=bool)
    for _ in range(rng.integers(2, 6)):
        if rng.random() < 0.5:
            r, c0, c1 = rng.integers(2, size - 2), *sorted(rng.integers(0, size, 2))
            occ[r, c0:c1 + 1] = True
        else:
            c, r0, r1 = rng.integers(2, size - 2), *sorted(rng.integers(0, size, 2))
            occ[r0:r1 + 1, c] = True
    for _ in range(rng.integers(0, 6)):
        r, c = rng.integers(0, size - 3, 2)
        occ[r:r + rng.integers(1, 4), c:c + rng.integers(1, 4)] = True
    return occ


def problems(seed: int, count: int):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        occ = random_world(rng)
        free = np.argwhere(~occ)
        s, g = (tuple(int(v) for v in free[i]) for i in rng.integers(len(free), size=2))
        length, _ = full_map_optimum(occ, s, g, 0)
        if np.isfinite(length) and length >= 8:
            out.append((occ, s, g, length))
    return out


@pytest.mark.parametrize("slack", [0.0, 0.5])
def test_lemmas_on_random_maps_and_local_grids(slack):
    """On random memories (blocked, unknown and free cells) and the local grid cut out of them:
    the least ds is the field at the robot, and the first A* move to the sub-goal gains at least
    one move less the slack on the field."""
    rng = np.random.default_rng(1)
    params = SubgoalParams(map_slack_cells=slack)
    checked = 0
    for _ in range(300):
        n = 40
        codes = rng.choice([FREE, UNKNOWN, OCCUPIED], size=(n, n), p=[0.55, 0.3, 0.15]).astype(np.int8)
        rr, rc = rng.integers(10, 30, 2)
        around = codes[rr - 1:rr + 2, rc - 1:rc + 2]
        around[around == UNKNOWN] = FREE  # the robot always sees its own neighbours
        codes[rr, rc] = FREE
        goal = tuple(int(v) for v in rng.integers(0, n, 2))
        codes[goal] = FREE
        field = field_on_map(codes == OCCUPIED, 0.0, 0.0, 1.0, (goal[1], goal[0]), keep=(rr - 4, rr + 5, rc - 4, rc + 5))
        d_robot = field.value([rc], [rr])[0]
        # The robot's local grid: the 9 x 9 cells around it, unknown cells unknown to it too.
        cells = codes[rr - 4:rr + 5, rc - 4:rc + 5].copy()
        grid = LocalGrid(cells=cells, resolution=1.0, origin_x=rc - 4.0, origin_y=rr - 4.0, robot_row=4, robot_col=4)
        if abs(goal[0] - rr) <= 4 and abs(goal[1] - rc) <= 4:
            continue  # the goal in the square: the planner's own case
        try:
            sub = select_subgoal(grid, (float(rc), float(rr), 0.0), (goal[1], goal[0]), params, field)
        except (GoalUnreachable, NoSubgoal):
            assert not np.isfinite(d_robot)  # walled off on the map, or boxed in
            continue
        assert np.min(sub.ds) == pytest.approx(d_robot, abs=1e-9)  # lemma 1
        passable = cells == FREE
        passable[4, 4] = True
        path = astar(passable, (4, 4), (sub.row, sub.col))
        step = path[1]
        d_next = field.value([rc - 4 + step[1]], [rr - 4 + step[0]])[0]
        move = path_length(path[:2])
        assert d_next <= d_robot - move + slack + 1e-9  # lemma 2
        checked += 1
    assert checked > 150


def test_a_robot_in_a_static_world_reaches_every_reachable_goal():
    planner = make_planner("astar")
    for occ, s, g, length in problems(seed=4, count=40):
        # No cap that could bind: the bound of the argument is far above this.
        r = run_episode(occ, s, g, planner, SubgoalParams(), 0,
                        EpisodeParams(cell_size=1.0, expansion_cells=0, max_steps=int(30 * length)))
        assert r.reason == REACHED, (s, g, r.reason, r.detail)


def test_the_default_planner_reaches_them_too():
    planner = make_planner("improved_aco")
    for k, (occ, s, g, length) in enumerate(problems(seed=9, count=25)):
        r = run_episode(occ, s, g, planner, SubgoalParams(), k,
                        EpisodeParams(cell_size=1.0, expansion_cells=0, max_steps=int(30 * length)))
        assert r.reason == REACHED, (s, g, r.reason, r.detail)


def test_an_unreachable_goal_is_reported_not_circled():
    occ = np.zeros((20, 20), dtype=bool)
    occ[12:17, 12] = occ[12:17, 16] = occ[12, 12:17] = occ[16, 12:17] = True  # a closed box round the goal
    r = run_episode(occ, (2, 2), (14, 14), make_planner("astar"), SubgoalParams(), 0,
                    EpisodeParams(cell_size=1.0, expansion_cells=0, max_steps=400))
    assert r.reason == "unreachable" and "walled off" in r.detail
    assert r.steps < 100  # it gave up once the box was seen, long before the cap
    assert reachable(~occ, (2, 2))[14, 14] == False  # noqa: E712 (the premise)
