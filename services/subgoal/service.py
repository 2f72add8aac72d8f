"""The sub-goal service: `grid` + `goal` -> `subgoal` (the multi-constraint cost, Eq. 2-4).

The pose is the one the grid was built at (carried in the Grid message), so the sub-goal is
consistent with the cells it was chosen from. Parameters: the fields of `SubgoalParams`.
Status values: "ok", "reached" (the robot is within the goal tolerance), "no_goal" (no goal
received yet, or the goal was cancelled: a `Goal` with `cancel` set; reason "goal cancelled"),
"no_subgoal" (no reachable frontier cell: the robot is boxed in). A new goal replaces the one in
force at any time.
"""
from __future__ import annotations

import math

import numpy as np

from antnav.messages import Goal, Grid, SubGoal
from antnav.services.common.grid import local_grid
from antnav.services.runtime.params import build_params
from antnav.services.runtime.stage import Input, StageService, StageSpec, by_stamp
from antnav.services.subgoal.cost import SubgoalParams, select_subgoal, warmup as compile_kernels
from antnav.services.subgoal.errors import NoSubgoal


def subgoal_message(grid: Grid, goal: Goal | None, params: SubgoalParams, stamp: int) -> SubGoal:
    """The algorithm of the stage: the sub-goal of one grid for the goal in force."""
    base = dict(stamp=stamp, source_stamp=grid.stamp, scan_stamp=grid.source_stamp)
    if goal is None or goal.cancel:  # a cancel is answered like no goal: the planner stops the robot
        return SubGoal(**base, status="no_goal", row=-1, col=-1, x=grid.x, y=grid.y, is_goal=False,
                       reason="goal cancelled" if goal is not None else "no goal received yet")
    where = dict(goal_x=goal.x, goal_y=goal.y)
    if math.hypot(goal.x - grid.x, goal.y - grid.y) <= goal.tolerance:
        return SubGoal(**base, **where, status="reached", row=-1, col=-1, x=goal.x, y=goal.y, is_goal=True)
    try:
        r = select_subgoal(local_grid(grid), (grid.x, grid.y, grid.yaw), (goal.x, goal.y), params)
    except NoSubgoal as exc:
        return SubGoal(**base, **where, status="no_subgoal", row=-1, col=-1, x=grid.x, y=grid.y, is_goal=False,
                       reason=str(exc))
    candidates = np.column_stack([r.rows, r.cols, r.ds, r.theta1, r.theta2, r.nor_ds, r.nor_theta1,
                                  r.nor_theta2, r.cost]).astype(np.float32).reshape(-1, 9)
    return SubGoal(**base, **where, status="ok", row=int(r.row), col=int(r.col), x=float(r.x), y=float(r.y),
                   is_goal=bool(r.is_goal), candidates=candidates)


class SubgoalStage:
    def __init__(self, params: SubgoalParams):
        self.params = params
        self.goal: Goal | None = None

    def warmup(self) -> None:
        """Compile the kernels, so that the first real grid meets its budget."""
        compile_kernels()

    def on_goal(self, goal: Goal, _now: int) -> list:
        self.goal = goal  # a new goal replaces the one in force, at any time
        return []

    def on_grid(self, grid: Grid, now: int) -> list[SubGoal]:
        return [subgoal_message(grid, self.goal, self.params, max(now, grid.stamp))]


def stage_from_params(values: dict, _seed: int = 0, where: str = "subgoal") -> SubgoalStage:
    return SubgoalStage(build_params(SubgoalParams, values, where))


def replay(stage: SubgoalStage, rec: dict):
    """Each recorded sub-goal recomputed from the grid it names and the goal in force when it was
    recorded (the newest goal recorded before it)."""
    grids = by_stamp(rec.get("grid", []))
    goals = rec.get("goal", [])
    for t, sg in rec.get("subgoal", []):
        grid = grids.get(sg.source_stamp)
        if grid is None:
            yield sg, None, "its grid is not in the recording"
            continue
        goal = None
        for tg, g in goals:
            if tg > t:
                break
            goal = g
        yield sg, subgoal_message(grid, goal, stage.params, sg.stamp), None


SUBGOAL = StageSpec(
    name="subgoal", description="grid + goal -> sub-goal (normalised multi-constraint cost)",
    inputs=(Input("goal", Goal, "on_goal", check_age=False), Input("grid", Grid, "on_grid", latest_only=True)),
    outputs=(SubGoal,), build=stage_from_params, replay=replay)


class SubgoalService(StageService):
    spec = SUBGOAL


if __name__ == "__main__":
    raise SystemExit(SubgoalService.cli())
