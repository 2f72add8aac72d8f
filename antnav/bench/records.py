"""One run's record: what a runner returned, reduced to the figures the report compares.

Pure numpy (the world's clearance through ``antnav.services.sim.world``); no transport.

- ``corners``: grid world, ``count_corners`` of the cells moved through (the paper's count). In
  the continuous world the trajectory is first simplified (Douglas-Peucker) to within one
  local-grid cell, then each vertex where the heading turns by more than 10 degrees is a
  corner: the turns a grid path of that resolution would show, not the follower's small wobble.
- ``min_clearance_m``: continuous, the smallest gap between the robot's disc and any obstacle
  (moving ones at their position of the time) over the states of the run; grid world, the
  smallest distance from the robot's cell centre (a point robot) to a blocked cell or the
  map's edge.
- ``convergence``: for planners whose plans report ``best_score_history`` (the ACOs), per
  iteration the number of plans that had found a path by then and the sum of the best score
  so far over each plan's final best score, so that runs pool exactly (``pooled_convergence``).
"""
from __future__ import annotations

import math

import numpy as np

from antnav.services.planner.base import PlanStatus

TRAJECTORY_POINTS = 400  # at most this many points of a trajectory are kept
CORNER_TURN_RAD = math.radians(10.0)
PLAN_STATUSES = frozenset(s.value for s in PlanStatus)  # a Path with one of these came from a planner call


def percentile(values, q: float) -> float | None:
    a = np.asarray(values, dtype=float)
    return float(np.percentile(a, q)) if a.size else None


def thin(points: np.ndarray, n: int = TRAJECTORY_POINTS) -> np.ndarray:
    """At most ``n`` rows of ``points``, evenly spread, first and last kept."""
    if len(points) <= n:
        return points
    return points[np.unique(np.round(np.linspace(0, len(points) - 1, n)).astype(int))]


def trajectory_rows(t, x, y) -> list[list[float]]:
    pts = thin(np.column_stack([t, x, y]).astype(float))
    return [[round(float(a), 3), round(float(b), 4), round(float(c), 4)] for a, b, c in pts]


def _douglas_peucker(points: np.ndarray, tol: float) -> np.ndarray:
    keep = np.zeros(len(points), bool)
    keep[[0, -1]] = True
    stack = [(0, len(points) - 1)]
    while stack:
        i, j = stack.pop()
        if j <= i + 1:
            continue
        a, b = points[i], points[j]
        ab = b - a
        seg = np.hypot(*ab)
        rel = points[i + 1:j] - a
        if seg > 0:
            d = np.abs(ab[0] * rel[:, 1] - ab[1] * rel[:, 0]) / seg
        else:
            d = np.hypot(rel[:, 0], rel[:, 1])
        k = int(np.argmax(d))
        if d[k] > tol:
            keep[i + 1 + k] = True
            stack += [(i, i + 1 + k), (i + 1 + k, j)]
    return points[keep]


def polyline_corners(xy: np.ndarray, tolerance_m: float) -> int:
    """Turns of more than 10 degrees in ``xy`` simplified to within ``tolerance_m``."""
    pts = np.asarray(xy, dtype=float).reshape(-1, 2)
    if len(pts) < 3:
        return 0
    moved = np.concatenate([[True], np.hypot(*np.diff(pts, axis=0).T) > 1e-9])
    pts = pts[moved]
    if len(pts) < 3:
        return 0
    simple = _douglas_peucker(pts, tolerance_m)
    d = np.diff(simple, axis=0)
    heading = np.arctan2(d[:, 1], d[:, 0])
    turn = np.abs((np.diff(heading) + math.pi) % (2 * math.pi) - math.pi)
    return int(np.sum(turn > CORNER_TURN_RAD))


def grid_clearance(occupancy: np.ndarray, cells: np.ndarray) -> float:
    """Smallest distance (cells) from the centres of ``cells`` (row, col) to a blocked cell or the edge."""
    occ = np.asarray(occupancy, dtype=bool)
    cells = np.asarray(cells, dtype=float).reshape(-1, 2)
    h, w = occ.shape
    edge = np.min(np.column_stack([cells[:, 0] + 0.5, h - 0.5 - cells[:, 0], cells[:, 1] + 0.5, w - 0.5 - cells[:, 1]]))
    blocked = np.argwhere(occ).astype(float)
    if not len(blocked):
        return float(edge)
    best = math.inf
    for chunk in np.array_split(cells, max(1, len(cells) // 64)):
        dr = np.maximum(np.abs(chunk[:, None, 0] - blocked[None, :, 0]) - 0.5, 0.0)
        dc = np.maximum(np.abs(chunk[:, None, 1] - blocked[None, :, 1]) - 0.5, 0.0)
        best = min(best, float(np.min(np.hypot(dr, dc))))
    return float(min(best, edge))


def convergence(infos) -> dict | None:
    """Per iteration: plans with a path found so far, and the sum of best-so-far / final best score."""
    hists = [np.asarray(i["best_score_history"], dtype=float) for i in infos
             if isinstance(i, dict) and i.get("best_score_history") is not None]
    if not hists:
        return None
    n = max(len(h) for h in hists)
    hists = np.vstack([h for h in hists if len(h) == n])
    final = hists[:, -1]
    ok = np.isfinite(final) & (final > 0)
    plans = int(len(hists))
    h, final = hists[ok], final[ok]
    found = np.isfinite(h)
    ratio = np.where(found, h / final[:, None], 0.0)
    at_best = np.argmax(h <= final[:, None] * (1 + 1e-12), axis=1) + 1  # first iteration at the final best
    return {"iterations": n, "plans": plans, "found": found.sum(axis=0).tolist(),
            "ratio_sum": np.round(ratio.sum(axis=0), 6).tolist(),
            "iterations_to_best": float(np.mean(at_best)) if len(at_best) else None}


def pooled_convergence(items) -> dict | None:
    """Pool ``convergence`` dicts: mean best-so-far / final per iteration, share of plans with a path."""
    items = [c for c in items if c]
    if not items:
        return None
    n = max(c["iterations"] for c in items)
    items = [c for c in items if c["iterations"] == n]
    plans = sum(c["plans"] for c in items)
    found = np.sum([c["found"] for c in items], axis=0).astype(float)
    ratio_sum = np.sum([c["ratio_sum"] for c in items], axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(found > 0, ratio_sum / np.maximum(found, 1), np.nan)
    weights = [c["plans"] for c in items if c["iterations_to_best"] is not None]
    to_best = [c["iterations_to_best"] for c in items if c["iterations_to_best"] is not None]
    return {"iterations": n, "plans": plans, "ratio": ratio, "found_share": found / max(plans, 1),
            "iterations_to_best": float(np.average(to_best, weights=weights)) if to_best else None}
