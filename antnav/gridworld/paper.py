"""``antnav paper``: the paper's Tables 2 and 3 and Figs. 3 and 5, as a preset of ``antnav bench run``.

    antnav paper [--out DIR] [--runs 10] [--jobs J] [--mode gridworld|stack] [--distance euclidean|map] [--json]

is ``antnav bench run --preset paper --seeds RUNS --out DIR`` followed by the paper's tables
printed beside ours. The preset (``preset``):

* the case: the paper's simulation (section 4.1), a 40 m square map of 1.5 m cells
  (``services/sim/scenarios/paper40.map``, 27 x 27), start (row 2, col 2), goal (24, 24), a LiDAR
  radius of four cells, the eight neighbours of an occupied cell excluded, one cell per step
  (``run_episode``). With ``--mode stack`` the same map in the continuous world (the shipped
  ``paper_sim`` scenario).
* the settings: Table 1's three groups, (alpha, beta, omega, delta, zeta) = (4, 1.8, 1, 1, 0),
  (4, 1.8, 1, 0.7, 0.3), (4, 2, 3, 0.7, 0.3); alpha, beta, omega weigh the sub-goal cost (Eq. 4:
  ``subgoal.*``), delta and zeta the ants' score (Eq. 14: ``improved_aco.*``); the sub-goal's ds is
  the paper's Euclidean one (``subgoal.distance=euclidean``). ``--distance map`` runs the same
  tables with antnav's default, ds from the map memory's goal-distance field (docs/mapper.md).
* the runs: the improved ACO with each group (Table 2), and Table 3's other planners
  (conventional ACO, APF, BFO, and A* as a reference) with group 2.

``results.json``, ``report.md`` and the figures are the benchmark's own (``antnav bench report``
writes them again); the report gains the section of ``paper_markdown``: Table 2 and Table 3 with
the paper's numbers beside ours, and one line per claim of the paper saying whether it holds
here. Fig. 3 (ACO convergence) is the report's ``convergence.png``; Fig. 5a/5b its trajectory
and distance-to-goal figures.
"""
from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace

import numpy as np

from antnav.bench.cases import Case, GridCase, scenario_case
from antnav.bench.records import pooled_convergence
from antnav.bench.settings import Setting, Variant
from antnav.gridworld.episode import PAPER40_CELL_SIZE, PAPER40_GOAL, PAPER40_MAP, PAPER40_START

# Table 1: group -> (alpha, beta, omega, delta, zeta)
GROUPS = {
    "group 1": (4.0, 1.8, 1.0, 1.0, 0.0),
    "group 2": (4.0, 1.8, 1.0, 0.7, 0.3),
    "group 3": (4.0, 2.0, 3.0, 0.7, 0.3),
}
TABLE3_GROUP = "group 2"
# Table 3 rows: label -> registry name (the paper's four methods, and A* as a reference)
PLANNERS = {
    "improved ACO (proposed)": "improved_aco",
    "conventional ACO": "aco",
    "APF": "apf",
    "BFO": "bfo",
    "A* (not in the paper)": "astar",
}
PAPER_METHODS = ("improved_aco", "aco", "apf", "bfo")

# The paper's numbers (multi-constraints-obstacle-avoidance.tex). Table 2, simulation, 10 runs
# per group: (best, worst, average) of the path length (m) and of the corners.
PAPER_TABLE2 = {
    "group 1": {"length_m": (78.84, 88.68, 81.2), "corners": (28, 35, 35)},
    "group 2": {"length_m": (73.8, 79.25, 75.8), "corners": (22, 27, 25)},
    "group 3": {"length_m": (85.14, 98.91, 89.84), "corners": (29, 51, 41)},
}
# Table 3, the real corridor experiment 1 (five runs at 0.2 m/s): optimal (best) and average
# path length (m) and average time (s).
PAPER_TABLE3 = {
    "improved_aco": (15.5, 16.2, 81.0),
    "aco": (16.0, 17.06, 85.3),
    "apf": (18.2, 18.5, 92.5),
    "bfo": (16.6, 17.6, 88.0),
}
CASE_ID = "paper40"


