"""``antnav bench map``: what the memory of the map costs, and whether it reaches the goal.

Timing (the default): the memory update from one 720-beam scan into a 400 x 400 window at 0.1 m
(``OccupancyMemory.integrate_scan``, the box world and scans of ``antnav bench cycle``: 80 boxes
in a 20 m square, beams ray-cast to 8 m), the map the mapper publishes (``codes()``, the margin
included), and the goal-distance field on a 400 x 400 map (``field_on_map``: a 40 m square of
120 boxes with the 0.4 m margin, the goal and the robot at random free cells, the whole window
in the field's region). Warmed up, pinned to one core where the platform allows, p50 / p99 / max
per stage against the targets (update p50 <= 1 ms, field p50 <= 5 ms), in wall time and in the
thread's CPU time (``time.thread_time_ns``): on a shared machine the wall time grows with the
load, the CPU time is what the work costs one core. ``--runs N`` repeats the whole measurement N
times in one process (the same scans and maps each time) and says for each run which targets it
met: on a shared machine one run's figures move with the other work by tens of percent.

``--movingai``: the acceptance table of docs/mapper.md instead (``antnav.gridworld.movingai``):
every Moving AI map of ``--data`` with antnav's ``map`` and ``euclidean`` sub-goal and the
freespace reference.

    antnav bench map [--scans N] [--fields N] [--runs N] [--seed S] [--no-pin] [--json]
    antnav bench map --movingai [--data DIR] [--maps NAME ...] [--count 20] [--json]
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from antnav.bench.cycle import N_BEAMS, RANGE_MAX, RANGE_MIN, _pin_one_core, make_cycles
from antnav.services.common.expansion import expand_obstacles
from antnav.services.common.field import blocked_cells, field_on_map
from antnav.services.common.field import warmup as field_warmup
from antnav.services.common.grid import FREE, OCCUPIED
from antnav.services.mapper import MapperParams, OccupancyMemory
from antnav.services.mapper import warmup as mapper_warmup

TARGETS_MS = {"update": 1.0, "field": 5.0}  # p50, one core
WINDOW = 400
RESOLUTION = 0.1
FIELD_BOXES = 120
WARMUP = 10


def _stats(ns: list[int], cpu_ns: list[int]) -> dict:
    v = np.asarray(ns, dtype=np.float64) / 1e6
    c = np.asarray(cpu_ns, dtype=np.float64) / 1e6
    return {"p50_ms": float(np.percentile(v, 50)), "p99_ms": float(np.percentile(v, 99)), "max_ms": float(v.max()),
            "cpu_p50_ms": float(np.percentile(c, 50)), "cpu_p99_ms": float(np.percentile(c, 99))}


def _timed(call):
    """(wall ns, thread CPU ns, result) of one call."""
    c0, t0 = time.thread_time_ns(), time.perf_counter_ns()
    out = call()
    return time.perf_counter_ns() - t0, time.thread_time_ns() - c0, out


def field_map(rng: np.random.Generator, params: MapperParams) -> np.ndarray:
    """A 400 x 400 map of grid codes: boxes over the whole 40 m window with the robot's margin."""
    codes = np.full((WINDOW, WINDOW), FREE, dtype=np.int8)
    for _ in range(FIELD_BOXES):
        r, c = rng.integers(0, WINDOW, 2)
        h, w = rng.integers(3, 15, 2)
        codes[r:r + h, c:c + w] = OCCUPIED
    codes[0, :] = codes[-1, :] = codes[:, 0] = codes[:, -1] = OCCUPIED
    margin = math.ceil((params.robot_radius + params.safety_distance) / RESOLUTION - 1e-9)
    return expand_obstacles(codes, margin, params.expansion_metric, into_unknown=True)


def run(scans: int = 500, fields: int = 100, seed: int = 0, pin: bool = True, runs: int = 1) -> dict:
    """The timing of ``runs`` runs; the figures of the first at the top level (as for one run),
    every run's under ``runs``."""
    pinned = _pin_one_core() if pin else None
    mapper_warmup()
    field_warmup()
    results = [_one_run(scans, fields, seed) for _ in range(runs)]
    out = dict(results[0], cpu=pinned)
    if runs > 1:
        out["runs"] = results
    return out


def _one_run(scans: int, fields: int, seed: int) -> dict:
    params = MapperParams(resolution=RESOLUTION, size_cells=WINDOW)
    samples = make_cycles(WARMUP + scans, seed)
    memory = OccupancyMemory(params, (0.0, 0.0))
    increment = 2 * math.pi / N_BEAMS
    times: dict[str, tuple[list, list]] = {k: ([], []) for k in ("update", "codes", "field")}

    def keep(stage, wall, cpu):
        times[stage][0].append(wall)
        times[stage][1].append(cpu)

    for i, (ranges, pose, _goal) in enumerate(samples):
        wall, cpu, _ = _timed(lambda: memory.integrate_scan(ranges, -math.pi, increment, RANGE_MIN, RANGE_MAX, pose))
        if i >= WARMUP:
            keep("update", wall, cpu)
        if i >= WARMUP and i % 5 == 0:
            keep("codes", *_timed(memory.codes)[:2])
    known = memory.known_box()

    rng = np.random.default_rng(seed)
    blocked = blocked_cells(field_map(rng, params))
    free = np.argwhere(~blocked)
    reached = 0
    for i in range(WARMUP + fields):
        (gr, gc), (rr, rc) = free[rng.integers(len(free), size=2)]
        goal = (gc * RESOLUTION, gr * RESOLUTION)
        wall, cpu, field = _timed(lambda: field_on_map(blocked, 0.0, 0.0, RESOLUTION, goal,
                                                       keep=(rr - 10, rr + 11, rc - 10, rc + 11)))
        if i >= WARMUP:
            keep("field", wall, cpu)
            reached += bool(np.isfinite(field.dist[rr - field.row0, rc - field.col0]))
    stages = {k: _stats(*v) for k, v in times.items()}
    targets = {k: {"p50_ms": t, "met": stages[k]["p50_ms"] <= t, "cpu_met": stages[k]["cpu_p50_ms"] <= t}
               for k, t in TARGETS_MS.items()}
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    return {"window": WINDOW, "resolution_m": RESOLUTION, "beams": N_BEAMS, "range_max_m": RANGE_MAX,
            "scans": scans, "fields": fields, "seed": seed, "stages": stages, "targets": targets,
            "known_cells": None if known is None else [known[1] - known[0], known[3] - known[2]],
            "field_region_cells": [int(field.dist.shape[0]), int(field.dist.shape[1])],
            "robots_with_a_way": reached, "load_average_1min": load}


