"""The sub-goal service: `grid` + `goal` (+ `map`) -> `subgoal` (the multi-constraint cost, Eq. 2-4).

The pose is the one the grid was built at (carried in the Grid message), so the sub-goal is
consistent with the cells it was chosen from. Parameters: the fields of `SubgoalParams`, plus
`map_pairing`, `field_near_m` and `finish_fraction` (`SubgoalStageParams`).

With `distance: map` (the default) ds comes from the goal-distance field of the mapper's `Map`
(docs/mapper.md); the field is computed again only when the goal changes, the map's window moves,
or the map changes within `field_near_m` of the robot. `map_pairing`: "latest" uses the newest map
received (real time; before the first map nothing is known beyond the grid); "wait" answers the
grid of scan S with the newest map of a scan at or before S, once a map of scan S or later has
arrived (exact and deterministic, for lockstep simulation and replay, where the mapper publishes
a map per scan). With `distance: euclidean` maps are ignored.

Inside the goal's tolerance the finish rule (`finish.py`) decides: "reached" within
`finish_fraction` of the tolerance, or where the grid brings the robot no closer (the robot in
the goal's cell, the goal's cell not free or out of reach; the reason says which); otherwise the
sub-goal is the goal's cell, so the robot drives on and ends well inside the tolerance, with the
rest of it a margin for odometry error. `finish_fraction: 1` is the rule of recordings made before
(reached as soon as the estimated pose is within the tolerance): replay those with
`--param finish_fraction=1`.

Status values: "ok", "reached" (the robot is at the goal: the finish rule above), "no_goal" (no goal
received yet, or the goal was cancelled: a `Goal` with `cancel` set; reason "goal cancelled"),
"no_subgoal" (no reachable frontier cell: the robot is boxed in), "unreachable" (with
`distance: map`: no way to the goal on the known map). The first "unreachable" for a goal also
raises an `Event` of kind `goal_unreachable` (text: the reason), again after the goal has been
reachable in between. A new goal replaces the one in force at any time.

The goal in force is checkpointed (StageService): a restarted sub-goal service goes on with it;
maps are not (the next one comes within the mapper's publishing period).
"""
from __future__ import annotations

import collections
import math
from dataclasses import dataclass

import numpy as np

from antnav.messages import Event, Goal, Grid, Map, MessageError, SubGoal
from antnav.services.common.field import FieldCache, FieldError, GoalField, window_blocked
from antnav.services.common.grid import local_grid
from antnav.services.runtime.params import build_params, split_params
from antnav.services.runtime.stage import Input, StageService, StageSpec, by_stamp
from antnav.services.subgoal.cost import SubgoalParams, select_subgoal, warmup as compile_kernels
from antnav.services.subgoal.errors import GoalUnreachable, NoSubgoal
from antnav.services.subgoal.finish import finish

MAP_PAIRINGS = ("latest", "wait")


@dataclass(frozen=True)
class SubgoalStageParams:
    map_pairing: str = "latest"
    field_near_m: float = 3.0
    finish_fraction: float = 0.5  # reached within this fraction of the goal's tolerance (finish.py)

    def __post_init__(self):
        if self.map_pairing not in MAP_PAIRINGS:
            raise ValueError(f"map_pairing must be one of {MAP_PAIRINGS}, got {self.map_pairing!r}")
        if isinstance(self.field_near_m, bool) or not isinstance(self.field_near_m, (int, float)) \
                or not (math.isfinite(self.field_near_m) and self.field_near_m >= 0):
            raise ValueError(f"field_near_m must be a number >= 0, got {self.field_near_m!r}")
        if isinstance(self.finish_fraction, bool) or not isinstance(self.finish_fraction, (int, float)) \
                or not (math.isfinite(self.finish_fraction) and 0 <= self.finish_fraction <= 1):
            raise ValueError(f"finish_fraction must be a number in [0, 1], got {self.finish_fraction!r}")