def group_variant(group: str) -> Variant:
    alpha, beta, omega, delta, zeta = GROUPS[group]
    values = (("subgoal", "alpha", alpha), ("subgoal", "beta", beta), ("subgoal", "omega", omega),
              ("improved_aco", "delta", delta), ("improved_aco", "zeta", zeta))
    settings = tuple(Setting(st, p, v, f"{st}.{p}={v:g}") for st, p, v in values)
    # the paper's ds; a --set subgoal.distance=... of the run replaces it (antnav paper --distance)
    return Variant(group, settings + (Setting("subgoal", "distance", "euclidean", "subgoal.distance=euclidean"),))


def preset(mode: str = "gridworld") -> tuple[list[Case], list[tuple[str, Variant]]]:
    """The paper's case and its (planner, setting) pairs; see the module docstring."""
    if mode == "gridworld":
        grid = GridCase(map_path=str(PAPER40_MAP), start=PAPER40_START, goal=PAPER40_GOAL,
                        cell_size=PAPER40_CELL_SIZE,
                        episode={"lidar_radius": 4, "cell_size": PAPER40_CELL_SIZE, "expansion_cells": 1,
                                 "expansion_metric": "chebyshev"})
        case = Case(id=CASE_ID, group=CASE_ID, source={"preset": "paper"}, grid=grid, default_mode="gridworld")
    else:
        case = replace(scenario_case("paper_sim"), id=CASE_ID, group=CASE_ID, source={"preset": "paper"})
    pairs = [("improved_aco", group_variant(g)) for g in GROUPS]
    pairs += [(name, group_variant(TABLE3_GROUP)) for name in PLANNERS.values() if name != "improved_aco"]
    return [case], pairs


# --------------------------------------------------------------------------- tables and claims


def _runs(doc: dict, planner: str, group: str) -> list[dict]:
    return [r for r in doc["runs"] if r["planner"] == planner and r["variant"] == group]


def _stats(values) -> dict:
    values = [v for v in values if v is not None]
    if not values:
        return {"best": None, "worst": None, "average": None}
    return {"best": float(min(values)), "worst": float(max(values)), "average": float(np.mean(values))}


def table2(doc: dict) -> dict:
    out = {}
    for group, values in GROUPS.items():
        runs = _runs(doc, "improved_aco", group)
        reached = [r for r in runs if r["reached"]]
        out[group] = {"params": dict(zip(("alpha", "beta", "omega", "delta", "zeta"), values)),
                      "runs": len(runs), "reached": len(reached),
                      "length_m": _stats([r["path_length_m"] for r in reached]),
                      "corners": _stats([r["corners"] for r in reached]),
                      "paper": PAPER_TABLE2[group]}
    return out


def table3(doc: dict) -> dict:
    out = {}
    for label, name in PLANNERS.items():
        runs = _runs(doc, name, TABLE3_GROUP)
        reached = [r for r in runs if r["reached"]]
        lengths = [r["path_length_m"] for r in reached]
        plans = [t for r in runs for t in r.get("plan_ms") or []]
        times = [r["time_s"] for r in reached if r.get("time_s") is not None]
        conv = pooled_convergence([r.get("convergence") for r in runs])
        out[label] = {
            "planner": name, "runs": len(runs), "reached": len(reached),
            "success_rate": len(reached) / len(runs) if runs else None,
            "best_length_m": min(lengths) if lengths else None,
            "average_length_m": float(np.mean(lengths)) if lengths else None,
            "average_corners": float(np.mean([r["corners"] for r in reached])) if reached else None,
            "average_steps": float(np.mean([r["steps"] for r in reached])) if reached else None,
            "average_time_s": float(np.mean(times)) if times else None,
            "plan_ms_per_step": float(np.mean(plans)) if plans else None,
            "iterations_to_best": conv["iterations_to_best"] if conv else None,
            "full_map_optimum_m": runs[0]["optimal_length_m"] if runs else None,
            "failures": sorted({f"{r['reason']}: {r['detail']}" for r in runs if not r["reached"]}),
            "paper": dict(zip(("best_length_m", "average_length_m", "average_time_s"), PAPER_TABLE3[name]))
            if name in PAPER_TABLE3 else None,
        }
    return out


def _by_name(t3: dict) -> dict:
    return {row["planner"]: row for row in t3.values()}


