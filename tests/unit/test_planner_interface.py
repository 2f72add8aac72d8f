"""Every registered planner answers the same call with the same typed results (STYLE.md 2, 3)."""
from __future__ import annotations

import numpy as np
import pytest

from antnav.services.common.grid import EXPANDED, FREE, OCCUPIED, UNKNOWN, count_corners, path_length
from antnav.services.planner.base import (
    PlanInputError,
    Planner,
    PlannerParamsError,
    PlanResult,
    PlanStatus,
    traversable,
    validate_endpoints,
)
from antnav.services.planner.registry import (
    DEFAULT_PLANNER,
    UnknownPlannerError,
    make_planner,
    planner_class,
    planner_names,
)

# The planners antnav ships; the registry may hold more (plug-ins of other installed packages).
BUILT_IN = ("improved_aco", "aco", "astar", "apf", "bfo", "freespace")


@pytest.fixture(params=BUILT_IN)
def planner(request):
    return make_planner(request.param)  # a built-in planner that does not load fails here


def test_names():
    assert set(BUILT_IN) <= set(planner_names())
    assert DEFAULT_PLANNER == "improved_aco" and planner_names()[0] == DEFAULT_PLANNER


def test_planner_protocol_and_name(planner):
    assert isinstance(planner, Planner)
    assert planner.name in planner_names()
    assert make_planner(planner.name).name == planner.name
    assert isinstance(planner.params, type(planner).Params)


def test_open_grid_path(planner):
    # One obstacle (with its margin) beside the straight line: every planner, APF included,
    # must reach the goal.
    cells = np.zeros((9, 9), dtype=np.int8)
    cells[5:8, 3:6] = EXPANDED
    cells[6, 4] = OCCUPIED
    cells[4, 0] = EXPANDED
    start, goal = (4, 0), (3, 8)
    r = planner.plan(cells, start, goal, np.random.default_rng(0))
    assert isinstance(r, PlanResult)
    assert r.status is PlanStatus.OK, r.reason
    path = r.cells
    assert path.dtype == np.int64 and path.ndim == 2 and path.shape[1] == 2
    assert tuple(path[0]) == start and tuple(path[-1]) == goal
    mask = traversable(cells, start)
    steps = np.diff(path, axis=0)
    assert np.all(np.abs(steps).max(axis=1) == 1)
    assert np.all(mask[path[:, 0], path[:, 1]])
    for (r0, c0), (dr, dc) in zip(path[:-1], steps):
        if dr and dc:
            assert mask[r0 + dr, c0] and mask[r0, c0 + dc], "corner cut"
    assert r.length == pytest.approx(path_length(path))
    assert r.corners == count_corners(path)


@pytest.mark.parametrize("code", [OCCUPIED, UNKNOWN])
def test_start_blocked(planner, code):
    cells = np.zeros((7, 7), dtype=np.int8)
    cells[3, 3] = code
    r = planner.plan(cells, (3, 3), (6, 6), np.random.default_rng(0))
    assert r.status is PlanStatus.START_BLOCKED and r.reason
    assert r.cells.shape == (0, 2)


@pytest.mark.parametrize("code", [OCCUPIED, EXPANDED, UNKNOWN])
def test_goal_blocked(planner, code):
    cells = np.zeros((7, 7), dtype=np.int8)
    cells[6, 6] = code
    r = planner.plan(cells, (3, 3), (6, 6), np.random.default_rng(0))
    if code == UNKNOWN and getattr(planner, "scope", "local") == "map":
        # a planner on the memory's map assumes unknown cells free, the goal's too (freespace)
        assert r.status is PlanStatus.OK and tuple(r.cells[-1]) == (6, 6)
        return
    assert r.status is PlanStatus.GOAL_BLOCKED and r.reason
    assert r.cells.shape == (0, 2)


def test_reachable_goal_is_never_reported_as_no_path(planner):
    # A wall across the straight line with a way round: a planner may fail to find it
    # (APF's local minimum), but then it must say BUDGET_EXCEEDED, not NO_PATH.
    cells = np.zeros((9, 9), dtype=np.int8)
    cells[2:7, 5] = OCCUPIED
    cells[2:7, 4] = EXPANDED
    cells[2:7, 6] = EXPANDED
    r = planner.plan(cells, (4, 1), (4, 8), np.random.default_rng(0))
    assert r.status in (PlanStatus.OK, PlanStatus.BUDGET_EXCEEDED), r.reason


def test_no_path(planner):
    cells = np.zeros((7, 7), dtype=np.int8)
    cells[:, 3] = OCCUPIED
    r = planner.plan(cells, (3, 0), (3, 6), np.random.default_rng(0))
    assert r.status is PlanStatus.NO_PATH and r.reason
    assert r.cells.shape == (0, 2)