def subgoal_message(grid: Grid, goal: Goal | None, params: SubgoalParams, stamp: int,
                    field: GoalField | None = None, map_stamp: int = 0,
                    finish_fraction: float = SubgoalStageParams.finish_fraction) -> SubGoal:
    """The algorithm of the stage: the sub-goal of one grid for the goal in force (and, with
    `distance: map`, the goal-distance field of the map of stamp `map_stamp` paired with the grid);
    inside the goal's tolerance, the finish rule with `finish_fraction` (finish.py)."""
    base = dict(stamp=stamp, source_stamp=grid.stamp, scan_stamp=grid.source_stamp,
                map_stamp=map_stamp if field is not None else 0)
    if goal is None or goal.cancel:  # a cancel is answered like no goal: the planner stops the robot
        return SubGoal(**base, status="no_goal", row=-1, col=-1, x=grid.x, y=grid.y, is_goal=False,
                       reason="goal cancelled" if goal is not None else "no goal received yet")
    where = dict(goal_x=goal.x, goal_y=goal.y)
    lg = local_grid(grid)
    end = finish(lg, (grid.x, grid.y), (goal.x, goal.y), goal.tolerance, finish_fraction)
    if end is not None and end.reached:
        return SubGoal(**base, **where, status="reached", row=-1, col=-1, x=goal.x, y=goal.y, is_goal=True,
                       reason=end.reason)
    if end is not None:  # inside the tolerance: on to the goal's own cell
        cx, cy = lg.cell_center(end.row, end.col)
        return SubGoal(**base, **where, status="ok", row=end.row, col=end.col, x=float(cx), y=float(cy),
                       is_goal=True)
    try:
        r = select_subgoal(lg, (grid.x, grid.y, grid.yaw), (goal.x, goal.y), params, field)
    except GoalUnreachable as exc:
        return SubGoal(**base, **where, status="unreachable", row=-1, col=-1, x=grid.x, y=grid.y, is_goal=False,
                       reason=exc.reason)
    except NoSubgoal as exc:
        return SubGoal(**base, **where, status="no_subgoal", row=-1, col=-1, x=grid.x, y=grid.y, is_goal=False,
                       reason=str(exc))
    candidates = np.column_stack([r.rows, r.cols, r.ds, r.theta1, r.theta2, r.nor_ds, r.nor_theta1,
                                  r.nor_theta2, r.cost]).astype(np.float32).reshape(-1, 9)
    return SubGoal(**base, **where, status="ok", row=int(r.row), col=int(r.col), x=float(r.x), y=float(r.y),
                   is_goal=bool(r.is_goal), candidates=candidates)


class SubgoalStage:
    """Holds the goal and the maps, pairs grids with maps, answers sub-goals; no transport."""

    def __init__(self, params: SubgoalParams, stage: SubgoalStageParams = SubgoalStageParams()):
        self.params, self.stage = params, stage
        self.goal: Goal | None = None
        self.maps: collections.deque[Map] = collections.deque(maxlen=16)
        self.waiting: collections.deque[Grid] = collections.deque(maxlen=8)
        self.cache: FieldCache | None = None
        self._blocked: tuple[int, np.ndarray] | None = None  # (map stamp, its blocked window)
        self._reported: int | None = None  # goal_id whose unreachability was reported
        self.bad_maps = 0

    @property
    def uses_map(self) -> bool:
        return self.params.distance == "map"

    @property
    def waits_for_maps(self) -> bool:
        return self.uses_map and self.stage.map_pairing == "wait"

    def warmup(self) -> None:
        """Compile the kernels, so that the first real grid meets its budget."""
        compile_kernels()

    def on_goal(self, goal: Goal, _now: int) -> list:
        self.goal = goal  # a new goal replaces the one in force, at any time
        return []

    def on_map(self, msg: Map, now: int) -> list:
        if not self.uses_map:
            return []
        if self.maps and msg.source_stamp < self.maps[-1].source_stamp:
            return []  # out of order: an older map says nothing new
        self.maps.append(msg)
        return self._flush(now)

    def on_grid(self, grid: Grid, now: int) -> list:
        self.waiting.append(grid)
        return self._flush(now)

    def _flush(self, now: int) -> list:
        out = []
        while self.waiting:
            grid = self.waiting[0]
            if not self.uses_map:
                msg = None
            elif self.stage.map_pairing == "latest":
                msg = self.maps[-1] if self.maps else None
            else:
                if not self.maps or self.maps[-1].source_stamp < grid.source_stamp:
                    break  # the map of this grid's scan has not arrived yet
                msg = next((m for m in reversed(self.maps) if m.source_stamp <= grid.source_stamp), None)
            self.waiting.popleft()
            out += self.compute(grid, msg, max(now, grid.stamp))
        return out

    def field_for(self, grid: Grid, msg: Map | None) -> GoalField | None:
        """The goal-distance field of `msg` for this grid's robot and the goal in force."""
        if msg is None or self.goal is None or self.goal.cancel:
            return None
        if self._blocked is None or self._blocked[0] != msg.stamp:
            self._blocked = (msg.stamp, window_blocked(msg.cells, msg.row0, msg.col0, msg.size))
        if self.cache is None:
            self.cache = FieldCache(int(math.ceil(self.stage.field_near_m / msg.resolution)))
        # the map cells under the grid, so that every candidate lies in the field's region
        n_rows, n_cols = grid.cells.shape
        c0 = int(np.floor((grid.origin_x - msg.origin_x) / msg.resolution))
        r0 = int(np.floor((grid.origin_y - msg.origin_y) / msg.resolution))
        c1 = int(np.ceil((grid.origin_x + (n_cols - 1) * grid.resolution - msg.origin_x) / msg.resolution)) + 1
        r1 = int(np.ceil((grid.origin_y + (n_rows - 1) * grid.resolution - msg.origin_y) / msg.resolution)) + 1
        return self.cache.field(self._blocked[1], msg.origin_x, msg.origin_y, msg.resolution,
                                (self.goal.x, self.goal.y), (grid.x, grid.y), keep=(r0, r1, c0, c1))

    def compute(self, grid: Grid, msg: Map | None, stamp: int) -> list:
        """The sub-goal of `grid` with the map `msg`, and the goal_unreachable Event when it is the
        first unreachable answer for the goal in force."""
        try:
            field = self.field_for(grid, msg)
        except (FieldError, MessageError):
            self.bad_maps += 1
            field = None  # a map that cannot be read: as if none had come
        sg = subgoal_message(grid, self.goal, self.params, stamp, field, msg.stamp if msg is not None else 0,
                             self.stage.finish_fraction)
        if sg.status == "unreachable" and self.goal is not None:
            if self._reported != self.goal.goal_id:
                self._reported = self.goal.goal_id
                event = Event(stamp=sg.stamp, source="subgoal", kind="goal_unreachable", severity="warning",
                              text=sg.reason, data={"goal_id": self.goal.goal_id, "goal_x": self.goal.x,
                                                    "goal_y": self.goal.y})
                return [sg, event]
        elif sg.status in ("ok", "reached"):
            self._reported = None
        return [sg]

    def health(self) -> dict:
        return {"maps": len(self.maps), "bad_maps": self.bad_maps, "waiting_grids": len(self.waiting),
                "field_recomputes": self.cache.recomputes if self.cache else 0}

    def snapshot(self) -> dict:
        """The goal in force (a few numbers): a restarted sub-goal service goes on with it."""
        g = self.goal
        goal = None if g is None else {"stamp": g.stamp, "x": g.x, "y": g.y, "tolerance": g.tolerance,
                                       "goal_id": g.goal_id, "cancel": g.cancel}
        return {"goal": goal, "reported": self._reported}

    def restore(self, state: dict) -> None:
        try:
            goal = state.get("goal")
            self.goal = None if goal is None else Goal(**goal)
            reported = state.get("reported")
            self._reported = None if reported is None else int(reported)
        except (AttributeError, TypeError, ValueError):  # MessageError is a ValueError
            self.goal, self._reported = None, None