def _least(rows: dict, key: str, who: str, among) -> tuple[bool | None, str]:
    """Whether ``who`` has the smallest ``key`` among ``among`` (planners without a value left out)."""
    values = {p: rows[p][key] for p in among if p in rows and rows[p][key] is not None}
    if who not in values or len(values) < 2:
        return None, "not measured"
    text = ", ".join(f"{p} {v:.2f}" for p, v in sorted(values.items(), key=lambda kv: kv[1]))
    return all(values[who] < v for p, v in values.items() if p != who), text


def claims(doc: dict) -> list[dict]:
    """One entry per claim of the paper: the claim, whether it holds here, our figures."""
    t2, rows = table2(doc), _by_name(table3(doc))
    out = []

    def add(claim, holds, ours):
        out.append({"claim": claim, "holds": holds, "ours": ours})

    g = {k: {"length": v["length_m"]["average"], "corners": v["corners"]["average"], "reached": v["reached"]}
         for k, v in t2.items()}
    group_rows = {k: {"length": v["length"], "corners": v["corners"]} for k, v in g.items()}
    holds, text = _least(group_rows, "length", "group 2", GROUPS)
    add("Table 2: group 2 gives the shortest average path of the three groups (paper 75.8 m; 81.2, 89.84)",
        holds, "average length (m): " + text)
    holds, text = _least(group_rows, "corners", "group 2", ("group 1", "group 2"))
    add("Table 2: the turn factor (group 2) leaves fewer corners than group 1 (paper 25 against 35)",
        holds, "average corners: " + text)
    g3 = g["group 3"]
    others = [v for k, v in g.items() if k != "group 3" and v["length"] is not None]
    if g3["length"] is None:
        holds3, text3 = (False if others else None), f"group 3 reached {g3['reached']} runs"
    elif not others:
        holds3, text3 = None, "not measured"
    else:
        holds3 = all(g3["length"] > o["length"] and g3["corners"] > o["corners"] for o in others)
        text3 = (f"group 3: {g3['length']:.2f} m, {g3['corners']:.1f} corners, reached {g3['reached']}; others: "
                 + "; ".join(f"{o['length']:.2f} m, {o['corners']:.1f} corners, reached {o['reached']}"
                             for o in others))
    add("Table 2: too large an azimuth weight (group 3) hurts: the longest paths and the most corners "
        "(paper 89.84 m, 41 corners)", holds3, text3)
    for key, what, paper in (("best_length_m", "the shortest best path", "15.5 m; 16, 18.2, 16.6"),
                             ("average_length_m", "the shortest average path", "16.2 m; 17.06, 18.5, 17.6")):
        holds, text = _least(rows, key, "improved_aco", PAPER_METHODS)
        add(f"Table 3: the proposed method has {what} of the four methods (paper {paper})", holds, text)
    time_key = "average_steps" if "gridworld" in doc.get("modes", []) else "average_time_s"
    holds, text = _least(rows, time_key, "improved_aco", PAPER_METHODS)
    add("Table 3: the proposed method takes the least time (paper 81 s; 85.3, 92.5, 88); here "
        + ("the fewest steps (the grid world has no clock)" if time_key == "average_steps" else "simulated time"),
        holds, text)
    holds, text = _least(rows, "average_corners", "improved_aco", ("improved_aco", "apf", "bfo"))
    add("Fig. 5a: the proposed method's path fluctuates less (fewer corners) than APF's and BFO's", holds,
        "average corners: " + text)
    holds, text = _least(rows, "iterations_to_best", "improved_aco", ("improved_aco", "aco"))
    add("Fig. 3: the improved ACO converges faster than the conventional ACO (its final best comes in fewer "
        "iterations)", holds, "mean iteration of each plan's final best: " + text)
    ours = rows.get("improved_aco", {})
    rate = ours.get("success_rate")
    add("Section 4.1: the method is globally convergent: the robot reaches the goal in every run",
        None if rate is None else rate == 1.0,
        "not measured" if rate is None else f"{ours['reached']} of {ours['runs']} runs reached the goal")
    return out


def _f(value, digits: int = 2) -> str:
    if value is None:
        return "-"
    return f"{value:.{digits}f}" if isinstance(value, float) else str(value)


