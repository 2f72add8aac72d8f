"""The sub-goal service: `grid` + `goal` (+ `map`) -> `subgoal` (the multi-constraint cost, Eq. 2-4).

The pose is the one the grid was built at (carried in the Grid message), so the sub-goal is
consistent with the cells it was chosen from. Parameters: the fields of `SubgoalParams`, plus
`map_pairing` and `field_near_m` (`SubgoalStageParams`).

With `distance: map` (the default) ds comes from the goal-distance field of the mapper's `Map`
(docs/mapping.md); the field is computed again only when the goal changes, the map's window moves,
or the map changes within `field_near_m` of the robot. `map_pairing`: "latest" uses the newest map
received (real time; before the first map nothing is known beyond the grid); "wait" answers the
grid of scan S with the newest map of a scan at or before S, once a map of scan S or later has
arrived (exact and deterministic, for lockstep simulation and replay, where the mapper publishes
a map per scan).

Status values: "ok", "reached" (the robot is within the goal tolerance), "no_goal" (no goal
received yet), "no_subgoal" (no reachable frontier cell: the robot is boxed in), "unreachable"
(with `distance: map`: no way to the goal on the known map). The first "unreachable" for a goal
also raises an `Event` of kind `goal_unreachable` (text: the reason), again after the goal has
been reachable in between.
"""
from __future__ import annotations

import collections
import logging
import math
from dataclasses import dataclass

import numpy as np

from antnav.messages import Event, Goal, Grid, Map, SubGoal
from antnav.services.common.field import FieldCache, FieldError, GoalField, window_blocked
from antnav.services.common.grid import LocalGrid
from antnav.services.runtime import Service
from antnav.services.runtime.params import build_params, split_params
from antnav.services.subgoal.cost import SubgoalParams, select_subgoal, warmup
from antnav.services.subgoal.errors import GoalUnreachable, NoSubgoal

MAP_PAIRINGS = ("latest", "wait")


@dataclass(frozen=True)
class SubgoalStageParams:
    map_pairing: str = "latest"
    field_near_m: float = 3.0

    def __post_init__(self):
        if self.map_pairing not in MAP_PAIRINGS:
            raise ValueError(f"map_pairing must be one of {MAP_PAIRINGS}, got {self.map_pairing!r}")
        if isinstance(self.field_near_m, bool) or not isinstance(self.field_near_m, (int, float)) \
                or not (math.isfinite(self.field_near_m) and self.field_near_m >= 0):
            raise ValueError(f"field_near_m must be a number >= 0, got {self.field_near_m!r}")


def local_grid(grid: Grid) -> LocalGrid:
    return LocalGrid(cells=grid.cells, resolution=grid.resolution, origin_x=grid.origin_x, origin_y=grid.origin_y,
                     robot_row=grid.robot_row, robot_col=grid.robot_col)


