"""Moving AI grid benchmark files: ``.map`` grids and ``.scen`` problem lists.

Pure Python/numpy; no transport imports. Format reference: Sturtevant, "Benchmarks
for Grid-Based Pathfinding", https://movingai.com/benchmarks/formats.html.

A ``.map`` file is a four-line header (``type octile``, ``height H``, ``width W``,
``map``) followed by ``H`` rows of ``W`` characters. ``.``, ``G`` and ``S`` are
passable; ``@``, ``O``, ``T`` and ``W`` are not (trees and water block a ground
robot). Line endings may be LF or CRLF.

A ``.scen`` file is ``version 1`` followed by tab-separated rows: bucket, map,
width, height, start x, start y, goal x, goal y, optimal length. ``x`` is the
column and ``y`` the row *as counted in the file* (row 0 is the top line of the
grid); the optimal length counts 1 per straight move and sqrt 2 per diagonal
move, with no corner cutting.

World placement (used by the simulator and the scenario loader). The file's row
0 is the top row, while world y grows upward, so the file is flipped::

    world_row = H - 1 - file_row
    cell (x_col, file_row) has its centre at (x_col * s, world_row * s)

and covers the square of side ``s`` around that centre. Centres on multiples of
``s`` make a local grid of resolution ``s`` (snapped to ``round(x / s)``, see
``services/common/grid.py``) coincide cell for cell with the map, which is how the
paper's simulation (1.5 m cells) treats the map.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

PASSABLE_CHARS = frozenset(".GS")
BLOCKED_CHARS = frozenset("@OTW")


class MapFormatError(ValueError):
    """A ``.map`` or ``.scen`` file does not follow the Moving AI format."""

    def __init__(self, path: str | Path, line: int | None, problem: str):
        self.path = str(path)
        self.line = line
        self.problem = problem
        where = f"{self.path}:{line}" if line is not None else self.path
        super().__init__(f"{where}: {problem}")


@dataclass(frozen=True)
class MovingAIMap:
    """A Moving AI grid. ``passable[file_row, x_col]``, rows top to bottom as in the file."""

    name: str
    width: int
    height: int
    passable: np.ndarray  # (height, width) bool

    def __post_init__(self):
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"width and height must be positive, got {self.width}x{self.height}")
        if self.passable.shape != (self.height, self.width) or self.passable.dtype != bool:
            raise ValueError(
                f"passable must be bool of shape ({self.height}, {self.width}), "
                f"got {self.passable.dtype} {self.passable.shape}"
            )

    def world_passable(self) -> np.ndarray:
        """``passable`` flipped so that index ``[world_row, col]`` grows with world y."""
        return self.passable[::-1, :]

    def cell_to_world(self, x_col, y_row_file, cell_size: float):
        """World centre of file cell ``(x_col, y_row_file)``; see the module docstring."""
        return cell_to_world(x_col, y_row_file, cell_size, self.height)

    def world_to_cell(self, x, y, cell_size: float):
        """File cell ``(x_col, y_row_file)`` containing a world point (may lie outside the map)."""
        return world_to_cell(x, y, cell_size, self.height)


@dataclass(frozen=True)
class ScenEntry:
    """One problem of a ``.scen`` file; coordinates in file cells (x = column, y = file row)."""

    bucket: int
    map: str
    width: int
    height: int
    start_x: int
    start_y: int
    goal_x: int
    goal_y: int
    optimal_length: float


def cell_to_world(x_col, y_row_file, cell_size: float, height: int):
    """World ``(x, y)`` of the centre of file cell ``(x_col, y_row_file)`` of a map ``height`` rows tall.

    ``world_row = height - 1 - y_row_file`` because the file lists the top row first
    while world y grows upward. Accepts scalars or arrays.
    """
    x = np.asarray(x_col, dtype=float) * cell_size
    y = (height - 1 - np.asarray(y_row_file, dtype=float)) * cell_size
    if x.ndim == 0:
        return float(x), float(y)
    return x, y


def world_to_cell(x, y, cell_size: float, height: int):
    """Inverse of ``cell_to_world``: the file cell ``(x_col, y_row_file)`` that contains ``(x, y)``."""
    col = np.rint(np.asarray(x, dtype=float) / cell_size).astype(np.int64)
    world_row = np.rint(np.asarray(y, dtype=float) / cell_size).astype(np.int64)
    row = height - 1 - world_row
    if col.ndim == 0:
        return int(col), int(row)
    return col, row


def _header_int(path, lineno: int, line: str, key: str) -> int:
    parts = line.split()
    if len(parts) != 2 or parts[0].lower() != key:
        raise MapFormatError(path, lineno, f"expected '{key} <integer>', got {line!r}")
    try:
        value = int(parts[1])
    except ValueError:
        raise MapFormatError(path, lineno, f"{key} must be an integer, got {parts[1]!r}") from None
    if value <= 0:
        raise MapFormatError(path, lineno, f"{key} must be positive, got {value}")
    return value


def read_map(path: str | Path) -> MovingAIMap:
    """Read a Moving AI ``.map`` file; raises ``MapFormatError`` naming the line and the problem."""
    path = Path(path)
    try:
        text = path.read_text(encoding="ascii")
    except UnicodeDecodeError as exc:
        raise MapFormatError(path, None, f"not an ASCII file ({exc})") from None
    # splitlines() handles LF, CRLF and CR alike.
    lines = text.splitlines()
    if len(lines) < 4:
        raise MapFormatError(path, len(lines) or None, "truncated header (need type, height, width, map)")
    if lines[0].split()[:1] != ["type"]:
        raise MapFormatError(path, 1, f"expected 'type <name>', got {lines[0]!r}")
    # The format fixes the order height then width, but accept either order.
    dims = {}
    for lineno in (2, 3):
        key = lines[lineno - 1].split()[:1]
        key = key[0].lower() if key else ""
        if key not in ("height", "width") or key in dims:
            raise MapFormatError(path, lineno, f"expected 'height' or 'width', got {lines[lineno - 1]!r}")
        dims[key] = _header_int(path, lineno, lines[lineno - 1], key)
    if lines[3].strip() != "map":
        raise MapFormatError(path, 4, f"expected 'map', got {lines[3]!r}")
    height, width = dims["height"], dims["width"]
    rows = lines[4:]
    # Trailing blank lines are harmless; anything else beyond the grid is an error.
    while rows and len(rows) > height and not rows[-1].strip():
        rows.pop()
    if len(rows) != height:
        raise MapFormatError(path, 4 + len(rows), f"expected {height} grid rows, found {len(rows)}")
    passable = np.zeros((height, width), dtype=bool)
    for r, row in enumerate(rows):
        lineno = 5 + r
        if len(row) != width:
            raise MapFormatError(path, lineno, f"row {r} has {len(row)} characters, expected {width}")
        for c, ch in enumerate(row):
            if ch in PASSABLE_CHARS:
                passable[r, c] = True
            elif ch not in BLOCKED_CHARS:
                raise MapFormatError(path, lineno, f"unknown terrain {ch!r} at column {c}")
    return MovingAIMap(name=path.stem, width=width, height=height, passable=passable)


def read_scen(path: str | Path) -> list[ScenEntry]:
    """Read a Moving AI ``.scen`` file (``version 1`` or the older header-less form)."""
    path = Path(path)
    lines = path.read_text(encoding="utf-8").splitlines()
    entries: list[ScenEntry] = []
    for lineno, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        if lineno == 1 and line.split()[0].lower() == "version":
            continue
        parts = line.split("\t") if "\t" in line else line.split()
        parts = [p.strip() for p in parts]
        if len(parts) != 9:
            raise MapFormatError(path, lineno, f"expected 9 columns, found {len(parts)}")
        try:
            ints = [int(p) for p in (parts[0], *parts[2:8])]
            optimal = float(parts[8])
        except ValueError as exc:
            raise MapFormatError(path, lineno, f"bad number ({exc})") from None
        if not math.isfinite(optimal) or optimal < 0:
            raise MapFormatError(path, lineno, f"optimal length must be finite and >= 0, got {optimal}")
        bucket, width, height, sx, sy, gx, gy = ints
        for label, v, lim in (("start x", sx, width), ("start y", sy, height),
                              ("goal x", gx, width), ("goal y", gy, height)):
            if not 0 <= v < lim:
                raise MapFormatError(path, lineno, f"{label} {v} outside 0..{lim - 1}")
        entries.append(ScenEntry(bucket, parts[1], width, height, sx, sy, gx, gy, optimal))
    return entries