def paper_markdown(doc: dict) -> str:
    t2, t3 = table2(doc), table3(doc)
    steps = "gridworld" in doc.get("modes", [])
    lines = ["## The paper's tables beside ours", "",
             "Table 2: improved ACO with Table 1's groups; best / worst / average over the runs that reached the goal "
             "(ours | paper).", "",
             "| | " + " | ".join(f"{g} length (m) | {g} corners" for g in t2) + " |",
             "|---" * (1 + 2 * len(t2)) + "|"]
    for i, (key, label) in enumerate((("best", "Best"), ("worst", "Worst"), ("average", "Average"))):
        cells = []
        for row in t2.values():
            cells += [f"{_f(row['length_m'][key])} \\| {row['paper']['length_m'][i]:g}",
                      f"{_f(row['corners'][key], 1 if key == 'average' else 0)} \\| {row['paper']['corners'][i]:g}"]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines.append("| Reached | " + " | ".join(f"{row['reached']}/{row['runs']} | " for row in t2.values()) + "|")
    lines += ["", "(alpha, beta, omega, delta, zeta): "
              + "; ".join(f"{g} ({', '.join(f'{v:g}' for v in row['params'].values())})" for g, row in t2.items()), ""]
    time_head = "Steps" if steps else "Time (s)"
    lines += ["Table 3: the planners behind the same sub-goal selection (group 2) (ours | paper).", "",
              f"| Algorithm | Success | Best length (m) | Average length (m) | {time_head} \\| paper time (s) "
              "| Corners | Plan ms/step | Full-map optimum (m) |",
              "|---|---|---|---|---|---|---|---|"]
    for label, row in t3.items():
        p = row["paper"] or {}
        ours_time = row["average_steps"] if steps else row["average_time_s"]
        lines.append(
            f"| {label} | {_f(None if row['success_rate'] is None else 100 * row['success_rate'], 0)}% "
            f"| {_f(row['best_length_m'])} \\| {_f(p.get('best_length_m'))} "
            f"| {_f(row['average_length_m'])} \\| {_f(p.get('average_length_m'))} "
            f"| {_f(ours_time, 1)} \\| {_f(p.get('average_time_s'), 1)} | {_f(row['average_corners'], 1)} "
            f"| {_f(row['plan_ms_per_step'], 3)} | {_f(row['full_map_optimum_m'])} |")
    lines += ["", "The paper's Table 3 comes from its real corridor experiment (five runs at 0.2 m/s), "
              "ours from the paper's simulation map, so the lengths are on another scale; the claims "
              "compare rankings.", "", "Claims of the paper, here:", ""]
    for c in claims(doc):
        verdict = {True: "holds", False: "does not hold", None: "not measured"}[c["holds"]]
        lines.append(f"- {verdict}: {c['claim']}. Ours: {c['ours']}.")
    return "\n".join(lines)


def paper_doc(doc: dict) -> dict:
    return {"command": doc.get("command"), "modes": doc.get("modes"), "seeds": doc.get("seeds"),
            "table2": table2(doc), "table3": table3(doc), "claims": claims(doc)}


def main(argv: list[str] | None = None) -> int:
    from antnav.bench.results import load_results
    from antnav.bench.run import build_parser as bench_parser
    from antnav.bench.run import execute_plan

    ap = argparse.ArgumentParser(prog="antnav paper", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="paper_results", help="output folder (default: paper_results)")
    ap.add_argument("--runs", type=int, default=10, help="runs per configuration, seeds 0..runs-1")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    ap.add_argument("--mode", choices=("gridworld", "stack", "distributed"), default="gridworld")
    ap.add_argument("--distance", choices=("euclidean", "map"), default="euclidean",
                    help="the sub-goal's ds: the paper's euclidean (default) or antnav's map")
    ap.add_argument("--json", action="store_true", help="print the tables and claims as one JSON document")
    args = ap.parse_args(argv)
    if args.runs < 1 or args.jobs < 1:
        print("antnav paper: --runs and --jobs must be >= 1", file=sys.stderr)
        return 2
    bench_argv = ["--preset", "paper", "--seeds", str(args.runs), "--mode", args.mode, "--out", args.out,
                  "--jobs", str(args.jobs), "--set", f"subgoal.distance={args.distance}"]
    code, out = execute_plan(bench_parser().parse_args(bench_argv), bench_argv)
    if code not in (0, 1):
        return code
    doc = load_results(out)
    print(json.dumps(paper_doc(doc), indent=2) if args.json else paper_markdown(doc))
    return code


if __name__ == "__main__":
    raise SystemExit(main())
