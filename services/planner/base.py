"""The one interface every antnav planner answers (STYLE.md 2 and 3).

A planner is built from a frozen parameter dataclass and then answers one call,
``plan(cells, start, goal, rng) -> PlanResult``, so that planners are chosen by
name in a profile (``antnav.services.planner.registry``, entry points) and tested in one loop.

Cells use the codes of ``antnav.services.common.grid``. Only FREE is traversable; the
start cell may be FREE or EXPANDED (a robot that drifted into the safety margin
must be able to leave it), never OCCUPIED or UNKNOWN; the goal must be FREE.
Moves are 8-connected without corner cutting: a diagonal move needs both
orthogonal neighbours traversable (docs/conventions.md, "Paths").

Failures are typed (``PlanStatus``) and carry a human-readable reason, so that
the reason can travel in the ``path`` / ``event`` message and not only in a log.
This module is pure numpy; it imports nothing of the transport.
"""
from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np

from antnav.services.common.grid import CELL_NAMES, EXPANDED, FREE, count_corners, path_length
from antnav.services.common.reach import reachable


class PlanStatus(enum.Enum):
    """Outcome of one ``plan()`` call; the value is the wire spelling."""

    OK = "ok"
    START_BLOCKED = "start_blocked"  # start outside the grid, OCCUPIED or UNKNOWN
    GOAL_BLOCKED = "goal_blocked"  # goal outside the grid or not FREE
    NO_PATH = "no_path"  # the goal is not reachable from the start at all (checked exactly)
    # The goal is reachable, but the planner did not find a path: its iteration or step
    # budget ran out, or (APF) its descent stopped in a local minimum. Planners whose
    # search can fail on a reachable goal must tell the two cases apart (a flood fill).
    BUDGET_EXCEEDED = "budget_exceeded"


class PlannerError(Exception):
    """Base of the typed exceptions raised by the planner modules."""


class PlanInputError(PlannerError, ValueError):
    """A malformed call (wrong array shape or dtype, bad coordinates): a caller bug, not a plan failure."""


class PlannerParamsError(PlannerError, ValueError):
    """A parameter dataclass was built with an invalid value."""


_EMPTY_CELLS = np.zeros((0, 2), dtype=np.int64)
_EMPTY_CELLS.setflags(write=False)


@dataclass(frozen=True)
class PlanResult:
    """What a planner returns.

    ``cells`` is an int64 ``(k, 2)`` array of ``(row, col)`` from start to goal
    inclusive on success, and an empty ``(0, 2)`` array on failure. ``length`` is
    in cell units (1 per straight move, sqrt 2 per diagonal); multiply by the grid
    resolution for metres. ``corners`` is ``count_corners(cells)``. ``iterations``
    is the planner's own iteration count (ACO iterations, A* expansions, ...).
    ``info`` holds planner-specific diagnostics (e.g. the best-score history of
    the ACO); it is never needed to use the path.
    """

    status: PlanStatus
    cells: np.ndarray
    length: float
    corners: int
    iterations: int
    reason: str = ""
    info: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status is PlanStatus.OK

    @classmethod
    def success(cls, cells: np.ndarray, iterations: int, info: dict | None = None) -> "PlanResult":
        """A successful result; length and corners are computed from ``cells``."""
        path = np.ascontiguousarray(np.asarray(cells, dtype=np.int64).reshape(-1, 2))
        return cls(
            status=PlanStatus.OK,
            cells=path,
            length=path_length(path),
            corners=count_corners(path),
            iterations=int(iterations),
            reason="",
            info=dict(info or {}),
        )

    @classmethod
    def failure(
        cls, status: PlanStatus, reason: str, iterations: int = 0, info: dict | None = None
    ) -> "PlanResult":
        """A failed result with an empty path and the reason for the wire."""
        if status is PlanStatus.OK:
            raise PlanInputError("a failure result needs a failure status, not OK")
        return cls(
            status=status,
            cells=_EMPTY_CELLS,
            length=0.0,
            corners=0,
            iterations=int(iterations),
            reason=reason,
            info=dict(info or {}),
        )


@runtime_checkable
class Planner(Protocol):
    """Every planner: built from its frozen parameters, ``Planner(Planner.Params(**block))``,
    then ``plan()``; registered by name under the entry-point group ``antnav.planners``
    (``antnav.services.planner.registry``).

    ``rng`` is required and is the only source of randomness (deterministic planners ignore it),
    so the same inputs and the same seed give the same path in any process. A planner that never
    draws from it says so with the class attribute ``deterministic = True``: the planner stage then
    passes ``None`` rather than seed a generator for each plan (some 80 us a plan). A planner with
    compiled kernels may also offer ``warmup()``, which the planner service calls before the
    first grid arrives.
    """

    name: str
    Params: ClassVar[type]

    def plan(
        self,
        cells: np.ndarray,
        start: tuple[int, int],
        goal: tuple[int, int],
        rng: np.random.Generator,
    ) -> PlanResult: ...


