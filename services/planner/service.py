"""The planner service: `grid` + `subgoal` -> `path` and `cmd_vel`.

One service for every planner: `planner` (parameter) names it (improved_aco by default; aco,
astar, apf, bfo), `planner_params` is its parameter block, `follower` the follower's
(`FollowerParams`). Swapping planners is starting another planner process with another name.
The random generator of each plan is seeded from the service seed and the scan stamp, so a
replay of the same inputs gives the same path (DESIGN.md, time and determinism).
"""
from __future__ import annotations

import collections
import time

import numpy as np

from antnav.messages import CmdVel, Grid, Path, SubGoal
from antnav.services.common.grid import local_grid
from antnav.services.planner.follower import FollowerParams, follow
from antnav.services.planner.registry import DEFAULT_PLANNER, make_planner, planner_names
from antnav.services.runtime.config import ConfigError
from antnav.services.runtime.params import build_params, split_params
from antnav.services.runtime.stage import Input, StageService, StageSpec, by_stamp

STOP_REASONS = {"reached": "reached", "no_goal": "stop", "no_subgoal": "stop"}


def plan_rng(seed: int, scan_stamp: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), int(scan_stamp)])


class PlannerStage:
    """Pairs each sub-goal with its grid, plans, follows; no transport."""

    def __init__(self, name: str, planner, follower: FollowerParams, seed: int = 0):
        self.name, self.planner, self.follower, self.seed = name, planner, follower, seed
        self.grids: collections.OrderedDict[int, Grid] = collections.OrderedDict()
        self.waiting: collections.deque[SubGoal] = collections.deque(maxlen=8)
        self.prev_cmd = (0.0, 0.0)
        self.prev_scan_stamp: int | None = None
        self.failures: dict[str, int] = {}
        # A list here receives each plan's PlanResult.info (the planner's diagnostics); None (the
        # service) keeps nothing. The in-process runner sets it for the benchmark's records.
        self.plan_infos: list | None = None

    def warmup(self) -> None:
        """Compile the planner's kernels (numba) before the first grid arrives, where it has any."""
        _warm(self.planner)

    def on_grid(self, grid: Grid, stamp: int) -> list[Path | CmdVel]:
        self.grids[grid.stamp] = grid
        while len(self.grids) > 16:
            self.grids.popitem(last=False)
        return self._flush(stamp)

    def on_subgoal(self, sg: SubGoal, stamp: int) -> list[Path | CmdVel]:
        self.waiting.append(sg)
        return self._flush(stamp)

    def health(self) -> dict:
        return {"planner": self.name, **{f"fail_{k}": v for k, v in self.failures.items()}}

    def _flush(self, stamp: int) -> list[Path | CmdVel]:
        out = []
        while self.waiting and self.waiting[0].source_stamp in self.grids:
            sg = self.waiting.popleft()
            out.extend(self.compute(self.grids[sg.source_stamp], sg, max(stamp, sg.stamp)))
        return out

    def _dt(self, scan_stamp: int) -> float:
        if self.prev_scan_stamp is None or scan_stamp <= self.prev_scan_stamp:
            return 0.1
        return min(max((scan_stamp - self.prev_scan_stamp) / 1e9, 0.01), 0.5)

    def compute(self, grid: Grid, sg: SubGoal, stamp: int) -> tuple[Path, CmdVel]:
        """The algorithm of the stage: plan from the robot's cell to the sub-goal, then follow."""
        dt = self._dt(sg.scan_stamp)
        self.prev_scan_stamp = sg.scan_stamp
        base = dict(stamp=stamp, source_stamp=sg.stamp, scan_stamp=sg.scan_stamp, planner=self.name)
        empty_cells, empty_xy = np.zeros((0, 2), np.int32), np.zeros((0, 2), np.float32)
        if sg.status != "ok":
            path = Path(**base, status=sg.status, cells=empty_cells, waypoints=empty_xy, length=0.0, corners=0,
                        plan_time_us=0, reason=sg.reason)
            reason = STOP_REASONS.get(sg.status, "stop")
            self.prev_cmd = (0.0, 0.0)
            return path, CmdVel(stamp=stamp, source_stamp=sg.stamp, scan_stamp=sg.scan_stamp, v=0.0, omega=0.0,
                                reason=reason)
        t0 = time.perf_counter_ns()  # the plan time includes the seeding of the plan's generator, as before
        # a deterministic planner gets no generator (base.Planner); seeding one costs more than A*'s plan
        rng = None if getattr(self.planner, "deterministic", False) else plan_rng(self.seed, sg.scan_stamp)
        result = self.planner.plan(grid.cells, (grid.robot_row, grid.robot_col), (sg.row, sg.col), rng)
        plan_us = (time.perf_counter_ns() - t0) // 1000
        if self.plan_infos is not None:
            self.plan_infos.append(result.info)
        cells = np.asarray(result.cells, np.int32).reshape(-1, 2)
        xy = np.column_stack(local_grid(grid).cell_center(cells[:, 0], cells[:, 1])).astype(np.float32)
        path = Path(**base, status=result.status.value, cells=cells, waypoints=xy.reshape(-1, 2),
                    length=float(result.length) * grid.resolution, corners=int(result.corners),
                    plan_time_us=int(plan_us), reason=result.reason)
        if not result.ok:
            self.failures[result.status.value] = self.failures.get(result.status.value, 0) + 1
        v, w = follow(xy.astype(np.float64), (grid.x, grid.y, grid.yaw), self.prev_cmd, dt, self.follower)
        self.prev_cmd = (v, w)
        return path, CmdVel(stamp=stamp, source_stamp=sg.stamp, scan_stamp=sg.scan_stamp, v=float(v), omega=float(w),
                            reason="follow" if result.ok else "stop")


