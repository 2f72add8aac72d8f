"""``antnav bench cycle``: the time of one full planning cycle, stage by stage.

One cycle is what the stack does per scan: perception (a 720-beam scan and the pose to the
expanded local grid, ``antnav.services.perception.build_grid``), the sub-goal (Eq. 4,
``antnav.services.subgoal.select_subgoal``) and the improved ACO from the robot's cell to the
sub-goal (20 ants, 30 iterations by default), with a numpy Generator seeded per cycle as a
service seeds it from the scan's stamp.

The scans are synthetic and seeded: axis-aligned boxes scattered over a 20 m square, robot
poses in the free space, goals 4 to 12 m away, beams ray-cast by ``antnav.services.sim.raycast``
before timing starts. Everything is compiled and run a few times first, then each stage
and the total are timed with ``time.perf_counter_ns`` over ``--cycles`` cycles, pinned to
one core when the platform allows it. Targets (one core): p50 <= 1 ms on a 9x9 grid;
p50 <= 2 ms and p99 <= 5 ms on 17x17.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import numpy as np

from antnav.services.perception import PerceptionParams, build_grid
from antnav.services.perception import warmup as perception_warmup
from antnav.services.planner.aco import ACOParams, ImprovedACO
from antnav.services.planner.base import PlanStatus
from antnav.services.sim.raycast import cast_rays
from antnav.services.subgoal import NoSubgoal, SubgoalParams, select_subgoal

from .targets import exit_code

# grid side -> (p50 target ms, p99 target ms or None)
TARGETS_MS: dict[int, tuple[float, float | None]] = {9: (1.0, None), 17: (2.0, 5.0)}

N_BEAMS = 720
RANGE_MIN = 0.05
RANGE_MAX = 8.0
WORLD_HALF = 10.0  # the box world spans [-10, 10] m in x and y
N_BOXES = 80
RESOLUTION = 0.2  # m per cell; with the margin below the expansion is one cell (the paper's 8 neighbours)
ROBOT_RADIUS = 0.15
SAFETY = 0.05
WARMUP_CYCLES = 20
STAGES = ("perception", "subgoal", "planner", "total")


def _box_segments(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Boxes (N, 4: xmin, ymin, xmax, ymax) and their edges as ray-cast segments (4N, 4)."""
    centres = rng.uniform(-WORLD_HALF, WORLD_HALF, size=(N_BOXES, 2))
    sizes = rng.uniform(0.3, 1.5, size=(N_BOXES, 2))
    boxes = np.hstack([centres - sizes / 2, centres + sizes / 2])
    segs = []
    for x0, y0, x1, y1 in boxes:
        segs += [(x0, y0, x1, y0), (x1, y0, x1, y1), (x1, y1, x0, y1), (x0, y1, x0, y0)]
    # The outer walls, so that most beams have a return.
    h = WORLD_HALF + 1.0
    segs += [(-h, -h, h, -h), (h, -h, h, h), (h, h, -h, h), (-h, h, -h, -h)]
    return boxes, np.array(segs, dtype=np.float64)


def _clearance(boxes: np.ndarray, x: float, y: float) -> float:
    dx = np.maximum(np.maximum(boxes[:, 0] - x, x - boxes[:, 2]), 0.0)
    dy = np.maximum(np.maximum(boxes[:, 1] - y, y - boxes[:, 3]), 0.0)
    return float(np.min(np.hypot(dx, dy)))


def make_cycles(n: int, seed: int) -> list[tuple[np.ndarray, tuple[float, float, float], tuple[float, float]]]:
    """``n`` (ranges float32, pose, goal) of one seeded box world."""
    rng = np.random.default_rng(seed)
    boxes, segments = _box_segments(rng)
    circles = np.zeros((0, 3))
    angles = -math.pi + np.arange(N_BEAMS) * (2 * math.pi / N_BEAMS)
    out = []
    while len(out) < n:
        x, y = rng.uniform(-WORLD_HALF + 1, WORLD_HALF - 1, size=2)
        if _clearance(boxes, x, y) < ROBOT_RADIUS + SAFETY + RESOLUTION:
            continue
        yaw = float(rng.uniform(-math.pi, math.pi))
        dist, bearing = rng.uniform(4.0, 12.0), rng.uniform(-math.pi, math.pi)
        goal = (float(x + dist * math.cos(bearing)), float(y + dist * math.sin(bearing)))
        world = cast_rays(float(x), float(y), angles + yaw, segments, circles, RANGE_MAX)
        out.append((world.astype(np.float32), (float(x), float(y), yaw), goal))
    return out


def _pin_one_core() -> int | None:
    if not hasattr(os, "sched_setaffinity"):
        return None
    try:
        cpu = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpu})
        return cpu
    except OSError:
        return None