def _report(r: dict) -> str:
    lines = [f"map benchmark: {r['window']}x{r['window']} window at {r['resolution_m']} m, {r['beams']}-beam scans "
             f"to {r['range_max_m']} m, {r['scans']} scans, {r['fields']} fields, seed {r['seed']}, "
             f"cpu {r['cpu'] if r['cpu'] is not None else 'not pinned'}",
             f"load average {r['load_average_1min']:.2f}" if r.get("load_average_1min") is not None else "",
             f"{'stage':<34}{'p50 ms':>10}{'p99 ms':>10}{'max ms':>10}{'cpu p50':>10}{'cpu p99':>10}"]
    names = {"update": "memory update (one scan)", "codes": "map with margin (codes)",
             "field": f"goal-distance field ({r['field_region_cells'][0]}x{r['field_region_cells'][1]})"}
    for key, label in names.items():
        st = r["stages"][key]
        lines.append(f"{label:<34}{st['p50_ms']:>10.3f}{st['p99_ms']:>10.3f}{st['max_ms']:>10.3f}"
                     f"{st['cpu_p50_ms']:>10.3f}{st['cpu_p99_ms']:>10.3f}")
    for key, t in r["targets"].items():
        lines.append(f"target {key} p50 <= {t['p50_ms']} ms: wall {'met' if t['met'] else 'not met'}, "
                     f"cpu {'met' if t['cpu_met'] else 'not met'}")
    runs = r.get("runs")
    if runs:
        lines.append(f"{len(runs)} runs (cpu p50 / p99 ms, load average):")
        for i, run_ in enumerate(runs, 1):
            st, t = run_["stages"], run_["targets"]
            cells = [f"{k} {st[k]['cpu_p50_ms']:.3f} / {st[k]['cpu_p99_ms']:.3f} "
                     f"({'met' if t[k]['cpu_met'] else 'NOT met'})" for k in TARGETS_MS]
            load = run_.get("load_average_1min")
            lines.append(f"  run {i}: " + ", ".join(cells) + (f", load {load:.2f}" if load is not None else ""))
        for k in TARGETS_MS:
            met = sum(run_["targets"][k]["cpu_met"] for run_ in runs)
            lines.append(f"target {k} cpu p50 <= {TARGETS_MS[k]} ms met in {met} of {len(runs)} runs")
    return "\n".join(lines)


def _default_data() -> Path | None:
    env = os.environ.get("ANTNAV_SHARED_DATA")
    repo = Path(__file__).resolve().parents[2]
    for base in ([Path(env)] if env else []) + [repo.parent / "shared" / "data", Path("/work/shared/data")]:
        if (base / "movingai").is_dir():
            return base / "movingai"
    return None


def movingai_main(args) -> int:
    from antnav.gridworld import movingai

    data = Path(args.data) if args.data else _default_data()
    if data is None or not data.is_dir():
        print("antnav bench map: no Moving AI folder found; give --data DIR", file=sys.stderr)
        return 2
    maps = movingai.default_maps(data)
    if args.maps:
        wanted = set(args.maps)
        unknown = wanted - {p.stem for p in maps}
        if unknown:
            print(f"antnav bench map: no map(s) {', '.join(sorted(unknown))} in {data}", file=sys.stderr)
            return 2
        maps = [p for p in maps if p.stem in wanted]
    say = None if args.json else (lambda text: print(f"[bench map] {text}", file=sys.stderr, flush=True))
    runs = movingai.run_maps(maps, count=args.count, progress=say)
    table = movingai.table(runs)
    print(json.dumps({"table": table, "runs": runs}) if args.json else movingai.render(table))
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="antnav bench map", description=__doc__.splitlines()[0])
    ap.add_argument("--movingai", action="store_true", help="the Moving AI acceptance table instead of timing")
    ap.add_argument("--data", default=None, help="folder of Moving AI .map/.scen files (with --movingai)")
    ap.add_argument("--maps", nargs="*", default=None, help="only these maps (file stems), with --movingai")
    ap.add_argument("--count", type=int, default=20, help="scenarios per map, with --movingai")
    ap.add_argument("--scans", type=int, default=500)
    ap.add_argument("--fields", type=int, default=100)
    ap.add_argument("--runs", type=int, default=1, help="repeat the timing this many times in one process")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-pin", action="store_true", help="do not pin the process to one core")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args(argv)
    if min(args.scans, args.fields, args.count, args.runs) < 1:
        print("antnav bench map: --scans, --fields, --count and --runs must be >= 1", file=sys.stderr)
        return 2
    if args.movingai:
        return movingai_main(args)
    result = run(args.scans, args.fields, args.seed, pin=not args.no_pin, runs=args.runs)
    print(json.dumps(result) if args.json else _report(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
