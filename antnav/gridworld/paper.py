"""``antnav paper``: the paper's Table 2, Table 3 and Fig. 5 in the grid-world runner.

    antnav paper [--out DIR] [--runs 10] [--distance euclidean|map] [--json]

The setup is the paper's simulation (section 4.1): a 40 m square map of 1.5 m
cells (``services/sim/scenarios/paper40.map``, 27 x 27), a LiDAR radius of four
cells, the eight neighbours of an occupied cell excluded, one cell per step.
Every run is one ``antnav.gridworld.episode.run_episode`` with seed = run index.

* Table 2: the improved ACO with the three parameter groups of Table 1,
  (alpha, beta, omega, delta, zeta) = (4, 1.8, 1, 1, 0), (4, 1.8, 1, 0.7, 0.3),
  (4, 2, 3, 0.7, 0.3): alpha, beta, omega weigh the sub-goal cost (Eq. 4),
  delta and zeta the ants' score (Eq. 14). Best / worst / average of the
  executed path length (m) and of its corners, each column on its own (the
  paper's table reads that way: its group 1 average corner count equals its
  worst), over the runs that reached the goal.
* Table 3: the improved ACO (group 2), the conventional ACO, A*, APF and BFO,
  all behind the same sub-goal selection (group 2 weights) and the same
  one-cell motion: success rate, best and average path length (m), average
  corners and steps (the grid world's counterpart of the paper's time column),
  planning time per step, and the full-map optimum (``fullmap.py``) beside them.
  A* and APF ignore the rng, so their runs are identical.
* Figure ``paths.png`` (like Fig. 5a/5b): the map with each planner's run-0
  trajectory, and the distance to the goal against the step.

The sub-goal uses the paper's Euclidean ds (``distance: euclidean``); ``--distance map`` runs
the same tables with antnav's default, ds from the memory's goal-distance field (docs/mapping.md).

Writes ``table2.md``, ``table3.md``, ``tables.json`` and ``paths.png`` into
``--out`` and prints the tables (or, with ``--json``, the JSON document).
"""
from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from antnav.gridworld.episode import (
    PAPER40_CELL_SIZE,
    PAPER40_GOAL,
    PAPER40_MAP,
    PAPER40_START,
    EpisodeParams,
    EpisodeResult,
    load_occupancy,
    run_episode,
)
from antnav.gridworld.fullmap import expand_obstacles, full_map_optimum
from antnav.services.planner.registry import make_planner
from antnav.services.subgoal.cost import SubgoalParams

# Table 1 of the paper: (alpha, beta, omega, delta, zeta).
GROUPS = {
    "group 1": (4.0, 1.8, 1.0, 1.0, 0.0),
    "group 2": (4.0, 1.8, 1.0, 0.7, 0.3),
    "group 3": (4.0, 2.0, 3.0, 0.7, 0.3),
}
TABLE3_GROUP = "group 2"
# Table 3 rows: label -> (registry name, planner parameters).
PLANNERS = {
    "improved ACO (group 2)": ("improved_aco", {"delta": 0.7, "zeta": 0.3}),
    "conventional ACO": ("aco", {}),
    "A*": ("astar", {}),
    "APF": ("apf", {}),
    "BFO": ("bfo", {}),
}


def _subgoal_params(group: str, distance: str = "euclidean") -> SubgoalParams:
    alpha, beta, omega, _, _ = GROUPS[group]
    return SubgoalParams(alpha=alpha, beta=beta, omega=omega, distance=distance)


def _run_record(result: EpisodeResult) -> dict:
    return {
        "reached": result.reached,
        "reason": result.reason,
        "detail": result.detail,
        "steps": result.steps,
        "length_m": round(result.length_m, 4),
        "corners": result.corners,
        "plan_time_ms_per_step": round(1e3 * result.plan_time_s / max(len(result.subgoals), 1), 4),
        "plan_time_max_ms": round(1e3 * result.plan_time_max_s, 4),
    }


def _stats(values: list[float]) -> dict:
    if not values:
        return {"best": None, "worst": None, "average": None}
    return {"best": float(min(values)), "worst": float(max(values)), "average": float(np.mean(values))}