def stage_from_params(values: dict, seed: int = 0, where: str = "planner") -> PlannerStage:
    own, subs = split_params(values, ("planner_params", "follower"), where)
    name = own.pop("planner", DEFAULT_PLANNER)
    if own:
        raise ConfigError(f"{where}: unknown parameter(s) {', '.join(sorted(own))}; "
                          "known: planner, planner_params, follower")
    try:
        planner = make_planner(name, **subs["planner_params"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: {exc}") from None
    follower = build_params(FollowerParams, subs["follower"], f"{where}.follower")
    return PlannerStage(name, planner, follower, seed)


def replay(stage: PlannerStage, rec: dict):
    """Each recorded path (and the command that followed it) recomputed from the sub-goal it names
    and that sub-goal's grid."""
    grids, subgoals = by_stamp(rec.get("grid", [])), by_stamp(rec.get("subgoal", []))
    cmds = {c.source_stamp: c for _t, c in rec.get("cmd_vel", [])}
    for _t, path in rec.get("path", []):
        sg = subgoals.get(path.source_stamp)
        grid = grids.get(sg.source_stamp) if sg is not None else None
        if sg is None or grid is None:
            yield path, None, "its sub-goal or grid is not in the recording"
            continue
        new_path, new_cmd = stage.compute(grid, sg, path.stamp)
        yield path, new_path, None
        if sg.stamp in cmds:
            yield cmds[sg.stamp], new_cmd, None


def _warm(planner) -> None:
    warmup = getattr(planner, "warmup", None)
    if callable(warmup):
        warmup()


def warm_every_planner() -> None:
    """The kernels of every registered planner (a service forked from the fork server may run any)."""
    for name in planner_names():
        _warm(make_planner(name))


PLANNER = StageSpec(
    name="planner", description="grid + sub-goal -> path (improved ACO by default) and cmd_vel (shared follower)",
    inputs=(Input("grid", Grid, "on_grid"), Input("subgoal", SubGoal, "on_subgoal")),
    outputs=(Path, CmdVel), build=stage_from_params, replay=replay,
    prepare=warm_every_planner)


class PlannerService(StageService):
    spec = PLANNER


if __name__ == "__main__":
    raise SystemExit(PlannerService.cli())
