"""An antnav planner plug-in: breadth-first search, fewest moves, on the local grid.

What a planner package needs: a class with a ``name``, its frozen parameter dataclass as
``Params``, ``plan(cells, start, goal, rng) -> PlanResult``, and an entry point in the group
``antnav.planners`` (see pyproject.toml). The base module's helpers give the shared rules:
which endpoints are refused, which cells may be used.
"""
from __future__ import annotations

import collections
from dataclasses import dataclass

import numpy as np

from antnav.services.common.grid import MOVES
from antnav.services.planner.base import PlanResult, PlanStatus, traversable, validate_endpoints


@dataclass(frozen=True)
class BreadthFirstParams:
    max_expansions: int = 100_000


class BreadthFirst:
    name = "bfs_example"
    Params = BreadthFirstParams

    def __init__(self, params: BreadthFirstParams):
        self.params = params

    def plan(self, cells, start, goal, rng: np.random.Generator) -> PlanResult:
        failure = validate_endpoints(cells, start, goal)
        if failure is not None:
            return failure
        mask = traversable(cells, start)
        start, goal = (int(start[0]), int(start[1])), (int(goal[0]), int(goal[1]))
        parent = {start: None}
        queue = collections.deque([start])
        expansions = 0
        while queue and expansions < self.params.max_expansions:
            here = queue.popleft()
            expansions += 1
            if here == goal:
                path = []
                while here is not None:
                    path.append(here)
                    here = parent[here]
                return PlanResult.success(np.array(path[::-1]), iterations=expansions)
            for dr, dc in MOVES:
                r, c = here[0] + int(dr), here[1] + int(dc)
                if not (0 <= r < mask.shape[0] and 0 <= c < mask.shape[1]) or not mask[r, c] or (r, c) in parent:
                    continue
                if dr and dc and not (mask[here[0] + dr, here[1]] and mask[here[0], here[1] + dc]):
                    continue  # no corner cutting, as every antnav planner
                parent[(r, c)] = here
                queue.append((r, c))
        return PlanResult.failure(PlanStatus.NO_PATH, f"goal {goal} not reached from {start}", iterations=expansions)