def run_table2(occ, runs: int, params: EpisodeParams, distance: str = "euclidean") -> tuple[dict, dict]:
    """Table 2: {group: {...stats...}} and each group's run-0 result."""
    table, firsts = {}, {}
    for group, (alpha, beta, omega, delta, zeta) in GROUPS.items():
        planner = make_planner("improved_aco", delta=delta, zeta=zeta)
        subgoal = _subgoal_params(group, distance)
        results = [run_episode(occ, PAPER40_START, PAPER40_GOAL, planner, subgoal, seed, params)
                   for seed in range(runs)]
        reached = [r for r in results if r.reached]
        table[group] = {
            "params": {"alpha": alpha, "beta": beta, "omega": omega, "delta": delta, "zeta": zeta},
            "reached": len(reached),
            "runs": runs,
            "length_m": _stats([r.length_m for r in reached]),
            "corners": _stats([r.corners for r in reached]),
            "per_run": [_run_record(r) for r in results],
        }
        firsts[group] = results[0]
    return table, firsts


def run_table3(occ, runs: int, params: EpisodeParams, optimum_m: float,
               distance: str = "euclidean") -> tuple[dict, dict]:
    """Table 3: {planner label: {...}} and each planner's run-0 result for the figure."""
    table, firsts = {}, {}
    subgoal = _subgoal_params(TABLE3_GROUP, distance)
    for label, (name, kwargs) in PLANNERS.items():
        planner = make_planner(name, **kwargs)
        results = [run_episode(occ, PAPER40_START, PAPER40_GOAL, planner, subgoal, seed, params)
                   for seed in range(runs)]
        reached = [r for r in results if r.reached]
        lengths = [r.length_m for r in reached]
        steps_planned = sum(len(r.subgoals) for r in results)
        table[label] = {
            "planner": name,
            "params": kwargs,
            "success_rate": len(reached) / runs,
            "best_length_m": min(lengths) if lengths else None,
            "average_length_m": float(np.mean(lengths)) if lengths else None,
            "average_corners": float(np.mean([r.corners for r in reached])) if reached else None,
            "average_steps": float(np.mean([r.steps for r in reached])) if reached else None,
            "plan_time_ms_per_step": 1e3 * sum(r.plan_time_s for r in results) / max(steps_planned, 1),
            "full_map_optimum_m": optimum_m,
            "failures": sorted({f"{r.reason}: {r.detail}" for r in results if not r.reached}),
            "per_run": [_run_record(r) for r in results],
        }
        firsts[label] = results[0]
    return table, firsts


def _fmt(value, digits: int = 2) -> str:
    if value is None:
        return "-"
    if isinstance(value, int):
        return str(value)
    return f"{value:.{digits}f}"


def table2_markdown(table: dict) -> str:
    groups = list(table)
    head = "| Results | " + " | ".join(f"{g} length (m) | {g} corners" for g in groups) + " |"
    sep = "|---" * (1 + 2 * len(groups)) + "|"
    rows = [head, sep]
    for key, label in (("best", "Best"), ("worst", "Worst"), ("average", "Average")):
        cells = []
        for g in groups:
            corners = table[g]["corners"][key]
            cells += [_fmt(table[g]["length_m"][key]), _fmt(corners, 1 if key == "average" else 0)]
        rows.append(f"| {label} | " + " | ".join(cells) + " |")
    reached = []
    for g in groups:
        reached += [f"{table[g]['reached']}/{table[g]['runs']}", ""]
    rows.append("| Reached | " + " | ".join(reached) + " |")
    params = "; ".join(f"{g} ({', '.join(f'{v:g}' for v in table[g]['params'].values())})" for g in groups)
    return (
        "Table 2: improved ACO, path length and corners over the runs that reached the goal\n\n"
        + "\n".join(rows)
        + f"\n\n(alpha, beta, omega, delta, zeta): {params}\n"
    )


