"""Beams walked through a square grid: the traversal shared by perception and the mapper.

Pure numpy and numba; no transport imports. Each beam is walked with the exact Amanatides-Woo
grid traversal (every cell the segment touches, not samples of it); see
docs/perception_and_subgoal.md ("The local grid") for how perception uses it and
docs/mapper.md for the mapper.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, uint64


def nudge_returns(ends: np.ndarray, origin, is_return: np.ndarray, nudge: float) -> np.ndarray:
    """The beam end points with every return moved ``nudge`` metres further along its beam.

    A return lies on the obstacle's surface; when that surface coincides with a cell wall (maps
    whose cells align with the grid), rounding and small pose errors may put the return in the
    free cell in front of it. The nudge puts it in the cell behind the surface, where the
    obstacle is. ``origin`` = (x, y) is the sensor.
    """
    e = np.ascontiguousarray(ends, dtype=np.float64).reshape(-1, 2)
    flags = np.ascontiguousarray(is_return, dtype=np.bool_).reshape(-1)
    if flags.shape[0] != e.shape[0]:
        raise ValueError(f"is_return has {flags.shape[0]} entries for {e.shape[0]} end points")
    return _nudge(e, float(origin[0]), float(origin[1]), flags, float(nudge), np.empty_like(e))


@njit(cache=True)
def _nudge(ends, ox, oy, is_return, nudge, out):
    """``nudge_returns`` per beam: ``end + rel * nudge / |rel|`` for a return, ``end + rel * 0``
    otherwise (the operations of the array form, in its order)."""
    for i in range(ends.shape[0]):
        rx = ends[i, 0] - ox
        ry = ends[i, 1] - oy
        dist = math.hypot(rx, ry)
        scale = nudge / dist if is_return[i] and dist > 0 else 0.0
        out[i, 0] = ends[i, 0] + rx * scale
        out[i, 1] = ends[i, 1] + ry * scale
    return out


@njit(cache=True)
def _axis_walk(d, cell, origin):
    """Along one axis of a segment of extent `d` starting at `origin` in `cell`: the step (+1, -1
    or 0), the segment parameter t in [0, 1] of the next cell wall, and t per cell."""
    if d > 0.0:
        return 1, (cell + 1.0 - origin) / d, 1.0 / d
    if d < 0.0:
        return -1, (origin - cell) / -d, -1.0 / d
    return 0, math.inf, math.inf


@njit(cache=True)
def trace_beams(u0, v0, ue, ve, is_return, n, crossed, hit_rc, touched):
    """Walk every beam from the sensor (u0, v0) to its end (ue[i], ve[i]) in cell coordinates.

    Cell coordinates put cell (row, col) at ``[col, col + 1) x [row, row + 1)`` of an n x n
    square (``crossed``, C-contiguous). Cells touched before the end get ``crossed = 1``; the
    end cell too for a no-return beam. The end cell of each return goes into ``hit_rc``
    (possibly outside the square). Each
    cell whose ``crossed`` goes from 0 to 1 is listed once in ``touched`` (flat index
    ``row * n + col``), so a caller can visit the crossed cells without scanning the square.
    Returns ``(number of returns, number of cells listed in touched)``.
    """
    n_hits = 0
    n_touched = 0
    c0 = int(math.floor(u0))
    r0 = int(math.floor(v0))
    cells = crossed.reshape(-1)
    size = uint64(n)
    max_steps = 2 * n + 2  # a monotone walk cannot stay inside an n x n square for longer
    for i in range(ue.shape[0]):
        if not (math.isfinite(ue[i]) and math.isfinite(ve[i])):
            continue  # unreachable after build_grid's checks; keeps the kernel memory-safe
        cx = c0
        cy = r0
        ex = int(math.floor(ue[i]))
        ey = int(math.floor(ve[i]))
        if is_return[i]:
            hit_rc[n_hits, 0] = ey
            hit_rc[n_hits, 1] = ex
            n_hits += 1
        du = ue[i] - u0
        dv = ve[i] - v0
        # Parameter t in [0, 1] along the segment at the next vertical / horizontal cell wall.
        sx, t_max_x, t_dx = _axis_walk(du, cx, u0)
        sy, t_max_y, t_dy = _axis_walk(dv, cy, v0)
        # Counting the wall crossings makes the walk end exactly in the end cell even when the
        # t comparisons round the other way near a corner.
        nx = abs(ex - cx)
        ny = abs(ey - cy)
        # The walk keeps the flat index f = cy * n + cx; indices into ``cells`` are unsigned, so
        # the compiled loop carries no wrap-around for negative indices (about 25% faster).
        f = cy * n + cx
        row_step = sy * n
        inside = True
        for _ in range(min(nx + ny, max_steps)):
            if cells[uint64(f)] == 0:
                cells[uint64(f)] = 1
                touched[n_touched] = f
                n_touched += 1
            if ny == 0 or (nx > 0 and t_max_x < t_max_y):
                cx += sx
                f += sx
                t_max_x += t_dx
                nx -= 1
            else:
                cy += sy
                f += row_step
                t_max_y += t_dy
                ny -= 1
            if uint64(cx) >= size or uint64(cy) >= size:  # cx < 0 or cx >= n, the same for cy
                # Each coordinate moves monotonically: a beam that left the square stays out.
                inside = False
                break
        if inside and not is_return[i] and cells[uint64(f)] == 0:
            cells[uint64(f)] = 1
            touched[n_touched] = f
            n_touched += 1
    return n_hits, n_touched
