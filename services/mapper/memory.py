"""The memory of what has been seen: an occupancy map in the odometry frame (docs/mapper.md).

A square window of ``size_cells`` cells on the global lattice of pitch ``resolution`` (the
lattice of perception's local grids, docs/conventions.md), moved in whole cells to centre on the
robot whenever the robot comes within ``margin_cells`` of its edge; what falls off is forgotten.
Window cell ``(r, c)`` has its centre at ``(origin_x + c * res, origin_y + r * res)`` with
``origin = base * res``.

Each cell holds counted evidence (int8, clamped to ``[-limit, +limit]``): a scan adds ``hit``
to every cell holding a return and removes ``miss`` from every other cell a beam passes through
(once per scan and cell; a cell both passed and hit in one scan counts as hit). Beams are walked
with the traversal perception uses (``antnav.services.common.raytrace``) and the scan is read
with perception's reading rules (``antnav.services.common.readings``). A cell is OCCUPIED while
its evidence is positive, FREE while it is negative, UNKNOWN at zero (never seen, or as often
seen free as occupied). So a cell that was occupied and is now seen free becomes free again: a
person who walked past leaves no wall.

``codes()`` is the map the sub-goal stage plans on: these states with every cell within the
robot's margin of an OCCUPIED cell made EXPANDED, unknown cells included (unknown counts as
traversable there, the margin of a known obstacle must not).

Pure numpy and numba; no transport imports. Integer evidence and a fixed order of operations
make the memory a function of its inputs, so a replay reproduces it exactly.
"""
from __future__ import annotations

import base64
import math
import zlib
from dataclasses import dataclass

import numpy as np
from numba import njit

from antnav.services.common.expansion import expand_obstacles, radius_cells
from antnav.services.common.grid import FREE, OCCUPIED, UNKNOWN
from antnav.services.common.raytrace import trace_beams
from antnav.services.common.readings import INVALID, VALID, ReadingError, as_ranges, check_scan_limits, classify
from antnav.services.mapper.errors import MapperError
from antnav.services.mapper.params import MapperParams

# Largest |x| / resolution accepted: far below 2**53, so lattice indices stay exact.
_MAX_LATTICE_INDEX = 1e12


@dataclass(frozen=True)
class Update:
    """What one scan or observation changed: cells that got a hit, cells that got a miss."""

    hits: int
    misses: int