def test_validate_endpoints():
    cells = np.zeros((4, 5), dtype=np.int8)
    assert validate_endpoints(cells, (0, 0), (3, 4)) is None
    assert validate_endpoints(cells, (4, 0), (3, 4)).status is PlanStatus.START_BLOCKED
    assert validate_endpoints(cells, (0, -1), (3, 4)).status is PlanStatus.START_BLOCKED
    assert validate_endpoints(cells, (0, 0), (3, 5)).status is PlanStatus.GOAL_BLOCKED
    cells[0, 0] = EXPANDED
    assert validate_endpoints(cells, (0, 0), (3, 4)) is None
    assert validate_endpoints(cells, (3, 4), (0, 0)).status is PlanStatus.GOAL_BLOCKED
    for bad in (np.zeros(5, dtype=np.int8), np.zeros((0, 3), dtype=np.int8), np.zeros((3, 3))):
        with pytest.raises(PlanInputError):
            validate_endpoints(bad, (0, 0), (1, 1))
    with pytest.raises(PlanInputError):
        validate_endpoints(cells, (0.5, 1), (1, 1))
    with pytest.raises(PlanInputError):
        validate_endpoints(cells, (1,), (1, 1))


def test_traversable_mask_adds_the_start():
    cells = np.array([[EXPANDED, FREE], [OCCUPIED, UNKNOWN]], dtype=np.int8)
    assert traversable(cells, (0, 0)).tolist() == [[True, True], [False, False]]
    assert cells[0, 0] == EXPANDED  # the input is not modified


def test_plan_result_constructors():
    ok = PlanResult.success([[0, 0], [1, 1], [1, 2]], iterations=3)
    assert ok.ok and ok.cells.dtype == np.int64
    assert ok.length == pytest.approx(1 + np.sqrt(2)) and ok.corners == 1
    bad = PlanResult.failure(PlanStatus.NO_PATH, "walled in")
    assert not bad.ok and bad.cells.shape == (0, 2) and bad.length == 0.0
    with pytest.raises(PlanInputError):
        PlanResult.failure(PlanStatus.OK, "not a failure")
    assert [s.value for s in PlanStatus] == [
        "ok", "start_blocked", "goal_blocked", "no_path", "budget_exceeded"]


def test_registry_parameters():
    planner = make_planner("improved_aco", ants=5, iterations=7)
    assert planner.params.ants == 5 and planner.params.iterations == 7
    assert make_planner().name == DEFAULT_PLANNER
    assert make_planner("astar", turn_penalty=0.5).params.turn_penalty == 0.5
    with pytest.raises(UnknownPlannerError, match="unknown planner"):
        make_planner("dijkstra")
    with pytest.raises(UnknownPlannerError, match="no parameter"):
        make_planner("aco", antz=3)
    with pytest.raises(PlannerParamsError):
        make_planner("improved_aco", rho=2.0)
    planner_cls = planner_class("aco")
    assert planner_cls.__name__ == "ConventionalACO" and planner_cls.Params.__name__ == "ACOParams"


def test_deterministic_planners_get_no_generator_and_plan_the_same():
    """``deterministic = True`` (A*, APF, freespace): the planner stage passes None instead of the
    plan's seeded generator, and the path is the one a generator gives; the others get one."""
    from antnav.messages import Grid, SubGoal
    from antnav.services.planner.follower import FollowerParams
    from antnav.services.planner.service import PlannerStage

    assert {n for n in BUILT_IN if getattr(planner_class(n), "deterministic", False)} == {"astar", "apf",
                                                                                         "freespace"}
    cells = np.zeros((9, 9), dtype=np.int8)
    cells[2:7, 4] = OCCUPIED
    for name in BUILT_IN:
        seen = []

        class Spy:
            def __init__(self, inner):
                self.inner, self.deterministic = inner, getattr(inner, "deterministic", False)

            def plan(self, c, s, g, rng):
                seen.append(rng)
                return self.inner.plan(c, s, g, rng)

        inner = make_planner(name)
        stage = PlannerStage(name, Spy(inner), FollowerParams())
        grid = Grid(stamp=5, source_stamp=5, odom_stamp=5, resolution=0.1, origin_x=0.0, origin_y=0.0,
                    robot_row=4, robot_col=1, x=0.1, y=0.4, yaw=0.0, cells=cells,
                    points=np.zeros((0, 2), np.float32))
        sg = SubGoal(stamp=5, source_stamp=5, scan_stamp=5, map_stamp=0, status="ok", row=4, col=7, x=0.7, y=0.4,
                     is_goal=True)
        path, _cmd = stage.compute(grid, sg, 5)
        if getattr(inner, "deterministic", False):
            assert seen == [None]
            again = inner.plan(cells, (4, 1), (4, 7), np.random.default_rng(1))
            assert np.array_equal(np.asarray(path.cells), np.asarray(again.cells, np.int32).reshape(-1, 2))
        else:
            assert len(seen) == 1 and isinstance(seen[0], np.random.Generator)