def stage_from_params(values: dict, _seed: int = 0, where: str = "subgoal") -> SubgoalStage:
    own, _ = split_params(values, (), where)
    stage_keys = {"map_pairing", "field_near_m", "finish_fraction"}
    stage = build_params(SubgoalStageParams, {k: v for k, v in own.items() if k in stage_keys}, where)
    params = build_params(SubgoalParams, {k: v for k, v in own.items() if k not in stage_keys}, where)
    return SubgoalStage(params, stage)


def replay(stage: SubgoalStage, rec: dict):
    """Each recorded sub-goal recomputed, in order, from the grid and the map it names and the goal
    in force when it was recorded (the newest goal recorded before it); the stage keeps its field
    between grids, so the order is the recording's."""
    grids, maps = by_stamp(rec.get("grid", [])), by_stamp(rec.get("map", []))
    goals = rec.get("goal", [])
    for t, sg in rec.get("subgoal", []):
        grid, msg = grids.get(sg.source_stamp), maps.get(sg.map_stamp)
        if grid is None or (sg.map_stamp and msg is None):
            yield sg, None, f"its grid{' or map' if sg.map_stamp else ''} is not in the recording"
            continue
        goal = None
        for tg, g in goals:
            if tg > t:
                break
            goal = g
        stage.goal = goal
        yield sg, stage.compute(grid, msg, sg.stamp)[0], None


SUBGOAL = StageSpec(
    name="subgoal", description="grid + goal (+ map) -> sub-goal (normalised multi-constraint cost)",
    inputs=(Input("goal", Goal, "on_goal", check_age=False),
            Input("map", Map, "on_map", latest_only=lambda stage: not stage.waits_for_maps),
            Input("grid", Grid, "on_grid", latest_only=lambda stage: not stage.waits_for_maps)),
    outputs=(SubGoal, Event), build=stage_from_params, replay=replay,
    prepare=compile_kernels)


class SubgoalService(StageService):
    spec = SUBGOAL


if __name__ == "__main__":
    raise SystemExit(SubgoalService.cli())
