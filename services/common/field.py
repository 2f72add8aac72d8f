"""The goal-distance field: the shortest path length from every cell of a map to the goal.

Shared by the sub-goal stage (``distance: map``), the freespace reference planner and the
grid-world runner, so that all of them read the same distances (docs/mapper.md).

Motion rule: 8-connected moves of cost 1 (straight) and sqrt 2 (diagonal), no corner cutting
(a diagonal move needs both orthogonal neighbours passable), as every planner moves
(docs/conventions.md, "Paths"). Which cells are passable is the caller's choice; on the memory's
map, unknown cells are passable (the freespace assumption) and known obstacles with their margin
are not (``blocked``).

The kernel is Dial's bucket queue with buckets one cell wide: every move costs at least 1, so
all cells whose distance lies in ``[k, k + 1)`` are final once the buckets below ``k`` are done,
and can be handled in any order. Three circular buckets suffice (a move adds less than 2), so
the work is linear in the number of cells and the result is exact (sums of 1 and sqrt 2).

``field_on_map`` computes the field only on the part of the map that matters: the bounding box
of the blocked cells, the goal and a box the caller needs (the robot's surroundings), widened by
two cells. Outside the blocked cells' bounding box everything is passable, and a path leaving
the widened box can be clamped onto its outer ring without getting longer (clamping each
coordinate maps a legal move to a legal move or none, and the ring is free), so distances
inside the box are the distances on the whole map.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, uint64

from antnav.services.common.grid import EXPANDED, MOVES, OCCUPIED

SQRT2 = math.sqrt(2.0)
# Cells added around the region the field is computed on (>= 1 keeps distances exact, see above).
_CROP_MARGIN = 2


class FieldError(ValueError):
    """A map, goal or region the field cannot be computed on."""


_MOVES = np.ascontiguousarray(MOVES)

# The distance the kernel holds for blocked cells and its frame: below every distance, so that
# the one comparison of a move (``nd < dist[nb]``) fails on a wall.
_WALL = -math.inf


@njit(cache=True)
def _dial(passable, seed_flat, seed_value, scale):
    """Distances (cells) from the seed cells through passable cells, times ``scale``; inf where
    unreachable. A view of the kernel's own array (rows and columns 1 to n of a frame one cell
    wider), not a copy.

    ``seed_flat`` are the flat indices of the source cells and ``seed_value`` their initial
    distances, sorted by increasing distance, so that a source joins the queue when the sweep
    reaches its bucket.

    The map is copied into ``dist``, a frame one cell wider on every side, as inf (passable, not
    reached yet) and -inf (blocked, and the frame): a fill with -inf, then the passable cells
    opened (a vectorised fill and one store per passable cell cost less than choosing a value for
    every cell: 5 to 9% of the whole field's time). So no move needs a bounds check and a
    single comparison ``nd < dist[nb]`` per move stands for every test: it fails on a wall, on a
    final cell (its distance is below nd) and on a cell already as near, and holds on a cell not
    reached yet. Bucket k holds the cells whose distance lies in [k, k + 1); from bucket k a
    straight move lands in bucket k + 1 (d + 1 in [k + 1, k + 2)), a diagonal one in k + 1 or
    k + 2 (d + sqrt 2 in [k + 1.41, k + 2.42)), so three buckets are live, kept as three rows of
    one array used in turn. A cell's distance only goes down, so it is queued when its bucket
    changes (it was inf or in a higher bucket), never twice in one bucket, and the entry left in
    the higher bucket is recognised when that bucket comes: the cell's distance is below it by
    then (stale, skipped). No mark per cell is needed.

    Each cell's distance is the smallest ``dist[u] + cost`` over its final neighbours u (or its
    source value), whatever the order the cells of a bucket are taken in, so the result is the
    same for every such order, bit for bit. Rounding cannot break the bucket rule: d + 1 could
    round up to k + 2 only for a d within an ulp of k + 1, and such a cell, queued in bucket
    k + 1, is final there all the same (every offer below k + 2 comes from a cell below k + 1,
    done by then); taken once more from bucket k + 2, it only repeats the offers it made.

    Indices are unsigned (uint32 queue, uint64 arithmetic, in the copy-in and the scaling loops
    too): with signed ones the compiler adds a wrap-around for negative indices to every access;
    the working arrays are allocated here, not passed in (as arguments the loop ran about 15%
    slower: the compiler must assume they may overlap). The straight and the diagonal moves are
    written out, not one loop over eight moves nor a compiled helper: the straight moves need no
    corner test and each move's branches are predicted on their own, and a helper taking the
    arrays pays reference counting per call (inlined or not). Offering fewer moves by the way a
    cell was reached, and branch-free offers, were measured and not taken (docs/mapper.md).
    """
    n_rows, n_cols = passable.shape
    w2 = n_cols + 2
    size = (n_rows + 2) * w2
    dist = np.full(size, _WALL)
    cells = passable.ravel()
    for r in range(n_rows):
        base = uint64((r + 1) * w2 + 1)
        src = uint64(r * n_cols)
        for c in range(n_cols):
            if cells[src + uint64(c)]:
                dist[base + uint64(c)] = math.inf
    n = n_rows * n_cols
    queue = np.empty(3 * n, dtype=np.uint32)  # bucket k in row k % 3
    lengths = np.zeros(3, dtype=np.int64)
    one = uint64(1)
    row = uint64(w2)
    n_seeds = seed_flat.shape[0]
    next_seed = 0
    k = 0
    if n_seeds > 0:
        k = int(math.floor(seed_value[0]))
    while True:
        b0 = uint64((k % 3) * n)
        b1 = uint64(((k + 1) % 3) * n)
        b2 = uint64(((k + 2) % 3) * n)
        kf = float(k)
        k1 = kf + 1.0
        k2 = kf + 2.0
        k3 = kf + 3.0
        n_cur = uint64(lengths[k % 3])
        # Sources whose distance falls in this bucket join it now.
        while next_seed < n_seeds and seed_value[next_seed] < k1:
            s = seed_flat[next_seed]
            v = seed_value[next_seed]
            next_seed += 1
            j = uint64((s // n_cols + 1) * w2 + s % n_cols + 1)
            dj = dist[j]
            if v < dj:
                dist[j] = v
                if dj >= k1:
                    queue[b0 + n_cur] = j
                    n_cur += one
        n_nxt = uint64(lengths[(k + 1) % 3])  # bucket k + 1 has diagonal moves from bucket k - 1
        n_nxt2 = uint64(0)
        i = b0
        end = b0 + n_cur
        while i < end:
            idx = uint64(queue[i])
            i += one
            d = dist[idx]
            if d < kf:
                continue  # stale: the cell moved to a lower bucket and was done there
            # Straight moves: into bucket k + 1, queued unless already there (dn >= k + 2 when
            # dn is inf or in bucket k + 2). Each also says whether its side is open.
            nd = d + 1.0
            nb = idx + one
            dn = dist[nb]
            east = dn != _WALL
            if nd < dn:
                dist[nb] = nd
                if dn >= k2:
                    queue[b1 + n_nxt] = nb
                    n_nxt += one
            nb = idx - one
            dn = dist[nb]
            west = dn != _WALL
            if nd < dn:
                dist[nb] = nd
                if dn >= k2:
                    queue[b1 + n_nxt] = nb
                    n_nxt += one
            nb = idx + row
            dn = dist[nb]
            south = dn != _WALL
            if nd < dn:
                dist[nb] = nd
                if dn >= k2:
                    queue[b1 + n_nxt] = nb
                    n_nxt += one
            nb = idx - row
            dn = dist[nb]
            north = dn != _WALL
            if nd < dn:
                dist[nb] = nd
                if dn >= k2:
                    queue[b1 + n_nxt] = nb
                    n_nxt += one
            # Diagonal moves, each only with both of its sides open (no corner cutting).
            nd = d + SQRT2
            for m in range(4):
                if m == 0:
                    sides_open = east and south
                    nb = idx + row + one
                elif m == 1:
                    sides_open = west and south
                    nb = idx + row - one
                elif m == 2:
                    sides_open = east and north
                    nb = idx - row + one
                else:
                    sides_open = west and north
                    nb = idx - row - one
                if not sides_open:
                    continue
                dn = dist[nb]
                if nd < dn:
                    dist[nb] = nd
                    if nd < k2:
                        if dn >= k2:
                            queue[b1 + n_nxt] = nb
                            n_nxt += one
                    elif dn >= k3:
                        queue[b2 + n_nxt2] = nb
                        n_nxt2 += one
        lengths[k % 3] = 0
        lengths[(k + 1) % 3] = n_nxt
        lengths[(k + 2) % 3] = n_nxt2
        if n_nxt == 0 and n_nxt2 == 0:
            if next_seed >= n_seeds:
                break
            k = max(k + 1, int(math.floor(seed_value[next_seed])))
        else:
            k += 1
    # In place: the distances scaled, walls and the frame back to inf (the unreached are inf).
    for i in range(uint64(size)):
        x = dist[i]
        dist[i] = x * scale if x >= 0.0 else math.inf
    return dist.reshape((n_rows + 2, w2))[1:-1, 1:-1]


def goal_distance(passable: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """(H, W) float64: the shortest 8-connected distance, in cells, from any seed to every cell.

    ``passable`` is a bool mask; ``seeds`` a float array of the same shape holding each source
    cell's initial distance (0 for the goal) and inf elsewhere. Sources that are not passable are
    ignored. Unreachable and impassable cells get inf.
    """
    mask = np.asarray(passable)
    if mask.ndim != 2 or mask.dtype != np.bool_ or mask.size == 0:
        raise FieldError(f"passable must be a non-empty 2-D bool array, got {mask.dtype} {mask.shape}")
    s = np.asarray(seeds, dtype=np.float64)
    if s.shape != mask.shape:
        raise FieldError(f"seeds must have the shape {mask.shape} of passable, got {s.shape}")
    if np.isnan(s).any() or (s < 0).any():
        raise FieldError("seed distances must be >= 0 (inf for cells that are not sources)")
    flat = np.flatnonzero(np.isfinite(s))
    return _distances(mask, flat, s.flat[flat])


def _distances(passable: np.ndarray, flat: np.ndarray, values: np.ndarray, scale: float = 1.0) -> np.ndarray:
    """The kernel on sources given as flat indices and initial distances (any order), times ``scale``."""
    order = np.argsort(values, kind="stable")
    mask = np.ascontiguousarray(passable)
    return _dial(mask, np.ascontiguousarray(flat[order], dtype=np.int64),
                 np.ascontiguousarray(values[order], dtype=np.float64), float(scale))


def octile(dr, dc):
    """Octile distance (cells) of offsets ``(dr, dc)``: the free-space shortest path length."""
    a = np.abs(np.asarray(dr, dtype=np.float64))
    b = np.abs(np.asarray(dc, dtype=np.float64))
    return np.maximum(a, b) + (SQRT2 - 1.0) * np.minimum(a, b)


def blocked_cells(codes: np.ndarray) -> np.ndarray:
    """The cells of a map (grid codes) a robot may not enter: OCCUPIED and EXPANDED."""
    c = np.asarray(codes)
    return (c == OCCUPIED) | (c == EXPANDED)


def window_blocked(cells: np.ndarray, row0: int, col0: int, size: int) -> np.ndarray:
    """(size, size) bool: the blocked cells of a map window of which only ``cells`` (grid codes at
    window row ``row0``, column ``col0``, as the ``Map`` message carries them) is known; the rest is
    unknown, so passable. FieldError if the cells do not fit the window."""
    c = np.asarray(cells)
    if c.ndim != 2 or row0 < 0 or col0 < 0 or row0 + c.shape[0] > size or col0 + c.shape[1] > size:
        raise FieldError(f"map cells {c.shape} at ({row0}, {col0}) do not fit a {size}-cell window")
    out = np.zeros((size, size), dtype=bool)
    out[row0:row0 + c.shape[0], col0:col0 + c.shape[1]] = blocked_cells(c)
    return out


@dataclass(frozen=True)
class GoalField:
    """The field on a rectangle of a map: ``dist[i, j]`` is map cell ``(row0 + i, col0 + j)``.

    Map cell ``(r, c)`` has its centre at ``(origin_x + c * resolution, origin_y + r * resolution)``
    (the convention of ``LocalGrid``). Distances are in metres; inf where the goal cannot be
    reached. ``goal_cell`` is the goal's map cell, or None when the goal lies outside the map (then
    the field leads to the map's edge towards it: the cells of the region's border start with
    their octile distance to the goal). ``goal_blocked`` says the goal's own cell is blocked.
    """

    dist: np.ndarray
    passable: np.ndarray
    row0: int
    col0: int
    resolution: float
    origin_x: float
    origin_y: float
    goal: tuple[float, float]
    goal_cell: tuple[int, int] | None
    goal_blocked: bool

    @property
    def box(self) -> tuple[int, int, int, int]:
        """(row0, row1, col0, col1) of the region, ends exclusive, in map cells."""
        return self.row0, self.row0 + self.dist.shape[0], self.col0, self.col0 + self.dist.shape[1]

    def cells_of(self, xs, ys) -> tuple[np.ndarray, np.ndarray]:
        """Map cells (rows, cols) of world points, as ``LocalGrid.world_to_cell`` rounds them."""
        cols = np.rint((np.asarray(xs, dtype=np.float64) - self.origin_x) / self.resolution).astype(np.int64)
        rows = np.rint((np.asarray(ys, dtype=np.float64) - self.origin_y) / self.resolution).astype(np.int64)
        return rows, cols

    def _local(self, rows, cols):
        i = np.asarray(rows, dtype=np.int64) - self.row0
        j = np.asarray(cols, dtype=np.int64) - self.col0
        inside = (i >= 0) & (i < self.dist.shape[0]) & (j >= 0) & (j < self.dist.shape[1])
        return i, j, inside

    def value(self, xs, ys) -> np.ndarray:
        """Distance to the goal, m, of the map cells holding the world points (inf outside the region)."""
        i, j, inside = self._local(*self.cells_of(xs, ys))
        out = np.full(np.shape(i), np.inf)
        out[inside] = self.dist[i[inside], j[inside]]
        return out

    def descent_turn(self, xs, ys, headings) -> np.ndarray:
        """The turn at each point onto the field's way down (theta2 of ``distance: map``).

        For the map cell of point k, the moves that start a shortest path to the goal are those
        whose cost plus the neighbour's distance equals the cell's own distance; the result is the
        smallest ``|wrap(move heading - headings[k])|`` among them, in [0, pi]. At a cell where the
        field starts (the goal, or the region's border when the goal is off the map) it is the turn
        onto the bearing to the goal (0 at the goal itself), and 0 where the distance is inf or the
        point lies outside the region.
        """
        rows, cols = self.cells_of(xs, ys)
        i, j, inside = self._local(rows, cols)
        heads = np.ascontiguousarray(np.broadcast_to(np.asarray(headings, dtype=np.float64), np.shape(i)))
        gx = (self.goal[0] - self.origin_x) / self.resolution - self.col0
        gy = (self.goal[1] - self.origin_y) / self.resolution - self.row0
        return _descent_turns(self.dist, self.resolution, self.passable, np.ascontiguousarray(i.ravel()),
                              np.ascontiguousarray(j.ravel()), np.ascontiguousarray(inside.ravel()),
                              heads.ravel(), gx, gy, _MOVES).reshape(np.shape(i))


@njit(cache=True)
def _wrap_abs(a):
    """|a| wrapped to [0, pi]."""
    a = (a + math.pi) % (2.0 * math.pi) - math.pi
    return abs(a)


@njit(cache=True)
def _descent_turns(dist_m, resolution, passable, ii, jj, inside, headings, gx, gy, moves):
    """The kernel of ``GoalField.descent_turn``: ``dist_m`` in metres, read in cells (each value over
    ``resolution``, as it is needed); goal at (gx, gy) in region cells."""
    h, w = dist_m.shape
    out = np.zeros(ii.shape[0])
    bearings = np.empty(8)  # each move's heading, the same for every cell
    for m in range(8):
        bearings[m] = math.atan2(moves[m, 0], moves[m, 1])
    for k in range(ii.shape[0]):
        if not inside[k]:
            continue
        r = ii[k]
        c = jj[k]
        d = dist_m[r, c] / resolution
        if not math.isfinite(d) or d == 0.0:
            continue
        best = math.inf
        turn = 0.0
        tol = 1e-9 * max(1.0, d)
        for m in range(8):
            dr = moves[m, 0]
            dc = moves[m, 1]
            rr = r + dr
            cc = c + dc
            if rr < 0 or rr >= h or cc < 0 or cc >= w or not passable[rr, cc]:
                continue
            diagonal = dr != 0 and dc != 0
            if diagonal and not (passable[r + dr, c] and passable[r, c + dc]):
                continue
            cost = dist_m[rr, cc] / resolution + (1.4142135623730951 if diagonal else 1.0)
            t = _wrap_abs(bearings[m] - headings[k])
            if cost < best - tol:
                best = cost
                turn = t
            elif cost <= best + tol and t < turn:
                turn = t
        if best > d + tol:
            # a cell where the field starts: the way on is the bearing to the goal
            turn = _wrap_abs(math.atan2(gy - r, gx - c) - headings[k])
        out[k] = turn
    return out


@njit(cache=True)
def _any_between(a, i, lo, hi):
    """Whether ``a[i, lo:hi + 1]`` holds a True cell (stopping at the first)."""
    for j in range(lo, hi + 1):
        if a[i, j]:
            return True
    return False


@njit(cache=True)
def _blocked_box(mask):
    """(first row, last row, first column, last column) holding a True cell of ``mask``;
    (n_rows, -1, n_cols, -1) when there is none. Each bound is searched from its own side and
    each search stops at the first True cell, so a map walled at its border costs four short
    scans instead of two reductions over every cell."""
    n_rows, n_cols = mask.shape
    lo_r = 0
    while lo_r < n_rows and not _any_between(mask, lo_r, 0, n_cols - 1):
        lo_r += 1
    if lo_r == n_rows:
        return n_rows, -1, n_cols, -1
    hi_r = n_rows - 1
    while not _any_between(mask, hi_r, 0, n_cols - 1):
        hi_r -= 1
    columns = mask.T
    lo_c = 0
    while not _any_between(columns, lo_c, lo_r, hi_r):
        lo_c += 1
    hi_c = n_cols - 1
    while not _any_between(columns, hi_c, lo_r, hi_r):
        hi_c -= 1
    return lo_r, hi_r, lo_c, hi_c


def field_on_map(
    blocked: np.ndarray,
    origin_x: float,
    origin_y: float,
    resolution: float,
    goal,
    keep: tuple[int, int, int, int] | None = None,
) -> GoalField:
    """The goal-distance field on a map whose cells ``blocked`` may not be entered.

    ``blocked`` (H, W) bool is indexed ``[row, col]`` like every grid here; ``goal`` = (x, y) in
    the world frame. ``keep`` = (row0, row1, col0, col1), ends exclusive, is a box of map cells
    the caller will read (e.g. the robot's local grid); the field is computed on the bounding box
    of the blocked cells, the goal and ``keep``, widened by two cells and clipped to the map.
    A goal outside the map is approached through the region's border (see ``GoalField``).
    """
    mask = np.asarray(blocked)
    if mask.ndim != 2 or mask.dtype != np.bool_ or mask.size == 0:
        raise FieldError(f"blocked must be a non-empty 2-D bool array, got {mask.dtype} {mask.shape}")
    if not (isinstance(resolution, (int, float)) and math.isfinite(resolution) and resolution > 0):
        raise FieldError(f"resolution must be a finite number > 0, got {resolution!r}")
    try:
        gx, gy = (float(v) for v in goal)
    except (TypeError, ValueError):
        raise FieldError(f"goal must be an (x, y) pair, got {goal!r}") from None
    if not (math.isfinite(gx) and math.isfinite(gy)):
        raise FieldError(f"goal must be finite, got {goal!r}")
    n_rows, n_cols = mask.shape
    g_col_f = round((gx - origin_x) / resolution)
    g_row_f = round((gy - origin_y) / resolution)
    goal_inside = 0 <= g_row_f < n_rows and 0 <= g_col_f < n_cols
    lo_r, hi_r, lo_c, hi_c = _blocked_box(mask)
    if goal_inside:
        gr, gc = int(g_row_f), int(g_col_f)
    else:  # the map cell nearest to the goal: the region reaches the map's edge towards it
        gr = int(min(max(g_row_f, 0), n_rows - 1))
        gc = int(min(max(g_col_f, 0), n_cols - 1))
    lo_r, hi_r, lo_c, hi_c = min(lo_r, gr), max(hi_r, gr), min(lo_c, gc), max(hi_c, gc)
    if keep is not None:
        k0, k1, k2, k3 = (int(v) for v in keep)
        lo_r, hi_r, lo_c, hi_c = min(lo_r, k0), max(hi_r, k1 - 1), min(lo_c, k2), max(hi_c, k3 - 1)
    r0 = max(0, lo_r - _CROP_MARGIN)
    r1 = min(n_rows, hi_r + 1 + _CROP_MARGIN)
    c0 = max(0, lo_c - _CROP_MARGIN)
    c1 = min(n_cols, hi_c + 1 + _CROP_MARGIN)
    passable = ~mask[r0:r1, c0:c1]
    h, w = passable.shape
    if goal_inside:
        flat, values = np.array([(gr - r0) * w + gc - c0]), np.zeros(1)
        goal_blocked = bool(mask[gr, gc])
    else:
        # Every border cell of the region starts with its free-space distance to the goal.
        border = np.zeros(passable.shape, dtype=bool)
        border[0, :] = border[-1, :] = border[:, 0] = border[:, -1] = True
        rr, cc = np.nonzero(border)
        flat, values = rr * w + cc, octile(g_row_f - (rr + r0), g_col_f - (cc + c0))
        goal_blocked = False
    dist = _distances(passable, flat, values, resolution)
    return GoalField(
        dist=dist, passable=passable, row0=r0, col0=c0, resolution=float(resolution),
        origin_x=float(origin_x), origin_y=float(origin_y), goal=(gx, gy),
        goal_cell=(gr, gc) if goal_inside else None, goal_blocked=goal_blocked,
    )


class FieldCache:
    """Recomputes the field only when the goal changes or the map changes near the robot.

    ``near_cells``: the half-side, in map cells, of the square around the robot in which a
    change of the blocked cells triggers a new field. Changes farther away are taken up once the
    robot comes near them (or the goal, the map's frame or its size changes). ``recomputes``
    counts the fields computed.
    """

    def __init__(self, near_cells: int = 40):
        if isinstance(near_cells, bool) or not isinstance(near_cells, (int, np.integer)) or near_cells < 0:
            raise FieldError(f"near_cells must be an integer >= 0, got {near_cells!r}")
        self.near_cells = int(near_cells)
        self.recomputes = 0
        self._field: GoalField | None = None
        self._blocked: np.ndarray | None = None
        self._frame: tuple | None = None

    def field(self, blocked: np.ndarray, origin_x: float, origin_y: float, resolution: float, goal,
              robot, keep: tuple[int, int, int, int] | None = None) -> GoalField:
        """The field for this map and goal; ``robot`` = (x, y); ``keep`` as in ``field_on_map``."""
        mask = np.asarray(blocked)
        frame = (mask.shape, float(origin_x), float(origin_y), float(resolution), tuple(float(v) for v in goal))
        old = self._field
        if old is not None and self._frame == frame and self._inside(old, keep) \
                and not self._changed_near(mask, robot, origin_x, origin_y, resolution):
            return old
        self._field = field_on_map(mask, origin_x, origin_y, resolution, goal, keep)
        self._blocked = mask.copy()
        self._frame = frame
        self.recomputes += 1
        return self._field

    @staticmethod
    def _inside(field: GoalField, keep) -> bool:
        if keep is None:
            return True
        r0, r1, c0, c1 = field.box
        return r0 <= keep[0] and keep[1] <= r1 and c0 <= keep[2] and keep[3] <= c1

    def _changed_near(self, mask, robot, origin_x, origin_y, resolution) -> bool:
        col = int(round((float(robot[0]) - origin_x) / resolution))
        row = int(round((float(robot[1]) - origin_y) / resolution))
        n = self.near_cells
        r0, r1 = max(0, row - n), max(0, min(mask.shape[0], row + n + 1))
        c0, c1 = max(0, col - n), max(0, min(mask.shape[1], col + n + 1))
        return not np.array_equal(mask[r0:r1, c0:c1], self._blocked[r0:r1, c0:c1])


def warmup() -> None:
    """Compile (or load from numba's cache) the field kernel on a tiny map."""
    field_on_map(np.zeros((4, 4), dtype=bool), 0.0, 0.0, 1.0, (2.0, 2.0))
