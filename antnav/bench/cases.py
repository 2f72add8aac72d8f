"""What the benchmark runs on: shipped scenarios, Moving AI ``.scen`` rows, grid maps.

A ``Case`` carries what each mode needs: a scenario mapping (the YAML form, so that ``--set``
can edit it and a distributed run can write it to a file) for the continuous world, and a
``GridCase`` (occupancy file, start and goal cells) for the grid world. ``picture`` is the
map as plain data for the figures, so that the report is drawn from ``results.json`` alone.

Moving AI rows (``movingai_cases``): ``count`` rows spread evenly over the non-trivial rows of
the ``.scen`` file, in file order (the files sort their rows by length bucket, so the spread
covers short and long problems). A row is trivial, and skipped, when

- its optimal length equals the octile distance between start and goal (no obstacle makes the
  shortest path bend around it: any planner heading for the goal is optimal), or
- the goal lies inside the square the robot scans from its start (Chebyshev distance <=
  the LiDAR radius in cells, 4): the first local grid already holds the goal.

Pure module: numpy, yaml and the simulator's readers.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from antnav.services.sim.movingai import read_map, read_scen
from antnav.services.sim.scenario import (Box, Circle, Polygon, Scenario, ScenarioError, Wall, load_scenario,
                                          scenario_from_dict)

TRIVIAL_LIDAR_RADIUS = 4  # cells: the grid world's scanned square (the paper's four cells)


@dataclass(frozen=True)
class GridCase:
    """A grid-world episode: map file, start and goal as (row, col) with row 0 at the bottom."""

    map_path: str
    start: tuple[int, int]
    goal: tuple[int, int]
    cell_size: float
    episode: dict = field(default_factory=dict)  # EpisodeParams defaults of this case
    optimal_length_m: float | None = None


@dataclass(frozen=True)
class Case:
    id: str  # unique in a run: the scenario name, or "<map stem>#<row>"
    group: str  # what the report groups by: the scenario, or the map
    source: dict  # how to name it again: {"scenario": ...} or {"map", "scen", "row", "cell"} or {"preset": ...}
    scenario: dict | None = None  # scenario mapping (continuous modes)
    base_dir: str | None = None  # where the mapping's relative file names resolve
    grid: GridCase | None = None  # grid-world form (gridworld mode)
    optimal_length_m: float | None = None  # continuous optimum, when known up front (Moving AI)
    default_mode: str = "stack"

    def build_scenario(self, data: dict | None = None) -> Scenario:
        return scenario_from_dict(data if data is not None else self.scenario,
                                  base_dir=Path(self.base_dir) if self.base_dir else None)


def scenario_case(name_or_path: str) -> Case:
    """A shipped scenario by name, or a scenario YAML file (validated now, not in a worker)."""
    scenario = load_scenario(name_or_path)
    data = yaml.safe_load(Path(scenario.source).read_text(encoding="utf-8"))
    grid = _grid_from_scenario(scenario) if scenario.map is not None and not scenario.obstacles else None
    return Case(id=scenario.name, group=scenario.name, source={"scenario": str(name_or_path)}, scenario=data,
                base_dir=str(Path(scenario.source).parent), grid=grid, default_mode="stack")


def _grid_from_scenario(sc: Scenario) -> GridCase:
    """The grid-world form of a map-only scenario: start and goal snapped to the map's cells."""
    m = sc.map
    s = m.cell_size
    cells = []
    for x, y in ((sc.start.x, sc.start.y), (sc.goal.x, sc.goal.y)):
        cells.append((int(round(y / s)), int(round(x / s))))
    return GridCase(map_path=str(m.movingai), start=cells[0], goal=cells[1], cell_size=s,
                    episode={"cell_size": s})


def is_trivial(entry, lidar_radius: int = TRIVIAL_LIDAR_RADIUS) -> bool:
    dx, dy = abs(entry.goal_x - entry.start_x), abs(entry.goal_y - entry.start_y)
    octile = max(dx, dy) + (math.sqrt(2) - 1) * min(dx, dy)
    return entry.optimal_length <= octile + 1e-6 or max(dx, dy) <= lidar_radius


@functools.lru_cache(maxsize=32)
def _scen(path: str):
    return read_scen(path)


def select_rows(scen_path: str, count: int, lidar_radius: int = TRIVIAL_LIDAR_RADIUS) -> list[int]:
    """``count`` row indices spread evenly over the non-trivial rows of a ``.scen`` file."""
    entries = _scen(str(scen_path))
    keep = [i for i, e in enumerate(entries) if not is_trivial(e, lidar_radius)]
    if count >= len(keep):
        return keep
    picks = np.unique(np.round(np.linspace(0, len(keep) - 1, count)).astype(int))
    return [keep[i] for i in picks]


