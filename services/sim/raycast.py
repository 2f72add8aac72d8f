"""Static world geometry as line segments and circles, the ray cast and the signed distance.

Every polygonal shape (box, wall, polygon, merged block of Moving AI cells) becomes the
closed ring of its edges; circles stay analytic. Two numba kernels work on these
arrays: ``cast_rays`` (all beams against all segments and circles, the nearest
positive hit per beam) and ``signed_distance`` (distance from a point to the nearest
obstacle, negative inside one), which the world uses for collisions.

Pure module: numpy and numba only.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from antnav.services.sim.scenario import Box, Circle, Polygon, StaticShape, Wall


@dataclass(frozen=True)
class Geometry:
    """Obstacles as arrays: ``segments`` (S, 4) rows ``x0, y0, x1, y1``; ``seg_poly`` (S,) the ring
    each segment closes (for inside tests); ``circles`` (C, 3) rows ``cx, cy, r``."""

    segments: np.ndarray
    seg_poly: np.ndarray
    n_polys: int
    circles: np.ndarray

    def __post_init__(self):
        if self.segments.ndim != 2 or self.segments.shape[1] != 4:
            raise ValueError(f"segments must be (S, 4), got {self.segments.shape}")
        if self.seg_poly.shape != (self.segments.shape[0],):
            raise ValueError("seg_poly must have one entry per segment")
        if self.circles.ndim != 2 or self.circles.shape[1] != 3:
            raise ValueError(f"circles must be (C, 3), got {self.circles.shape}")

    @staticmethod
    def empty() -> "Geometry":
        return Geometry(np.zeros((0, 4)), np.zeros(0, np.int64), 0, np.zeros((0, 3)))

    def concat(self, other: "Geometry") -> "Geometry":
        return Geometry(
            np.concatenate([self.segments, other.segments]),
            np.concatenate([self.seg_poly, other.seg_poly + self.n_polys]),
            self.n_polys + other.n_polys,
            np.concatenate([self.circles, other.circles]),
        )


def _ring(points) -> np.ndarray:
    p = np.asarray(points, dtype=float)
    return np.hstack([p, np.roll(p, -1, axis=0)])


def geometry_from_shapes(shapes: tuple[StaticShape, ...] | list) -> Geometry:
    """Segments for boxes, walls and polygons; circles kept analytic."""
    rings, circles = [], []
    for shape in shapes:
        if isinstance(shape, Circle):
            circles.append((shape.center[0], shape.center[1], shape.radius))
        elif isinstance(shape, Wall):
            rings.append(_ring(shape.as_box().corners()))
        elif isinstance(shape, Box):
            rings.append(_ring(shape.corners()))
        elif isinstance(shape, Polygon):
            rings.append(_ring(shape.points))
        else:
            raise TypeError(f"not a static shape: {shape!r}")
    return _assemble(rings, circles)


def _assemble(rings, circles) -> Geometry:
    if rings:
        segs = np.concatenate(rings)
        ids = np.concatenate([np.full(len(r), i, np.int64) for i, r in enumerate(rings)])
    else:
        segs, ids = np.zeros((0, 4)), np.zeros(0, np.int64)
    circ = np.asarray(circles, dtype=float).reshape(-1, 3)
    return Geometry(np.ascontiguousarray(segs, dtype=float), ids, len(rings), circ)


def merge_blocked_cells(blocked: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Cover the True cells of ``blocked[row, col]`` with rectangles ``(r0, r1, c0, c1)`` inclusive.

    Runs along each row first, then a run is extended over following rows that have
    exactly the same run; on maze-like maps this cuts the rectangle count several-fold,
    which is what keeps the ray cast within budget.
    """
    blocked = np.asarray(blocked, dtype=bool)
    h, _ = blocked.shape
    open_rects: dict[tuple[int, int], int] = {}  # (c0, c1) -> first row
    out = []
    for r in range(h + 1):
        runs = set()
        if r < h:
            row = np.concatenate([[False], blocked[r], [False]])
            edges = np.flatnonzero(row[1:] != row[:-1])
            runs = {(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2])}
        for key in list(open_rects):
            if key not in runs:
                out.append((open_rects.pop(key), r - 1, key[0], key[1]))
        for key in runs:
            open_rects.setdefault(key, r)
    return out