@njit(cache=True)
def _apply(evidence, marks, touched, n_touched, hit_rc, n_hits, hit, miss, limit, box):
    """Add the scan's evidence; ``marks`` is 1 on the cells listed in ``touched`` and 0 elsewhere,
    and is all 0 again on return. ``box`` = [r0, r1, c0, c1] (ends exclusive) grows to hold every
    changed cell. Returns (cells hit, cells missed).

    The box is kept in locals and written back once (updated in the array, each cell's four
    min/max went through memory: the compiler cannot tell ``box`` from ``touched``, both int64).
    """
    n = evidence.shape[0]
    ev = evidence.reshape(-1)
    mk = marks.reshape(-1)
    r0, r1, c0, c1 = box[0], box[1], box[2], box[3]
    for i in range(n_hits):
        r = hit_rc[i, 0]
        c = hit_rc[i, 1]
        if 0 <= r < n and 0 <= c < n and mk[r * n + c] < 2:
            mk[r * n + c] += 2  # 2: hit only, 3: passed and hit
    hits = 0
    for i in range(n_hits):
        r = hit_rc[i, 0]
        c = hit_rc[i, 1]
        if 0 <= r < n and 0 <= c < n and mk[r * n + c] >= 2:
            f = r * n + c
            mk[f] = 0
            ev[f] = min(ev[f] + hit, limit)
            hits += 1
            r0 = min(r0, r)
            r1 = max(r1, r + 1)
            c0 = min(c0, c)
            c1 = max(c1, c + 1)
    misses = 0
    for i in range(n_touched):
        f = touched[i]
        if mk[f] == 1:
            mk[f] = 0
            ev[f] = max(ev[f] - miss, -limit)
            misses += 1
    # Every listed cell is in the box: it was missed or, listed and hit, taken above. Its row is
    # monotone in the flat index; its column is f - r * n with r = floor((f + 0.5) / n), exact
    # as a product with 1 / n (the quotient stays 0.5 / n from an integer, far above rounding)
    # and much cheaper than an integer division per cell.
    if n_touched > 0:
        lo, hi, cl, ch = n * n, -1, n, -1
        inv_n = 1.0 / n
        for i in range(n_touched):
            f = touched[i]
            c = f - int((f + 0.5) * inv_n) * n
            cl = min(cl, c)
            ch = max(ch, c)
            lo = min(lo, f)
            hi = max(hi, f)
        r0 = min(r0, lo // n)
        r1 = max(r1, hi // n + 1)
        c0 = min(c0, cl)
        c1 = max(c1, ch + 1)
    box[0] = r0
    box[1] = r1
    box[2] = c0
    box[3] = c1
    return hits, misses


@njit(cache=True)
def _integrate(evidence, marks, touched, box, d, codes, cos_b, sin_b, x, y, radius, nudge, origin_x, origin_y,
               res, u0, v0, hit, miss, limit):
    """One scan into the evidence, compiled in one piece (a scan is some 700 beams: written as a
    chain of numpy calls, the Python-level work costs as much as the ray tracing).

    ``d`` and ``codes`` are the ranges and their classes (``classify``); ``cos_b``, ``sin_b`` the
    cosines and sines of the bearings of the beams that are not INVALID, in order. For each such
    beam: its end point (the return, or the point at ``radius`` for a no-return), a return moved
    ``nudge`` metres further along the beam, in the cell coordinates of ``trace_beams``; then the
    walk and ``_apply``. Each value goes through the same IEEE operations in the same order as in
    the vectorised form with ``nudge_returns`` (whose results do not depend on vectorising), so
    the memory is that form's bit for bit (tests/unit/test_mapper_memory.py compares the two).
    Returns (cells hit, cells missed).
    """
    m = cos_b.shape[0]
    ue = np.empty(m)
    ve = np.empty(m)
    is_return = np.empty(m, dtype=np.bool_)
    j = 0
    for i in range(d.shape[0]):
        if codes[i] == INVALID:
            continue
        ret = codes[i] == VALID
        length = d[i] if ret else radius
        ex = x + length * cos_b[j]
        ey = y + length * sin_b[j]
        rx = ex - x
        ry = ey - y
        r = math.hypot(rx, ry)
        scale = nudge / r if ret and r > 0.0 else 0.0
        ue[j] = (ex + rx * scale - origin_x) / res + 0.5
        ve[j] = (ey + ry * scale - origin_y) / res + 0.5
        is_return[j] = ret
        j += 1
    hit_rc = np.empty((m, 2), dtype=np.int64)
    n_hits, n_touched = trace_beams(u0, v0, ue, ve, is_return, evidence.shape[0], marks, hit_rc, touched)
    return _apply(evidence, marks, touched, n_touched, hit_rc, n_hits, hit, miss, limit, box)


class OccupancyMemory:
    """The rolling occupancy window; see the module docstring.

    ``pose`` = (x, y) places the first window, centred on the robot's lattice cell.
    """

    def __init__(self, params: MapperParams = MapperParams(), pose=(0.0, 0.0)):
        if not isinstance(params, MapperParams):
            raise MapperError(f"params must be a MapperParams, got {type(params).__name__}")
        self.params = params
        n = params.size_cells
        self.evidence = np.zeros((n, n), dtype=np.int8)
        self._marks = np.zeros((n, n), dtype=np.uint8)
        self._touched = np.empty(n * n, dtype=np.int64)
        self._angles_key: tuple | None = None
        self._angles = np.empty(0)
        self._margin = radius_cells(params.robot_radius, params.safety_distance, params.resolution)
        x, y = self._check_xy(pose)
        self.row_base = int(np.rint(y / params.resolution)) - n // 2
        self.col_base = int(np.rint(x / params.resolution)) - n // 2
        # Bounding box [r0, r1, c0, c1) of the cells ever changed (empty while r0 >= r1).
        self._box = np.array([n, 0, n, 0], dtype=np.int64)
        self.scans = 0
        self.recentres = 0

    # ---------------------------------------------------------------- frame
    @property
    def size(self) -> int:
        return self.params.size_cells

    @property
    def resolution(self) -> float:
        return float(self.params.resolution)

    @property
    def origin_x(self) -> float:
        """World x of the centre of window cell (0, 0)."""
        return self.col_base * self.resolution

    @property
    def origin_y(self) -> float:
        return self.row_base * self.resolution

    @property
    def margin_cells(self) -> int:
        """The margin around known obstacles, cells (perception's expansion radius)."""
        return self._margin

    def known_box(self) -> tuple[int, int, int, int] | None:
        """(r0, r1, c0, c1), ends exclusive: the window cells ever changed, or None."""
        r0, r1, c0, c1 = (int(v) for v in self._box)
        return (r0, r1, c0, c1) if r0 < r1 and c0 < c1 else None

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """The window cell (row, col) holding a world point (may lie outside the window)."""
        return (int(np.rint(y / self.resolution)) - self.row_base,
                int(np.rint(x / self.resolution)) - self.col_base)

    def _check_xy(self, pose) -> tuple[float, float]:
        try:
            values = [float(v) for v in pose]
        except (TypeError, ValueError):
            raise MapperError(f"pose must be numbers, got {pose!r}") from None
        if len(values) < 2 or not all(math.isfinite(v) for v in values):
            raise MapperError(f"pose must be finite (x, y[, yaw]), got {pose!r}")
        if max(abs(values[0]), abs(values[1])) / self.params.resolution > _MAX_LATTICE_INDEX:
            raise MapperError(f"pose {pose!r} is too far from the origin for a {self.params.resolution} m lattice")
        return values[0], values[1]

    def follow(self, x: float, y: float) -> bool:
        """Recentre the window on (x, y) if the robot is within the margin of its edge."""
        n, m = self.size, self.params.margin_cells
        row, col = self.cell_of(x, y)
        if m <= row < n - m and m <= col < n - m:
            return False
        dr, dc = row - n // 2, col - n // 2
        moved = np.zeros_like(self.evidence)
        # window cell (r, c) becomes (r - dr, c - dc)
        src_r = slice(max(0, dr), min(n, n + dr))
        src_c = slice(max(0, dc), min(n, n + dc))
        dst_r = slice(max(0, -dr), min(n, n - dr))
        dst_c = slice(max(0, -dc), min(n, n - dc))
        if abs(dr) < n and abs(dc) < n:  # else the whole window falls off
            moved[dst_r, dst_c] = self.evidence[src_r, src_c]
        self.evidence = moved
        self.row_base += dr
        self.col_base += dc
        r0, r1, c0, c1 = self._box
        self._box[:] = (max(0, r0 - dr), min(n, r1 - dr), max(0, c0 - dc), min(n, c1 - dc))
        if self._box[0] >= self._box[1] or self._box[2] >= self._box[3]:
            self._box[:] = (n, 0, n, 0)
        self.recentres += 1
        return True

    # ---------------------------------------------------------------- updates
    def integrate_scan(self, ranges, angle_min: float, angle_increment: float, range_min: float,
                       range_max: float, pose) -> Update:
        """Add one scan taken at ``pose`` = (x, y, yaw); beams as in ``Scan`` (counter-clockwise).

        Raises ``MapperError`` for a malformed scan or pose; the values inside a well-formed
        ranges array (NaN, infinities, ...) are readings, classified as perception does.
        """
        try:
            d = as_ranges(ranges)
            rmin, rmax = check_scan_limits(range_min, range_max)
        except ReadingError as exc:
            raise MapperError(str(exc)) from None
        x, y = self._check_xy(pose)
        try:
            yaw = float(pose[2])
            a0, da = float(angle_min), float(angle_increment)
        except (TypeError, ValueError, IndexError):
            raise MapperError(f"pose must be (x, y, yaw) and the angles numbers, got {pose!r}") from None
        if not (math.isfinite(yaw) and math.isfinite(a0) and math.isfinite(da) and da != 0.0):
            raise MapperError("yaw, angle_min and angle_increment must be finite, the increment non-zero")
        radius = rmax if self.params.max_range is None else min(rmax, float(self.params.max_range))
        if radius <= rmin:
            raise MapperError(f"scan radius {radius} must exceed range_min {rmin}")
        if d.size and not math.isfinite(a0 + (d.size - 1) * da):
            raise MapperError("the scan's last beam angle is not finite")
        self.follow(x, y)
        codes = classify(d, rmin, radius)
        used = codes != INVALID  # invalid beams carry nothing
        bearing = yaw + self._beam_angles(a0, da, d.size)[used]
        res = self.resolution
        p = self.params
        ox, oy = self.origin_x, self.origin_y
        hits, misses = _integrate(
            self.evidence, self._marks, self._touched, self._box, d, codes, np.cos(bearing), np.sin(bearing),
            x, y, radius, p.return_nudge_cells * res, ox, oy, res, (x - ox) / res + 0.5, (y - oy) / res + 0.5,
            p.hit, p.miss, p.evidence_limit)
        self.scans += 1
        return Update(hits=int(hits), misses=int(misses))

    def _beam_angles(self, angle_min: float, increment: float, n: int) -> np.ndarray:
        """``angle_min + i * increment`` for the n beams, kept while a scan's beams stay the same
        (a driver's scans all have the same angles)."""
        key = (angle_min, increment, n)
        if self._angles_key != key:
            self._angles = angle_min + np.arange(n, dtype=np.float64) * increment
            self._angles_key = key
        return self._angles

    def observe(self, free_cells: np.ndarray, occupied_cells: np.ndarray, pose) -> Update:
        """Add an observation given as lattice cells: ``free_cells`` seen free, ``occupied_cells``
        seen occupied, each (k, 2) int ``(round(y / res), round(x / res))`` (the global lattice, so
        the window's position does not matter; cells outside the window are ignored). This is how
        the grid-world runner, whose sensor reports cells rather than beams, feeds the same memory.
        ``pose`` = (x, y) is where the robot is; the window follows it first.
        """
        x, y = self._check_xy(pose)
        self.follow(x, y)
        base = np.array([self.row_base, self.col_base], dtype=np.int64)
        free = np.asarray(free_cells, dtype=np.int64).reshape(-1, 2) - base
        occ = np.ascontiguousarray(np.asarray(occupied_cells, dtype=np.int64).reshape(-1, 2) - base)
        n = self.size
        inside = (free[:, 0] >= 0) & (free[:, 0] < n) & (free[:, 1] >= 0) & (free[:, 1] < n)
        flat = np.unique(free[inside, 0] * n + free[inside, 1])
        self._marks.flat[flat] = 1
        self._touched[:flat.size] = flat
        self.scans += 1
        return self._apply(flat.size, occ, occ.shape[0])

    def _apply(self, n_touched: int, hit_rc: np.ndarray, n_hits: int) -> Update:
        p = self.params
        hits, misses = _apply(self.evidence, self._marks, self._touched, n_touched, hit_rc, n_hits,
                              p.hit, p.miss, p.evidence_limit, self._box)
        return Update(hits=int(hits), misses=int(misses))

    # ---------------------------------------------------------------- checkpoints
    def snapshot(self) -> dict:
        """The memory as JSON-able data (the evidence compressed: mostly zeros, some 10 KB for a
        400x400 window), for a restart of the mapper service to go on from (StageService)."""
        return {"size": self.size, "resolution": self.resolution, "row_base": self.row_base,
                "col_base": self.col_base, "box": [int(v) for v in self._box], "scans": self.scans,
                "recentres": self.recentres,
                "evidence": base64.b64encode(zlib.compress(self.evidence.tobytes(), 1)).decode("ascii")}

    def restore(self, state: dict) -> None:
        """Take back a ``snapshot()``; MapperError if it is not one of a memory of these params."""
        try:
            if int(state["size"]) != self.size or float(state["resolution"]) != self.resolution:
                raise MapperError("the checkpoint is of a memory of another size or resolution")
            n = self.size
            evidence = np.frombuffer(zlib.decompress(base64.b64decode(state["evidence"])), np.int8)
            evidence = evidence.reshape(n, n).copy()
            box = np.array([int(v) for v in state["box"]], dtype=np.int64).reshape(4)
            row_base, col_base = int(state["row_base"]), int(state["col_base"])
            scans, recentres = int(state["scans"]), int(state["recentres"])
        except (KeyError, TypeError, ValueError, zlib.error) as exc:
            raise MapperError(f"not a memory checkpoint: {exc!r}") from None
        self.evidence, self._box = evidence, box
        self.row_base, self.col_base, self.scans, self.recentres = row_base, col_base, scans, recentres

    # ---------------------------------------------------------------- reading the map
    def states(self) -> np.ndarray:
        """(n, n) int8: OCCUPIED where evidence > 0, FREE where < 0, UNKNOWN elsewhere."""
        out = np.full(self.evidence.shape, UNKNOWN, dtype=np.int8)
        out[self.evidence > 0] = OCCUPIED
        out[self.evidence < 0] = FREE
        return out

    def codes(self, margin_cells: int | None = None, metric: str | None = None) -> np.ndarray:
        """(n, n) int8 grid codes: ``states()`` with the margin of every OCCUPIED cell EXPANDED
        (over FREE and UNKNOWN cells). The margin defaults to the params' (perception's)."""
        r = self._margin if margin_cells is None else int(margin_cells)
        metric = self.params.expansion_metric if metric is None else metric
        out = np.full(self.evidence.shape, UNKNOWN, dtype=np.int8)
        box = self.known_box()
        if box is None:
            return out
        n = self.size
        r0, r1 = max(0, box[0] - r), min(n, box[1] + r)
        c0, c1 = max(0, box[2] - r), min(n, box[3] + r)
        ev = self.evidence[r0:r1, c0:c1]
        part = np.full(ev.shape, UNKNOWN, dtype=np.int8)
        part[ev > 0] = OCCUPIED
        part[ev < 0] = FREE
        out[r0:r1, c0:c1] = expand_obstacles(part, r, metric, into_unknown=True)
        return out


def warmup() -> None:
    """Compile (or load from numba's cache) the memory's kernels on a tiny scan."""
    memory = OccupancyMemory(MapperParams(size_cells=16))
    memory.integrate_scan(np.array([0.5, np.inf, np.nan, 0.3], np.float32), -math.pi, math.pi / 2, 0.05, 1.0,
                          (0.0, 0.0, 0.0))
    memory.codes()
