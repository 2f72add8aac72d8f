"""The grid-world episode runner: the paper's MATLAB simulation (section 4.1), in process.

The world is a known occupancy map of square cells (``True`` = obstacle,
indexed ``[row, col]`` with row 0 the *lowest* world y, as in
``antnav.services.common.grid``; ``load_occupancy`` flips a Moving AI file, whose first
row is the top one). The robot occupies one cell and, at every step:

1. "LiDAR": the cells of the ``(2 * lidar_radius + 1)`` square around the robot
   are revealed by ray casting on the grid from the robot's cell centre. The
   paper's radius of four cells "includes a total of 80 grid cells", i.e. the
   9 x 9 square less the robot's own cell, so the scanned area is the square
   (Chebyshev radius). A cell is seen when the segment between the two cell
   centres crosses no obstacle cell before it (sampled at 1/8 cell; a segment
   through a cell corner enters the diagonal cell); obstacles behind obstacles
   stay UNKNOWN. Cells outside the map are OCCUPIED walls.
2. A ``LocalGrid`` of that square is built: seen obstacles OCCUPIED, seen free
   cells FREE, the rest UNKNOWN, then the obstacles are expanded with
   perception's own routine (paper: the eight neighbours, Chebyshev radius 1)
   into EXPANDED cells.
3. With ``distance: map`` (the sub-goal default) the seen cells also go into the
   memory (``antnav.services.mapper.OccupancyMemory``, the mapper service's
   module: seen obstacles as hits, seen free cells as misses), and the
   goal-distance field of its map (``antnav.services.common.field``, recomputed
   when the map changes near the robot, as the sub-goal service does) is handed
   to the sub-goal. The sub-goal is chosen with
   ``antnav.services.subgoal.cost.select_subgoal`` (the paper's Eq. 2-4) for the
   robot's pose (cell centre, yaw = the heading of its last move). With
   ``distance: euclidean`` (the paper's tables) no memory is kept.
4. The planner (any ``Planner``) plans from the robot's cell to the sub-goal
   with an rng derived from ``(seed, step)``, so an episode is reproducible and
   each step's random stream is independent of the planning time. A planner of
   ``scope = "map"`` (the freespace reference) skips the sub-goal: it plans on
   the memory's whole map from the robot's cell to the goal.
5. The robot moves one cell along the sub-path (``follower.grid_step``; paper
   section 3.3, Step 6).

The episode ends when the robot is on the goal cell, when a move would enter
an obstacle or cut an obstacle's corner (a collision), when no sub-goal or no
sub-path is found (the planner's typed failure is kept), when the goal is
unreachable on the known map, or at the step limit.

Wall-clock time is read only to *measure* planning time for the tables; no
decision depends on it. Pure numpy; no transport imports.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from antnav.services.common.field import FieldCache, blocked_cells
from antnav.services.common.grid import FREE, OCCUPIED, UNKNOWN, LocalGrid, count_corners, path_length
from antnav.services.mapper import MapperParams, OccupancyMemory
from antnav.services.perception.expansion import EXPANSION_METRICS, expand_obstacles
from antnav.services.planner.base import Planner, PlannerError, PlanStatus
from antnav.services.planner.follower import grid_step
from antnav.services.sim.movingai import read_map
from antnav.services.sim.scenario import SCENARIO_DIR
from antnav.services.subgoal.cost import GoalUnreachable, NoSubgoal, SubgoalParams, select_subgoal

# The paper's simulation map (40 m square, 1.5 m cells) shipped with the simulator,
# with the start (bottom-left area) and goal (top-right area) used by the tables.
PAPER40_MAP = SCENARIO_DIR / "paper40.map"
PAPER40_CELL_SIZE = 1.5
PAPER40_START = (2, 2)  # (row, col), row 0 = bottom of the map
PAPER40_GOAL = (24, 24)

# Episode outcomes (EpisodeResult.reason).
REACHED = "reached"
COLLISION = "collision"
NO_SUBGOAL = "no_subgoal"
NO_PLAN = "no_plan"
UNREACHABLE = "unreachable"
STEP_LIMIT = "step_limit"


class EpisodeError(PlannerError, ValueError):
    """A malformed episode (bad map, start or goal on an obstacle, bad parameters)."""


@dataclass(frozen=True)
class EpisodeParams:
    """The simulated robot and sensor; defaults are the paper's simulation (section 4.1)."""

    lidar_radius: int = 4  # cells; the scanned square is (2r + 1) cells wide
    cell_size: float = 1.5  # metres per cell
    expansion_cells: int = 1  # obstacle margin, cells ("eight neighbours": 1, Chebyshev)
    expansion_metric: str = "chebyshev"
    max_steps: int = 300
    start_yaw: float | None = None  # rad; None: facing the goal
    memory_cells: int = 400  # side of the memory's window, cells (with distance: map)
    field_near_cells: int = 9  # a change of the map this close to the robot renews the field

    def __post_init__(self):
        for name in ("lidar_radius", "max_steps", "memory_cells", "field_near_cells"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise EpisodeError(f"EpisodeParams.{name} must be an integer >= 1, got {value!r}")
        if isinstance(self.expansion_cells, bool) or not isinstance(self.expansion_cells, int) \
                or not 0 <= self.expansion_cells < self.lidar_radius:
            raise EpisodeError(
                "EpisodeParams.expansion_cells must be an integer in [0, lidar_radius), "
                f"got {self.expansion_cells!r}"
            )
        if not (isinstance(self.cell_size, (int, float)) and math.isfinite(self.cell_size)
                and self.cell_size > 0):
            raise EpisodeError(f"EpisodeParams.cell_size must be a finite number > 0, got {self.cell_size!r}")
        if self.expansion_metric not in EXPANSION_METRICS:
            raise EpisodeError(
                f"EpisodeParams.expansion_metric must be one of {EXPANSION_METRICS}, "
                f"got {self.expansion_metric!r}"
            )
        if self.start_yaw is not None and not math.isfinite(self.start_yaw):
            raise EpisodeError(f"EpisodeParams.start_yaw must be finite or None, got {self.start_yaw!r}")


@dataclass(frozen=True)
class EpisodeResult:
    """What one episode did. Cells are ``(row, col)`` of the map; lengths per ``path_length``."""

    reached: bool
    reason: str  # one of REACHED, COLLISION, NO_SUBGOAL, NO_PLAN, UNREACHABLE, STEP_LIMIT
    detail: str  # human-readable cause (the planner's reason for NO_PLAN)
    steps: int  # moves made
    trajectory: np.ndarray  # (steps + 1, 2) int64, start first
    length_cells: float
    length_m: float
    corners: int  # count_corners of the executed trajectory
    subgoals: np.ndarray  # (n, 2) int64 map cells, one per planning step
    subpaths: tuple  # n (k, 2) int64 arrays in map cells (empty where planning failed)
    distance_to_goal_m: np.ndarray  # (steps + 1,) Euclidean robot-goal distance after each move
    plan_time_s: float  # total time inside planner.plan()
    plan_time_max_s: float  # slowest single plan() call
    subgoal_time_s: float  # total time inside select_subgoal()
    plan_failures: dict = field(default_factory=dict)  # PlanStatus value -> count
    map_time_s: float = 0.0  # total time updating the memory and its field
    field_recomputes: int = 0  # goal-distance fields computed (distance: map, or a map planner)
    # Per plan() call, in step order: the time inside it (s) and its PlanResult.info (the
    # planner's diagnostics, e.g. the ACO's best_score_history), for the benchmark's records.
    plan_times_s: tuple = ()
    plan_infos: tuple = ()


def load_occupancy(path: str | Path) -> np.ndarray:
    """A Moving AI ``.map`` as a bool obstacle map indexed ``[row, col]``, row 0 at the bottom.

    Uses the simulator's reader (``antnav.services.sim.movingai.read_map``) and flips
    the file's top-first rows (``world_row = H - 1 - file_row``).
    """
    return np.ascontiguousarray(~read_map(path).world_passable())


def _sight_lines(radius: int) -> tuple[np.ndarray, np.ndarray]:
    """For every offset of the square: the offsets a ray from the centre crosses before it.

    Returns ``(targets (n, 2), crossed (n, m, 2))``; rows of
    ``crossed`` are padded with ``(0, 0)``, the robot's own cell, which is never
    an obstacle while the episode runs.
    """
    targets, crossed = [], []
    for dr in range(-radius, radius + 1):
        for dc in range(-radius, radius + 1):
            if dr == 0 and dc == 0:
                continue
            n = 8 * max(abs(dr), abs(dc))
            t = np.arange(1, n) / n
            cells = np.floor(np.stack([t * dr, t * dc], axis=1) + 0.5).astype(np.int64)
            # Unique cells in ray order, without the two end cells.
            _, first = np.unique(cells, axis=0, return_index=True)
            cells = cells[np.sort(first)]
            keep = ~((cells == 0).all(axis=1) | ((cells[:, 0] == dr) & (cells[:, 1] == dc)))
            targets.append((dr, dc))
            crossed.append(cells[keep])
    width = max(len(c) for c in crossed)
    pad = np.zeros((len(crossed), width, 2), dtype=np.int64)
    for i, c in enumerate(crossed):
        pad[i, :len(c)] = c
    return np.array(targets, dtype=np.int64), pad


class GridLidar:
    """The runner's sensor: which cells of the square around a cell are seen, and the local grid."""

    def __init__(self, occupancy: np.ndarray, params: EpisodeParams):
        self.params = params
        r = params.lidar_radius
        self._radius = r
        # The map padded with walls, so windows near the edge need no special case.
        self._walls = np.pad(np.asarray(occupancy, dtype=bool), r, constant_values=True)
        self._inside = np.pad(np.ones(occupancy.shape, dtype=bool), r, constant_values=False)
        self._targets, self._crossed = _sight_lines(r)

    def is_wall(self, row: int, col: int) -> bool:
        """Whether map cell ``(row, col)`` is an obstacle; cells outside the map are walls."""
        r = self._radius
        if not (-r <= row < self._walls.shape[0] - r and -r <= col < self._walls.shape[1] - r):
            return True
        return bool(self._walls[row + r, col + r])

    def seen(self, robot: tuple[int, int]) -> np.ndarray:
        """The (2r + 1)-square of cell states around map cell ``robot``, before the expansion:
        seen obstacles (and the outside of the map) OCCUPIED, seen free cells FREE, the rest
        UNKNOWN; local cell (r, r) is the robot's."""
        r = self._radius
        row, col = robot
        window = self._walls[row:row + 2 * r + 1, col:col + 2 * r + 1]  # padded indices
        inside = self._inside[row:row + 2 * r + 1, col:col + 2 * r + 1]
        blocked = window[self._crossed[:, :, 0] + r, self._crossed[:, :, 1] + r].any(axis=1)
        seen = np.zeros(window.shape, dtype=bool)
        seen[r, r] = True
        seen[self._targets[~blocked, 0] + r, self._targets[~blocked, 1] + r] = True
        cells = np.full(window.shape, UNKNOWN, dtype=np.int8)
        cells[seen & ~window] = FREE
        cells[(seen & window) | ~inside] = OCCUPIED
        return cells

    def local_grid(self, robot: tuple[int, int], seen: np.ndarray | None = None) -> LocalGrid:
        """The expanded ``LocalGrid`` the robot builds at ``robot`` (a map cell); ``seen`` is
        ``self.seen(robot)`` when the caller has it already."""
        r = self._radius
        row, col = robot
        cells = self.seen(robot) if seen is None else seen
        cells = expand_obstacles(cells, self.params.expansion_cells, self.params.expansion_metric)
        s = self.params.cell_size
        return LocalGrid(
            cells=cells, resolution=s, origin_x=(col - r) * s, origin_y=(row - r) * s,
            robot_row=r, robot_col=r,
        )


class GridMemory:
    """The memory and field of one episode: the mapper's ``OccupancyMemory`` fed with the cells the
    runner's sensor sees, and the ``FieldCache`` the sub-goal service uses."""

    def __init__(self, params: EpisodeParams, start: tuple[int, int]):
        s = params.cell_size
        self.params = params
        self.memory = OccupancyMemory(
            MapperParams(resolution=s, size_cells=params.memory_cells, robot_radius=0.0, safety_distance=0.0),
            pose=(start[1] * s, start[0] * s))
        self.cache = FieldCache(params.field_near_cells)
        self.codes: np.ndarray | None = None

    def observe(self, robot: tuple[int, int], seen: np.ndarray) -> None:
        """Add the cells seen from map cell ``robot`` (``GridLidar.seen``); lattice = map cells."""
        r = self.params.lidar_radius
        s = self.params.cell_size
        offset = np.array([robot[0] - r, robot[1] - r])
        self.memory.observe(np.argwhere(seen == FREE) + offset, np.argwhere(seen == OCCUPIED) + offset,
                            (robot[1] * s, robot[0] * s))
        self.codes = self.memory.codes(self.params.expansion_cells, self.params.expansion_metric)

    def window_cell(self, cell: tuple[int, int]) -> tuple[int, int]:
        return cell[0] - self.memory.row_base, cell[1] - self.memory.col_base

    def field(self, robot: tuple[int, int], goal_xy: tuple[float, float]):
        """The goal-distance field of the map, computed again only if the map changed near the robot."""
        r = self.params.lidar_radius
        wr, wc = self.window_cell(robot)
        s = self.params.cell_size
        m = self.memory
        return self.cache.field(blocked_cells(self.codes), m.origin_x, m.origin_y, s, goal_xy,
                                (robot[1] * s, robot[0] * s), keep=(wr - r, wr + r + 1, wc - r, wc + r + 1))


def _check_map(occupancy, start, goal) -> tuple[np.ndarray, tuple[int, int], tuple[int, int]]:
    occ = np.asarray(occupancy)
    if occ.ndim != 2 or occ.size == 0 or occ.dtype != np.bool_:
        raise EpisodeError(f"occupancy must be a non-empty 2-D bool array, got {occ.dtype} {occ.shape}")
    out = []
    for what, point in (("start", start), ("goal", goal)):
        try:
            r, c = (int(v) for v in point)
        except (TypeError, ValueError):
            raise EpisodeError(f"{what} must be a (row, col) pair of integers, got {point!r}") from None
        if not (0 <= r < occ.shape[0] and 0 <= c < occ.shape[1]):
            raise EpisodeError(f"{what} {(r, c)} is outside the {occ.shape[0]}x{occ.shape[1]} map")
        if occ[r, c]:
            raise EpisodeError(f"{what} {(r, c)} is an obstacle")
        out.append((r, c))
    return occ, out[0], out[1]


def run_episode(
    occupancy: np.ndarray,
    start: tuple[int, int],
    goal: tuple[int, int],
    planner: Planner,
    subgoal_params: SubgoalParams,
    seed: int,
    params: EpisodeParams | None = None,
) -> EpisodeResult:
    """Drive one episode from ``start`` to ``goal`` on ``occupancy``; see the module docstring.

    The goal must lie outside every obstacle's margin (a goal in the margin is
    never FREE in the robot's grid, so it could never be reached): ``EpisodeError``.
    """
    params = params if params is not None else EpisodeParams()
    occ, start, goal = _check_map(occupancy, start, goal)
    lidar = GridLidar(occ, params)
    r = params.lidar_radius
    s = params.cell_size
    # The goal's own margin status does not depend on what is seen: check it once.
    goal_grid = lidar.local_grid(goal)
    if goal_grid.cells[r, r] != FREE:
        raise EpisodeError(f"goal {goal} lies in an obstacle's expanded margin")
    goal_xy = (goal[1] * s, goal[0] * s)
    if params.start_yaw is None:
        yaw = math.atan2(goal[0] - start[0], goal[1] - start[1])
    else:
        yaw = float(params.start_yaw)

    here = start
    trajectory = [here]
    subgoals, subpaths = [], []
    plan_ns = subgoal_ns = plan_ns_max = map_ns = 0
    plan_times, plan_infos = [], []
    failures: dict[str, int] = {}
    on_map = getattr(planner, "scope", "local") == "map"
    memory = GridMemory(params, start) if on_map or subgoal_params.distance == "map" else None
    reason, detail = STEP_LIMIT, f"goal not reached within {params.max_steps} steps"
    for step in range(params.max_steps):
        if here == goal:
            break
        seen = lidar.seen(here)
        grid = lidar.local_grid(here, seen)
        pose = (here[1] * s, here[0] * s, yaw)
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), step]))
        goal_field = None
        if memory is not None:
            t0 = time.perf_counter_ns()
            memory.observe(here, seen)
            if not on_map:
                goal_field = memory.field(here, goal_xy)
            map_ns += time.perf_counter_ns() - t0
        if on_map:
            # The reference plans on the whole memory to the goal; its path is in window cells.
            offset = np.array([memory.memory.row_base, memory.memory.col_base])
            subgoals.append(goal)
            t0 = time.perf_counter_ns()
            result = planner.plan(memory.codes, memory.window_cell(here), memory.window_cell(goal), rng)
            dt = time.perf_counter_ns() - t0
            if result.status is PlanStatus.NO_PATH:
                reason, detail = UNREACHABLE, result.reason
                subpaths.append(np.zeros((0, 2), dtype=np.int64))
                break
            path_map = result.cells + offset
            local = path_map - np.array([here[0] - r, here[1] - r])
        else:
            t0 = time.perf_counter_ns()
            try:
                sub = select_subgoal(grid, pose, goal_xy, subgoal_params, goal_field)
            except GoalUnreachable as exc:
                reason, detail = UNREACHABLE, exc.reason
                break
            except NoSubgoal as exc:
                reason, detail = NO_SUBGOAL, str(exc)
                break
            finally:
                subgoal_ns += time.perf_counter_ns() - t0
            sub_local = (int(sub.row), int(sub.col))
            subgoals.append((here[0] + sub_local[0] - r, here[1] + sub_local[1] - r))
            t0 = time.perf_counter_ns()
            result = planner.plan(grid.cells, (r, r), sub_local, rng)
            dt = time.perf_counter_ns() - t0
            local = result.cells
            path_map = result.cells + np.array([here[0] - r, here[1] - r])
        plan_ns += dt
        plan_ns_max = max(plan_ns_max, dt)
        plan_times.append(dt * 1e-9)
        plan_infos.append(result.info)
        if not result.ok or len(result.cells) < 2:
            subpaths.append(np.zeros((0, 2), dtype=np.int64))
            status = result.status.value
            failures[status] = failures.get(status, 0) + 1
            reason = NO_PLAN
            detail = f"{status}: {result.reason}" if not result.ok else "sub-path has no move"
            break
        subpaths.append(path_map)
        nr, nc = grid_step(local)
        nxt = (here[0] + nr - r, here[1] + nc - r)
        dr, dc = nxt[0] - here[0], nxt[1] - here[1]
        if max(abs(dr), abs(dc)) != 1:
            reason, detail = COLLISION, f"planner moved {here} -> {nxt}, not to a neighbour"
            break
        if lidar.is_wall(*nxt):
            reason, detail = COLLISION, f"moved into obstacle {nxt}"
            break
        if dr and dc and (lidar.is_wall(here[0] + dr, here[1]) or lidar.is_wall(here[0], here[1] + dc)):
            reason, detail = COLLISION, f"cut an obstacle corner moving {here} -> {nxt}"
            break
        yaw = math.atan2(dr, dc)
        here = nxt
        trajectory.append(here)
    if here == goal:
        reason, detail = REACHED, "goal cell reached"

    traj = np.array(trajectory, dtype=np.int64)
    d_goal = np.hypot(traj[:, 0] - goal[0], traj[:, 1] - goal[1]) * s
    length = path_length(traj)
    return EpisodeResult(
        reached=here == goal,
        reason=reason,
        detail=detail,
        steps=len(traj) - 1,
        trajectory=traj,
        length_cells=length,
        length_m=length * s,
        corners=count_corners(traj),
        subgoals=np.array(subgoals, dtype=np.int64).reshape(-1, 2),
        subpaths=tuple(subpaths),
        distance_to_goal_m=d_goal,
        plan_time_s=plan_ns * 1e-9,
        plan_time_max_s=plan_ns_max * 1e-9,
        subgoal_time_s=subgoal_ns * 1e-9,
        plan_failures=failures,
        map_time_s=map_ns * 1e-9,
        field_recomputes=memory.cache.recomputes if memory is not None else 0,
        plan_times_s=tuple(plan_times),
        plan_infos=tuple(plan_infos),
    )