def geometry_from_grid(blocked_world: np.ndarray, cell_size: float, border: bool = True) -> Geometry:
    """Boxes for the blocked cells of a map indexed ``[world_row, col]`` (world row 0 at y = 0).

    Cell ``(world_row, col)`` is the square of side ``cell_size`` centred on
    ``(col * cell_size, world_row * cell_size)`` (services/sim/movingai.py). With
    ``border`` the map is framed by a ring of blocked cells, so that the robot cannot
    leave it and beams stop at its edge.
    """
    blocked = np.asarray(blocked_world, dtype=bool)
    offset = 0
    if border:
        blocked = np.pad(blocked, 1, constant_values=True)
        offset = 1
    rings = []
    s = cell_size
    for r0, r1, c0, c1 in merge_blocked_cells(blocked):
        x0, x1 = (c0 - offset - 0.5) * s, (c1 - offset + 0.5) * s
        y0, y1 = (r0 - offset - 0.5) * s, (r1 - offset + 0.5) * s
        rings.append(_ring([(x1, y1), (x0, y1), (x0, y0), (x1, y0)]))
    return _assemble(rings, [])


@njit(cache=True)
def _point_segment_distance(px, py, x0, y0, x1, y1):
    ex, ey = x1 - x0, y1 - y0
    ll = ex * ex + ey * ey
    t = 0.0
    if ll > 0.0:
        t = ((px - x0) * ex + (py - y0) * ey) / ll
        t = min(1.0, max(0.0, t))
    dx, dy = px - (x0 + t * ex), py - (y0 + t * ey)
    return math.sqrt(dx * dx + dy * dy)


@njit(cache=True)
def cast_rays(ox, oy, angles, segments, circles, range_max):
    """Distance along each world-frame ``angles[i]`` from ``(ox, oy)`` to the first obstacle.

    Ray ``o + t d`` meets segment ``p + u e`` at ``t = (w x e) / (d x e)``,
    ``u = (w x d) / (d x e)`` with ``w = p - o``; a hit needs ``t >= 0`` and
    ``0 <= u <= 1``. Circles: the smaller non-negative root of
    ``|o + t d - c|^2 = r^2``. Returns float64 ``inf`` where nothing lies within
    ``range_max``. Segments farther than ``range_max`` from the origin are culled first.
    """
    n_seg = segments.shape[0]
    keep = np.empty(n_seg, np.int64)
    k = 0
    for j in range(n_seg):
        if _point_segment_distance(ox, oy, segments[j, 0], segments[j, 1], segments[j, 2], segments[j, 3]) <= range_max:
            keep[k] = j
            k += 1
    n_circ = circles.shape[0]
    out = np.empty(angles.shape[0], np.float64)
    for i in range(angles.shape[0]):
        dx, dy = math.cos(angles[i]), math.sin(angles[i])
        best = np.inf
        for kk in range(k):
            j = keep[kk]
            px, py = segments[j, 0], segments[j, 1]
            ex, ey = segments[j, 2] - px, segments[j, 3] - py
            den = dx * ey - dy * ex
            if abs(den) < 1e-12:
                continue  # parallel: a grazing beam sees the adjacent edges instead
            wx, wy = px - ox, py - oy
            t = (wx * ey - wy * ex) / den
            if t < 0.0 or t >= best:
                continue
            u = (wx * dy - wy * dx) / den
            if 0.0 <= u <= 1.0:
                best = t
        for j in range(n_circ):
            fx, fy, r = ox - circles[j, 0], oy - circles[j, 1], circles[j, 2]
            b = fx * dx + fy * dy
            disc = b * b - (fx * fx + fy * fy - r * r)
            if disc < 0.0:
                continue
            sq = math.sqrt(disc)
            t = -b - sq
            if t < 0.0:
                t = -b + sq  # origin inside the circle: the exit point
            if 0.0 <= t < best:
                best = t
        out[i] = best if best <= range_max else np.inf
    return out


@njit(cache=True)
def signed_distance(px, py, segments, seg_poly, n_polys, circles):
    """Distance from ``(px, py)`` to the nearest obstacle boundary, negative inside an obstacle.

    Inside a ring is decided by the even-odd crossing rule on that ring's own edges.
    Returns ``inf`` for an empty world.
    """
    best = np.inf
    if n_polys > 0:
        dmin = np.full(n_polys, np.inf)
        cross = np.zeros(n_polys, np.int64)
        for j in range(segments.shape[0]):
            x0, y0, x1, y1 = segments[j, 0], segments[j, 1], segments[j, 2], segments[j, 3]
            p = seg_poly[j]
            d = _point_segment_distance(px, py, x0, y0, x1, y1)
            if d < dmin[p]:
                dmin[p] = d
            if (y0 > py) != (y1 > py):
                xc = x0 + (py - y0) * (x1 - x0) / (y1 - y0)
                if px < xc:
                    cross[p] += 1
        for p in range(n_polys):
            d = -dmin[p] if cross[p] % 2 == 1 else dmin[p]
            if d < best:
                best = d
    for j in range(circles.shape[0]):
        d = math.hypot(px - circles[j, 0], py - circles[j, 1]) - circles[j, 2]
        if d < best:
            best = d
    return best