def table3_markdown(table: dict) -> str:
    rows = [
        "| Algorithm | Success | Best length (m) | Average length (m) | Corners | Steps | Plan ms/step "
        "| Full-map optimum (m) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for label, row in table.items():
        rows.append(
            f"| {label} | {row['success_rate'] * 100:.0f}% | {_fmt(row['best_length_m'])} | "
            f"{_fmt(row['average_length_m'])} | {_fmt(row['average_corners'], 1)} | "
            f"{_fmt(row['average_steps'], 1)} | {_fmt(row['plan_time_ms_per_step'], 3)} | "
            f"{_fmt(row['full_map_optimum_m'])} |"
        )
    notes = [f"- {label}: {', '.join(row['failures'])}" for label, row in table.items() if row["failures"]]
    text = "Table 3: planners behind the same sub-goal selection (group 2) and one-cell motion\n\n"
    text += "\n".join(rows)
    if notes:
        text += "\n\nFailures:\n" + "\n".join(notes)
    return text + "\n"


def plot_paths(occ: np.ndarray, firsts: dict, optimum_cells: np.ndarray, cell_size: float,
               path: Path) -> None:
    """Fig. 5a/5b: trajectories on the map and the distance to the goal per step."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_map, ax_dist) = plt.subplots(1, 2, figsize=(13, 6))
    h, w = occ.shape
    extent = (-0.5 * cell_size, (w - 0.5) * cell_size, -0.5 * cell_size, (h - 0.5) * cell_size)
    # Obstacles black, their expanded margin (the cells no planner may enter) light grey.
    shade = np.where(occ, 1.0, np.where(expand_obstacles(occ), 0.25, 0.0))
    ax_map.imshow(shade, origin="lower", cmap="Greys", vmin=0.0, vmax=1.0, extent=extent,
                  interpolation="nearest")
    if len(optimum_cells):
        ax_map.plot(optimum_cells[:, 1] * cell_size, optimum_cells[:, 0] * cell_size, ":", color="0.5",
                    label="full-map optimum")
    for label, result in firsts.items():
        traj = result.trajectory * cell_size
        ax_map.plot(traj[:, 1], traj[:, 0], "-", lw=1.6, label=f"{label} ({result.reason})")
        ax_dist.plot(np.arange(len(result.distance_to_goal_m)), result.distance_to_goal_m, label=label)
    ax_map.plot(PAPER40_START[1] * cell_size, PAPER40_START[0] * cell_size, "go", ms=8)
    ax_map.plot(PAPER40_GOAL[1] * cell_size, PAPER40_GOAL[0] * cell_size, "r*", ms=12)
    ax_map.set_xlabel("x (m)")
    ax_map.set_ylabel("y (m)")
    ax_map.set_title("Trajectories (run 0)")
    ax_map.legend(fontsize=7, loc="upper left")
    ax_dist.set_xlabel("step")
    ax_dist.set_ylabel("distance to goal (m)")
    ax_dist.set_title("Convergence")
    ax_dist.grid(True, alpha=0.3)
    ax_dist.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="antnav paper", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="paper_results", help="output folder (default: paper_results)")
    parser.add_argument("--runs", type=int, default=10, help="runs per configuration, seeds 0..runs-1")
    parser.add_argument("--distance", choices=("euclidean", "map"), default="euclidean",
                        help="the sub-goal's ds: the paper's euclidean (default) or antnav's map")
    parser.add_argument("--json", action="store_true", help="print the JSON document instead of the tables")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.runs < 1:
        print("antnav paper: --runs must be >= 1")
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    params = EpisodeParams(lidar_radius=4, cell_size=PAPER40_CELL_SIZE, expansion_cells=1,
                           expansion_metric="chebyshev")
    occ = load_occupancy(PAPER40_MAP)
    t0 = time.perf_counter()
    optimum_cells_len, optimum_cells = full_map_optimum(occ, PAPER40_START, PAPER40_GOAL, 1, "chebyshev")
    optimum_m = optimum_cells_len * params.cell_size
    table2, _ = run_table2(occ, args.runs, params, args.distance)
    table3, firsts = run_table3(occ, args.runs, params, optimum_m, args.distance)
    elapsed = time.perf_counter() - t0

    doc = {
        "setup": {
            "map": PAPER40_MAP.name, "rows": int(occ.shape[0]), "cols": int(occ.shape[1]),
            "cell_size_m": params.cell_size, "start": list(PAPER40_START), "goal": list(PAPER40_GOAL),
            "lidar_radius_cells": params.lidar_radius, "expansion": "chebyshev radius 1 (eight neighbours)",
            "max_steps": params.max_steps, "runs": args.runs, "seeds": list(range(args.runs)),
            "distance": args.distance,
            "full_map_optimum_m": optimum_m if math.isfinite(optimum_m) else None,
            "elapsed_s": round(elapsed, 2),
        },
        "table2": table2,
        "table3": table3,
    }
    t2, t3 = table2_markdown(table2), table3_markdown(table3)
    (out / "table2.md").write_text(t2)
    (out / "table3.md").write_text(t3)
    (out / "tables.json").write_text(json.dumps(doc, indent=2))
    plot_paths(occ, firsts, optimum_cells, params.cell_size, out / "paths.png")
    if args.json:
        print(json.dumps(doc, indent=2))
    else:
        print(t2)
        print(t3)
        print(f"full-map optimum {optimum_m:.2f} m; {elapsed:.1f} s; files in {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
