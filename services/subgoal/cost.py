"""The multi-constraint cost of section 3.2 (Eq. 2-4) and the choice of the sub-goal.

For every candidate cell j (the reachable frontier, ``frontier.py``) with centre P_j, robot
pose (x_r, y_r, psi_r) and goal P_goal:

* ``ds(j) = |P_goal - P_j|``, the Euclidean distance from the cell centre to the goal;
* ``theta1(j) = |wrap(atan2(P_j - P_robot) - psi_r)|``, how far the robot must turn from its
  heading to face the cell;
* ``theta2(j)``, one of three readings (``theta2_mode``), because Eq. 2 writes
  theta2(P_robot, P_grid) while the text defines it from the cell to the goal:

  - ``"cell_to_goal"`` (default): ``|wrap(atan2(P_goal - P_j) - atan2(P_j - P_robot))|``, the
    turn the robot would make at the cell to head on to the goal;
  - ``"goal_bearing"``: ``|wrap(atan2(P_goal - P_j) - atan2(P_goal - P_robot))|``, how far the
    cell-to-goal bearing differs from the robot-to-goal bearing;
  - ``"literal"``: Eq. 2 read as written, theta2(P_robot, P_grid):
    ``|wrap(atan2(P_j - P_robot) - atan2(P_goal - P_robot))|``, the angle at the robot between
    the cell and the goal.

  The default follows the text ("the deviation of the selected grid unit from the goal") and
  the stated purpose of the angle terms (path smoothness): it is small exactly when the
  robot-to-cell leg and the cell-to-goal leg are in line.

Angles are wrapped to (-pi, pi] before the absolute value, so every angle term is in [0, pi].
A cell whose centre is the goal has theta2 = 0 (no turn is left to make).

Eq. 3 normalises each term by its sum over the candidates (a term whose sum is zero is 0 for
every candidate), and Eq. 4 takes ``F = beta nor(theta1) + alpha nor(ds) + omega nor(theta2)``
(alpha weighs distance, beta theta1, omega theta2). The minimum wins. Costs within 1e-12
(relative) of the minimum tie; ties go to the lowest ds, then the lowest row, then the lowest
column, so the choice is deterministic. If the goal itself lies in a reachable FREE cell of the
square, that cell is the sub-goal.

``distance`` (``SubgoalParams``) chooses what ds measures:

* ``"euclidean"``: the paper's straight-line ds above (used for the paper's tables);
* ``"map"`` (default): ds is the length of the shortest way from the robot to the goal through
  the cell, on what the robot has seen: the local path cost from the robot's cell to the cell
  inside the grid plus the goal-distance field of the memory's map at the cell
  (``antnav.services.common.field``, unknown cells assumed free), as D* Lite ranks its moves.
  Every reachable FREE cell of the grid is a candidate (``map_candidates="reachable"``; the goal
  among them), and the angle terms only break ties: the sub-goal is chosen by Eq. 4 among the
  candidates whose ds is within ``map_slack_cells`` of the least ds, preferring the farthest one
  straight along a grid axis from the robot (``straight_first``), and theta2 defaults to the turn onto the
  field's way down at the cell (``theta2_mode="field"``); the bearings of theta1 and theta2 are
  measured from the centre of the robot's cell. Remaining ties go to the cell farthest along the
  local path. docs/mapper.md gives the argument that with this choice a robot in a
  static world reaches every goal it can reach, and the measurements behind each choice.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from antnav.services.common.field import GoalField, goal_distance
from antnav.services.common.grid import EXPANDED, FREE, LocalGrid
from antnav.services.common.reach import reachable
from antnav.services.subgoal.errors import GoalUnreachable, NoSubgoal, SubgoalError
from antnav.services.subgoal.frontier import frontier

DISTANCES = ("map", "euclidean")
THETA2_MODES = ("cell_to_goal", "goal_bearing", "literal", "field")
MAP_CANDIDATES = ("reachable", "frontier")

# Relative tolerance under which two costs count as equal for the tie-break.
_TIE_RTOL = 1e-12


@dataclass(frozen=True)
class SubgoalParams:
    """Weights of Eq. 4 (the paper's Table 1 group 1 by default), what ds measures, and theta2.

    distance: "map" (default) or "euclidean" (the paper's), see the module docstring.
    theta2_mode: one of ``THETA2_MODES``; None means "field" with ``distance="map"`` and
        "cell_to_goal" with "euclidean". "field" needs ``distance="map"``.
    map_candidates: with "map", "reachable" (default): every reachable FREE cell but the robot's
        own; "frontier": the paper's candidates (the frontier), the goal cell first if reachable.
    straight_first: with "map", among the least-ds candidates the farthest one in the robot's row
        or column wins if it is at least ``straight_min_m`` away (of the shortest ways, the one
        that moves straight first, as far as it stays shortest). The minimum keeps a robot on a
        fine lattice from turning for a straight stretch of a cell or two; on cells of 0.5 m or
        more every straight stretch counts.
    map_slack_cells: with "map", the candidates whose ds exceeds the least ds by at most this many
        cells of the grid compete on the full Eq. 4 cost; the others are out. Below 1 the robot
        still gains on the goal at every step (docs/mapper.md).
    """

    alpha: float = 4.0  # weight of nor(ds)
    beta: float = 1.8  # weight of nor(theta1)
    omega: float = 1.0  # weight of nor(theta2)
    theta2_mode: str | None = None
    distance: str = "map"
    map_candidates: str = "reachable"
    straight_first: bool = True
    straight_min_m: float = 0.5
    map_slack_cells: float = 0.0

    def __post_init__(self) -> None:
        for name in ("alpha", "beta", "omega", "map_slack_cells", "straight_min_m"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
                raise SubgoalError(f"{name} must be a number, got {value!r}")
            if not (math.isfinite(value) and value >= 0):
                raise SubgoalError(f"{name} must be finite and >= 0, got {value}")
        if self.distance not in DISTANCES:
            raise SubgoalError(f"distance must be one of {DISTANCES}, got {self.distance!r}")
        if self.theta2_mode is not None and self.theta2_mode not in THETA2_MODES:
            raise SubgoalError(f"theta2_mode must be one of {THETA2_MODES}, got {self.theta2_mode!r}")
        if self.map_candidates not in MAP_CANDIDATES:
            raise SubgoalError(f"map_candidates must be one of {MAP_CANDIDATES}, got {self.map_candidates!r}")
        if not isinstance(self.straight_first, (bool, np.bool_)):
            raise SubgoalError(f"straight_first must be true or false, got {self.straight_first!r}")
        if self.theta2_mode == "field" and self.distance != "map":
            raise SubgoalError('theta2_mode "field" reads the map\'s distance field: it needs distance "map"')

    @property
    def theta2(self) -> str:
        """The theta2 reading in force (``theta2_mode`` with its default resolved)."""
        if self.theta2_mode is not None:
            return self.theta2_mode
        return "field" if self.distance == "map" else "cell_to_goal"


@dataclass(frozen=True)
class SubgoalResult:
    """The chosen sub-goal and the cost terms of every candidate.

    ``row``, ``col`` is the sub-goal cell and ``x``, ``y`` its centre in the world frame;
    ``is_goal`` says the sub-goal is the goal's own cell. ``index`` is the sub-goal's position in
    the candidate arrays, or -1 when it is the goal cell and not a frontier cell.
    The arrays (one entry per candidate, in row-major cell order) are the raw terms ``ds``,
    ``theta1``, ``theta2``, their Eq. 3 normalisations and the Eq. 4 ``cost``.
    """

    row: int
    col: int
    x: float
    y: float
    is_goal: bool
    index: int
    rows: np.ndarray
    cols: np.ndarray
    ds: np.ndarray
    theta1: np.ndarray
    theta2: np.ndarray
    nor_ds: np.ndarray
    nor_theta1: np.ndarray
    nor_theta2: np.ndarray
    cost: np.ndarray


def wrap(angle):
    """Angles wrapped to (-pi, pi]."""
    a = np.asarray(angle, dtype=np.float64)
    w = np.mod(a + np.pi, 2.0 * np.pi) - np.pi
    return np.where(w == -np.pi, np.pi, w)


def cost_terms(
    xs: np.ndarray, ys: np.ndarray, pose, goal, theta2_mode: str = "cell_to_goal"
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(ds, theta1, theta2)`` of cells centred at ``(xs, ys)`` (the terms of Eq. 2, Euclidean ds).

    ``theta2_mode`` "field" is read here as "cell_to_goal" (without a map, the way down the
    free-space field is the way to the goal).
    """
    if theta2_mode not in THETA2_MODES:
        raise SubgoalError(f"theta2_mode must be one of {THETA2_MODES}, got {theta2_mode!r}")
    if theta2_mode == "field":
        theta2_mode = "cell_to_goal"
    x, y, yaw = pose
    gx, gy = goal
    xs = np.asarray(xs, dtype=np.float64)
    ys = np.asarray(ys, dtype=np.float64)
    ds = np.hypot(gx - xs, gy - ys)
    to_cell = np.arctan2(ys - y, xs - x)
    theta1 = np.abs(wrap(to_cell - yaw))
    if theta2_mode == "cell_to_goal":
        theta2 = np.abs(wrap(np.arctan2(gy - ys, gx - xs) - to_cell))
    elif theta2_mode == "goal_bearing":
        theta2 = np.abs(wrap(np.arctan2(gy - ys, gx - xs) - math.atan2(gy - y, gx - x)))
    else:
        theta2 = np.abs(wrap(to_cell - math.atan2(gy - y, gx - x)))
    if theta2_mode != "literal":
        theta2 = np.where(ds == 0.0, 0.0, theta2)
    return ds, theta1, theta2


def normalise(term: np.ndarray) -> np.ndarray:
    """Eq. 3: each value over the sum of all values; all zeros when the sum is zero."""
    t = np.asarray(term, dtype=np.float64)
    total = float(np.sum(t))
    if total == 0.0:
        return np.zeros_like(t)
    return t / total


def map_distance(grid: LocalGrid, reach: np.ndarray, rows: np.ndarray, cols: np.ndarray, xs: np.ndarray,
                 ys: np.ndarray, goal, field: GoalField | None) -> np.ndarray:
    """ds of ``distance: map``, m: the shortest path from the robot's cell to each cell inside the
    grid (through ``reach``) plus the goal-distance field at the cell; inf where the field has no
    way on. Without a field (no map yet) the field is the free-space one, the octile distance."""
    seeds = np.full(reach.shape, np.inf)
    seeds[int(grid.robot_row), int(grid.robot_col)] = 0.0
    local = goal_distance(reach, seeds)[rows, cols] * grid.resolution
    if field is not None:
        return local + field.value(xs, ys), local
    dx, dy = np.abs(goal[0] - xs), np.abs(goal[1] - ys)
    return local + np.maximum(dx, dy) + (math.sqrt(2.0) - 1.0) * np.minimum(dx, dy), local


def _unreachable_reason(field: GoalField | None, goal) -> str:
    where = f"({goal[0]:.2f}, {goal[1]:.2f})"
    if field is not None and field.goal_blocked:
        return f"the goal {where} lies in an obstacle or its safety margin on the known map"
    return f"no way to the goal {where} on the known map: it is walled off from the robot"


def _check_point(value, what: str, size: int) -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise SubgoalError(f"{what} must be a tuple of {size} numbers, got {value!r}") from None
    if len(out) != size or not all(math.isfinite(v) for v in out):
        raise SubgoalError(f"{what} must be {size} finite numbers, got {value!r}")
    return out


def select_subgoal(
    grid: LocalGrid, pose, goal, params: SubgoalParams = SubgoalParams(), field: GoalField | None = None
) -> SubgoalResult:
    """Eq. 4: the candidate cell of least cost, or the goal cell if it is reachable and FREE.

    ``pose`` = (x, y, yaw) and ``goal`` = (gx, gy) are in the world frame. ``field`` is the
    goal-distance field of the memory's map for ``distance: map`` (None: nothing is known beyond
    the grid). Raises ``NoSubgoal`` (with a ``reason``) when the robot's cell is occupied or no
    candidate exists, its subclass ``GoalUnreachable`` when, with ``distance: map``, no candidate
    has a way to the goal on the map, and ``SubgoalError`` for malformed input.
    """
    if not isinstance(params, SubgoalParams):
        raise SubgoalError(f"params must be a SubgoalParams, got {type(params).__name__}")
    if not isinstance(grid, LocalGrid):
        raise SubgoalError(f"grid must be a LocalGrid, got {type(grid).__name__}")
    cells = np.asarray(grid.cells)
    if cells.ndim != 2 or cells.size == 0 or not np.issubdtype(cells.dtype, np.integer):
        raise SubgoalError(
            f"grid cells must be a non-empty 2-D integer array, got {cells.dtype} {cells.shape}"
        )
    pose_t = _check_point(pose, "pose", 3)
    goal_t = _check_point(goal, "goal", 2)
    r0, c0 = int(grid.robot_row), int(grid.robot_col)
    if not grid.inside(r0, c0):
        raise SubgoalError(f"robot cell {(r0, c0)} is outside the {cells.shape[0]}x{cells.shape[1]} grid")
    if cells[r0, c0] not in (FREE, EXPANDED):
        raise NoSubgoal(f"the robot's cell {(r0, c0)} is not traversable (code {int(cells[r0, c0])})")

    if field is not None and not isinstance(field, GoalField):
        raise SubgoalError(f"field must be a GoalField or None, got {type(field).__name__}")
    free = cells == FREE
    reach = reachable(free, (r0, c0))
    by_map = params.distance == "map"
    if by_map and params.map_candidates == "reachable":
        cand = reach & free
        cand[r0, c0] = False
    else:
        cand = frontier(cells, reach, (r0, c0))
    rows, cols = np.nonzero(cand)
    xs, ys = grid.cell_center(rows, cols)
    if not by_map:
        ds, theta1, theta2 = cost_terms(xs, ys, pose_t, goal_t, params.theta2)
        local = np.zeros(rows.size)
    else:
        # Bearings from the centre of the robot's cell: the candidates and ds live on the lattice,
        # and cells in line from the robot then share one bearing however near they are.
        cx0, cy0 = grid.cell_center(r0, c0)
        ds, local = map_distance(grid, reach, rows, cols, xs, ys, goal_t, field)
        if params.theta2 == "field" and field is not None:
            # theta1 as cost_terms has it; its Euclidean ds and theta2 would be replaced here
            to_cell = np.arctan2(ys - cy0, xs - cx0)
            theta1 = np.abs(wrap(to_cell - pose_t[2]))
            theta2 = field.descent_turn(xs, ys, to_cell)
        else:
            _ds, theta1, theta2 = cost_terms(xs, ys, (float(cx0), float(cy0), pose_t[2]), goal_t, params.theta2)
        keep = np.isfinite(ds)  # a cell with no way on to the goal is no candidate
        rows, cols, xs, ys = rows[keep], cols[keep], xs[keep], ys[keep]
        ds, theta1, theta2, local = ds[keep], theta1[keep], theta2[keep], local[keep]
    n_ds, n_t1, n_t2 = normalise(ds), normalise(theta1), normalise(theta2)
    cost = params.beta * n_t1 + params.alpha * n_ds + params.omega * n_t2  # Eq. 4

    goal_cell = grid.cell_of(*goal_t)
    grow, gcol = goal_cell if goal_cell is not None else (-1, -1)
    goal_ok = goal_cell is not None and bool(reach[grow, gcol]) and bool(free[grow, gcol])
    # The goal in reach is the sub-goal, except where it is one of the candidates like any other.
    among_candidates = by_map and params.map_candidates == "reachable"
    if goal_ok and not among_candidates:
        hit = np.flatnonzero((rows == grow) & (cols == gcol))
        index = int(hit[0]) if hit.size else -1
        row, col = grow, gcol
    elif rows.size:
        # With "map", only the candidates within the slack of the least ds compete (Eq. 4 among them).
        pool = np.ones(rows.size, dtype=bool)
        if by_map:
            least = float(np.min(ds))
            pool = ds <= least + params.map_slack_cells * grid.resolution + _TIE_RTOL * max(1.0, least)
            if params.straight_first:
                # Of the shortest ways, the one that goes straight (along the robot's row or
                # column) first, and as far as it stays shortest.
                axis = pool & ((rows == r0) | (cols == c0))
                far = float(np.max(local[axis])) if axis.any() else 0.0
                if far >= params.straight_min_m - _TIE_RTOL:
                    pool = axis & (local >= far - _TIE_RTOL * max(1.0, far))
        best = float(np.min(cost[pool]))
        tied = np.flatnonzero(pool & (cost <= best + _TIE_RTOL * max(1.0, abs(best))))
        # lexsort sorts by the last key first: ds, then the farthest, then row, then column.
        order = np.lexsort((cols[tied], rows[tied], -local[tied], ds[tied]))
        index = int(tied[order[0]])
        row, col = int(rows[index]), int(cols[index])
        goal_ok = goal_ok and (row, col) == (grow, gcol)
    elif by_map and np.any(cand):
        raise GoalUnreachable(_unreachable_reason(field, goal_t))
    else:
        raise NoSubgoal(
            f"no reachable {'free' if among_candidates else 'frontier'} cell: the robot is boxed in "
            f"({int(np.count_nonzero(reach & free))} reachable free cells)"
        )
    cx, cy = grid.cell_center(row, col)
    return SubgoalResult(
        row=row,
        col=col,
        x=float(cx),
        y=float(cy),
        is_goal=goal_ok,
        index=index,
        rows=rows.astype(np.int64),
        cols=cols.astype(np.int64),
        ds=ds,
        theta1=theta1,
        theta2=theta2,
        nor_ds=n_ds,
        nor_theta1=n_t1,
        nor_theta2=n_t2,
        cost=cost,
    )


def warmup() -> None:
    """Compile (or load from the numba cache) the flood fill and frontier kernels on a tiny grid.

    A service calls this once at start-up so that the first real grid meets the latency budget.
    """
    cells = np.full((3, 3), FREE, dtype=np.int8)
    grid = LocalGrid(cells=cells, resolution=1.0, origin_x=-1.0, origin_y=-1.0, robot_row=1, robot_col=1)
    select_subgoal(grid, (0.0, 0.0, 0.0), (5.0, 0.0))