def run(grid: int = 17, ants: int = 20, iters: int = 30, cycles: int = 500, seed: int = 0,
        pin: bool = True) -> dict:
    """Time ``cycles`` cycles; returns the figures as a JSON-ready dict."""
    cpu = _pin_one_core() if pin else None
    perception = PerceptionParams(
        resolution=RESOLUTION,
        grid_cells=grid,
        robot_radius=ROBOT_RADIUS,
        safety_distance=SAFETY,
        expansion_metric="chebyshev",
        max_range=RANGE_MAX,
    )
    # The paper's cycle: Euclidean ds, no memory (the memory and its field: `antnav bench map`).
    subgoal = SubgoalParams(distance="euclidean")
    planner = ImprovedACO(ACOParams(ants=ants, iterations=iters))
    perception_warmup()
    planner.warmup()

    samples = make_cycles(WARMUP_CYCLES + cycles, seed)
    times = {s: np.zeros(cycles, dtype=np.int64) for s in STAGES}
    statuses: dict[str, int] = {}
    timed = 0
    for i, (ranges, pose, goal) in enumerate(samples):
        t0 = time.perf_counter_ns()
        grid_result = build_grid(ranges, -math.pi, 2 * math.pi / N_BEAMS, RANGE_MIN, RANGE_MAX,
                                 pose, perception)
        t1 = time.perf_counter_ns()
        local = grid_result.grid
        try:
            sg = select_subgoal(local, pose, goal, subgoal)
        except NoSubgoal:
            t2 = t3 = time.perf_counter_ns()
            status = "no_subgoal"
        else:
            t2 = time.perf_counter_ns()
            rng = np.random.default_rng((seed, i))  # a service seeds from config and stamp
            result = planner.plan(local.cells, (local.robot_row, local.robot_col), (sg.row, sg.col), rng)
            t3 = time.perf_counter_ns()
            status = result.status.value
        if i < WARMUP_CYCLES:
            continue
        times["perception"][timed] = t1 - t0
        times["subgoal"][timed] = t2 - t1
        times["planner"][timed] = t3 - t2
        times["total"][timed] = t3 - t0
        statuses[status] = statuses.get(status, 0) + 1
        timed += 1

    stages = {
        s: {"p50_ms": float(np.percentile(v, 50)) / 1e6, "p99_ms": float(np.percentile(v, 99)) / 1e6,
            "max_ms": float(np.max(v)) / 1e6}
        for s, v in times.items()
    }
    target = TARGETS_MS.get(grid)
    if target is None:
        targets = {"p50_ms": None, "p99_ms": None, "met": None}
    else:
        p50_t, p99_t = target
        met = all(verdicts(grid, stages["total"]["p50_ms"], stages["total"]["p99_ms"]).values())
        targets = {"p50_ms": p50_t, "p99_ms": p99_t, "met": bool(met)}
    return {
        "grid": grid,
        "ants": ants,
        "iters": iters,
        "cycles": cycles,
        "seed": seed,
        "beams": N_BEAMS,
        "resolution_m": RESOLUTION,
        "cpu": cpu,
        "stages": stages,
        "statuses": statuses,
        "plan_ok": statuses.get(PlanStatus.OK.value, 0),
        "targets": targets,
    }


def verdicts(grid: int, total_p50_ms: float, total_p99_ms: float,
             targets: dict[int, tuple[float, float | None]] = TARGETS_MS) -> dict[str, bool]:
    """Whether the cycle's total time meets the targets of a ``grid``-cell grid (empty: none defined)."""
    if grid not in targets:
        return {}
    p50_t, p99_t = targets[grid]
    out = {f"total p50 {total_p50_ms:.3f} ms <= {p50_t} ms on a {grid}x{grid} grid": total_p50_ms <= p50_t}
    if p99_t is not None:
        out[f"total p99 {total_p99_ms:.3f} ms <= {p99_t} ms on a {grid}x{grid} grid"] = total_p99_ms <= p99_t
    return out


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def _grid_side(text: str) -> int:
    value = int(text)
    if value < 3 or value % 2 == 0:
        raise argparse.ArgumentTypeError(f"grid must be odd and >= 3, got {value}")
    return value


def _report(r: dict) -> str:
    lines = [
        f"cycle benchmark: {r['grid']}x{r['grid']} grid, {r['ants']} ants x {r['iters']} iterations, "
        f"{r['cycles']} cycles, seed {r['seed']}, cpu {r['cpu'] if r['cpu'] is not None else 'not pinned'}",
        f"{'stage':<12}{'p50 ms':>10}{'p99 ms':>10}{'max ms':>10}",
    ]
    for s in STAGES:
        st = r["stages"][s]
        lines.append(f"{s:<12}{st['p50_ms']:>10.3f}{st['p99_ms']:>10.3f}{st['max_ms']:>10.3f}")
    lines.append("plan statuses: " + ", ".join(f"{k} {v}" for k, v in sorted(r["statuses"].items())))
    t = r["targets"]
    if t["met"] is None:
        lines.append(f"targets: none defined for a {r['grid']}x{r['grid']} grid (9 and 17 have targets)")
    else:
        want = f"p50 <= {t['p50_ms']} ms" + (f", p99 <= {t['p99_ms']} ms" if t["p99_ms"] is not None else "")
        lines.append(f"targets ({want}) met: {'yes' if t['met'] else 'no'}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="antnav bench cycle", description=__doc__.splitlines()[0])
    ap.add_argument("--grid", type=_grid_side, default=17, help="local grid side in cells (odd; 9 and 17 have targets)")
    ap.add_argument("--ants", type=_positive_int, default=20)
    ap.add_argument("--iters", type=_positive_int, default=30)
    ap.add_argument("--cycles", type=_positive_int, default=500)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-pin", action="store_true", help="do not pin the process to one core")
    ap.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    ap.add_argument("--check", action="store_true", help="exit 1 when a target is missed")
    args = ap.parse_args(argv)
    if args.check and args.grid not in TARGETS_MS:
        print(f"antnav bench cycle: --check: no targets for a {args.grid}x{args.grid} grid "
              f"(grids with targets: {', '.join(map(str, TARGETS_MS))})", file=sys.stderr)
        return 2
    result = run(args.grid, args.ants, args.iters, args.cycles, args.seed, pin=not args.no_pin)
    print(json.dumps(result) if args.json else _report(result))
    if not args.check:
        return 0
    total = result["stages"]["total"]
    return exit_code(verdicts(args.grid, total["p50_ms"], total["p99_ms"]), "antnav bench cycle")


if __name__ == "__main__":
    sys.exit(main())