def check_grid(cells: np.ndarray) -> np.ndarray:
    """Return ``cells`` as a 2-D integer array or raise ``PlanInputError``."""
    arr = np.asarray(cells)
    if arr.ndim != 2 or arr.shape[0] == 0 or arr.shape[1] == 0:
        raise PlanInputError(f"cells must be a non-empty 2-D array, got shape {arr.shape}")
    if not np.issubdtype(arr.dtype, np.integer):
        raise PlanInputError(f"cells must hold integer cell codes, got dtype {arr.dtype}")
    return arr


def _as_cell(point, what: str) -> tuple[int, int]:
    try:
        row, col = point
    except (TypeError, ValueError):
        raise PlanInputError(f"{what} must be a (row, col) pair, got {point!r}") from None
    if isinstance(row, (bool, np.bool_)) or isinstance(col, (bool, np.bool_)):
        raise PlanInputError(f"{what} must hold integers, got {point!r}")
    if not (isinstance(row, (int, np.integer)) and isinstance(col, (int, np.integer))):
        raise PlanInputError(f"{what} must hold integers, got {point!r}")
    return int(row), int(col)


def validate_endpoints(
    cells: np.ndarray, start: tuple[int, int], goal: tuple[int, int]
) -> PlanResult | None:
    """Check the start and goal cells; return the typed failure, or None if both are usable.

    Shared by every planner so that they all refuse the same inputs with the same
    status: the start must lie in the grid and be FREE or EXPANDED; the goal must
    lie in the grid and be FREE. Raises ``PlanInputError`` for a malformed call.
    """
    arr = check_grid(cells)
    (sr, sc), (gr, gc) = _as_cell(start, "start"), _as_cell(goal, "goal")
    n_rows, n_cols = arr.shape
    if not (0 <= sr < n_rows and 0 <= sc < n_cols):
        return PlanResult.failure(
            PlanStatus.START_BLOCKED, f"start {(sr, sc)} is outside the {n_rows}x{n_cols} grid"
        )
    if not (0 <= gr < n_rows and 0 <= gc < n_cols):
        return PlanResult.failure(
            PlanStatus.GOAL_BLOCKED, f"goal {(gr, gc)} is outside the {n_rows}x{n_cols} grid"
        )
    s_code = int(arr[sr, sc])
    if s_code not in (FREE, EXPANDED):
        return PlanResult.failure(
            PlanStatus.START_BLOCKED,
            f"start {(sr, sc)} is {CELL_NAMES.get(s_code, f'code {s_code}')}",
        )
    g_code = int(arr[gr, gc])
    if g_code != FREE:
        return PlanResult.failure(
            PlanStatus.GOAL_BLOCKED,
            f"goal {(gr, gc)} is {CELL_NAMES.get(g_code, f'code {g_code}')}",
        )
    return None


def traversable(cells: np.ndarray, start: tuple[int, int]) -> np.ndarray:
    """Boolean (H, W) mask of the cells a path may use: FREE cells plus the start cell.

    The start is added because a start in the EXPANDED margin is allowed (it is
    also counted as traversable for the no-corner-cutting test of the first move).
    Call after ``validate_endpoints`` has accepted the start.
    """
    arr = check_grid(cells)
    mask = arr == FREE
    mask[int(start[0]), int(start[1])] = True
    return mask


def walk_task(cells, start, goal) -> tuple[PlanResult | None, tuple | None]:
    """The first step of a planner that walks the grid (APF, BFO): ``(failure, None)`` for endpoints
    ``validate_endpoints`` refuses, else ``(None, (cells, start, goal, mask))`` with the cells as an
    array, start and goal as int pairs and the contiguous ``traversable`` mask."""
    failure = validate_endpoints(cells, start, goal)
    if failure is not None:
        return failure, None
    cells = np.asarray(cells)
    start = (int(start[0]), int(start[1]))
    goal = (int(goal[0]), int(goal[1]))
    return None, (cells, start, goal, np.ascontiguousarray(traversable(cells, start)))


def failure_status(mask: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> PlanStatus:
    """The status of a walk that stopped short of the goal (the PlanStatus contract above).

    ``NO_PATH`` only when the goal is not reachable at all; a goal that is reachable
    but that the method failed to find (a local minimum, a dead end of its own
    making) is ``BUDGET_EXCEEDED``. The reason string says which it was.
    """
    return PlanStatus.BUDGET_EXCEEDED if reachable(mask, start)[goal] else PlanStatus.NO_PATH