def subgoal_message(grid: Grid, goal: Goal | None, params: SubgoalParams, stamp: int,
                    field: GoalField | None = None) -> SubGoal:
    """The algorithm of the stage: the sub-goal of one grid for the goal in force."""
    base = dict(stamp=stamp, source_stamp=grid.stamp, scan_stamp=grid.scan_stamp or grid.source_stamp)
    if goal is None:
        return SubGoal(**base, status="no_goal", row=-1, col=-1, x=grid.x, y=grid.y, is_goal=False,
                       reason="no goal received yet")
    where = dict(goal_x=goal.x, goal_y=goal.y)
    if math.hypot(goal.x - grid.x, goal.y - grid.y) <= goal.tolerance:
        return SubGoal(**base, **where, status="reached", row=-1, col=-1, x=goal.x, y=goal.y, is_goal=True)
    try:
        r = select_subgoal(local_grid(grid), (grid.x, grid.y, grid.yaw), (goal.x, goal.y), params, field)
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
        self.events: list[Event] = []  # goal_unreachable events for the service to publish
        self._reported: int | None = None  # goal_id whose unreachability was reported
        self.bad_maps = 0

    @property
    def uses_map(self) -> bool:
        return self.params.distance == "map"

    def add_goal(self, goal: Goal) -> None:
        self.goal = goal

    def add_map(self, msg: Map, stamp: int) -> list[SubGoal]:
        if self.maps and msg.scan_stamp < self.maps[-1].scan_stamp:
            return []  # out of order: an older map says nothing new
        self.maps.append(msg)
        return self._flush(stamp)

    def add_grid(self, grid: Grid, stamp: int) -> list[SubGoal]:
        self.waiting.append(grid)
        return self._flush(stamp)

    def _flush(self, stamp: int) -> list[SubGoal]:
        out = []
        while self.waiting:
            grid = self.waiting[0]
            scan = grid.scan_stamp or grid.source_stamp
            if not self.uses_map:
                msg = None
            elif self.stage.map_pairing == "latest":
                msg = self.maps[-1] if self.maps else None
            else:
                if not self.maps or self.maps[-1].scan_stamp < scan:
                    break  # the map of this grid's scan has not arrived yet
                msg = next((m for m in reversed(self.maps) if m.scan_stamp <= scan), None)
            self.waiting.popleft()
            out.append(self.compute(grid, msg, max(stamp, grid.stamp)))
        return out

    def field_for(self, grid: Grid, msg: Map | None) -> GoalField | None:
        """The goal-distance field of `msg` for this grid's robot and the goal in force."""
        if msg is None or self.goal is None:
            return None
        if self._blocked is None or self._blocked[0] != msg.stamp:
            try:
                self._blocked = (msg.stamp, window_blocked(msg.cells, msg.row0, msg.col0, msg.size))
            except FieldError:
                self.bad_maps += 1
                raise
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

    def compute(self, grid: Grid, msg: Map | None, stamp: int) -> SubGoal:
        try:
            field = self.field_for(grid, msg)
        except FieldError:
            field = None  # a map that cannot be read: as if none had come
        sg = subgoal_message(grid, self.goal, self.params, stamp, field)
        if sg.status == "unreachable" and self.goal is not None:
            if self._reported != self.goal.goal_id:
                self._reported = self.goal.goal_id
                self.events.append(Event(stamp=sg.stamp, source="subgoal", kind="goal_unreachable",
                                         severity="warning", text=sg.reason,
                                         data={"goal_id": self.goal.goal_id, "goal_x": self.goal.x,
                                               "goal_y": self.goal.y}))
        elif sg.status in ("ok", "reached"):
            self._reported = None
        return sg

    def take_events(self) -> list[Event]:
        events, self.events = self.events, []
        return events


def stage_from_params(values: dict, where: str = "subgoal") -> SubgoalStage:
    own, _ = split_params(values, (), where)
    stage_keys = {"map_pairing", "field_near_m"}
    stage = build_params(SubgoalStageParams, {k: v for k, v in own.items() if k in stage_keys}, where)
    params = build_params(SubgoalParams, {k: v for k, v in own.items() if k not in stage_keys}, where)
    return SubgoalStage(params, stage)


class SubgoalService(Service):
    name = "subgoal"
    description = "grid + goal (+ map) -> sub-goal (normalised multi-constraint cost)"

    def setup(self) -> None:
        self.stage = stage_from_params(self.config.params)
        warmup()  # compile the kernels so that the first real grid meets its budget
        self.subscribe("goal", Goal, self.stage.add_goal, check_age=False)
        exact = self.stage.stage.map_pairing == "wait"
        self.subscribe("grid", Grid, self.on_grid, latest_only=not exact)
        if self.stage.uses_map:
            self.subscribe("map", Map, self.on_map, latest_only=not exact)

    def _emit(self, subgoals: list[SubGoal]) -> None:
        for sg in subgoals:
            self.publish("subgoal", sg)
        for event in self.stage.take_events():
            self.log(logging.WARNING, "goal_unreachable", f"subgoal: goal unreachable: {event.text}")
            self.publish("event", event)

    def on_grid(self, grid: Grid) -> None:
        self._emit(self.stage.add_grid(grid, self.now_ns()))

    def on_map(self, msg: Map) -> None:
        self._emit(self.stage.add_map(msg, self.now_ns()))

    def health_extra(self) -> dict:
        cache = self.stage.cache
        return {"maps": len(self.stage.maps), "bad_maps": self.stage.bad_maps,
                "field_recomputes": cache.recomputes if cache else 0}


if __name__ == "__main__":
    raise SystemExit(SubgoalService.cli())