def movingai_case(map_path: str, scen_path: str, row: int, cell: float) -> Case:
    """One ``.scen`` row: grid world with a point robot and no expansion; a matching continuous scenario."""
    map_path, scen_path = str(Path(map_path).resolve()), str(Path(scen_path).resolve())
    entries = _scen(scen_path)
    if not 0 <= row < len(entries):
        raise ScenarioError(f"{scen_path}: row {row} is outside 0..{len(entries) - 1}")
    e = entries[row]
    grid_map = read_map(map_path)
    if (e.width, e.height) != (grid_map.width, grid_map.height):
        raise ScenarioError(f"{scen_path}: row {row} is for a {e.width}x{e.height} map, "
                            f"{Path(map_path).name} is {grid_map.width}x{grid_map.height}")
    h = grid_map.height
    optimum = e.optimal_length * cell
    # Continuous form: the map's own cells as the local grid (9 x 9, the LiDAR reaching its
    # corners), a small robot and no expansion, as in the grid world.
    scenario = {
        "name": f"{Path(map_path).stem}-{row}",
        "description": f"Moving AI {Path(map_path).name}, row {row} of {Path(scen_path).name}",
        "map": {"movingai": map_path, "cell_size": cell, "scen": scen_path, "entry": row},
        "robot": {"radius": round(min(0.203, 0.2 * cell), 4)},
        "lidar": {"beams": 720, "fov_deg": 360, "range_max": round(4 * cell * math.sqrt(2) + 0.05, 3)},
        "time_limit_s": round(60.0 + 3.0 * optimum / 0.4, 1),
        "stack": {"perception": {"resolution": cell, "grid_cells": 9, "robot_radius": 0.0,
                                 "safety_distance": 0.0, "expansion_metric": "chebyshev"}},
    }
    steps = max(300, int(math.ceil(4 * e.optimal_length)))
    grid = GridCase(map_path=map_path, start=(h - 1 - e.start_y, e.start_x), goal=(h - 1 - e.goal_y, e.goal_x),
                    cell_size=cell, optimal_length_m=optimum,
                    episode={"cell_size": cell, "expansion_cells": 0, "max_steps": steps})
    return Case(id=f"{Path(map_path).stem}#{row}", group=Path(map_path).stem,
                source={"map": map_path, "scen": scen_path, "row": row, "cell": cell},
                scenario=scenario, base_dir=str(Path(map_path).parent), grid=grid,
                optimal_length_m=optimum, default_mode="gridworld")


# --------------------------------------------------------------------------- pictures


def _grid_rows(map_path: str) -> list[str]:
    m = read_map(map_path)
    return ["".join("." if p else "@" for p in row) for row in m.passable]


def _shape_rings(shape) -> list:
    if isinstance(shape, Wall):
        shape = shape.as_box()
    if isinstance(shape, Box):
        return [[round(x, 4), round(y, 4)] for x, y in shape.corners()]
    if isinstance(shape, Polygon):
        return [[round(x, 4), round(y, 4)] for x, y in shape.points]
    return []


def picture(case: Case, mode: str) -> dict[str, Any]:
    """The map of ``case`` as plain data: grid rows (file order, top first), shapes, start, goal."""
    out: dict[str, Any] = {"group": case.group, "source": case.source}
    if mode == "gridworld" and case.grid is not None:
        g = case.grid
        out.update(grid={"rows": _grid_rows(g.map_path), "cell_size": g.cell_size},
                   start=[g.start[1] * g.cell_size, g.start[0] * g.cell_size],
                   goal=[g.goal[1] * g.cell_size, g.goal[0] * g.cell_size], tolerance=0.0)
        return out
    sc = case.build_scenario()
    if sc.map is not None:
        out["grid"] = {"rows": _grid_rows(str(sc.map.movingai)), "cell_size": sc.map.cell_size}
    out["polygons"] = [r for r in (_shape_rings(s) for s in sc.obstacles) if r]
    out["circles"] = [[*s.center, s.radius] for s in sc.obstacles if isinstance(s, Circle)]
    out["movers"] = [[list(p) for p in m.waypoints] if m.waypoints else [list(m.center)]
                     for m in sc.moving_obstacles]
    out.update(start=[sc.start.x, sc.start.y], goal=[sc.goal.x, sc.goal.y], tolerance=sc.goal.tolerance)
    return out
