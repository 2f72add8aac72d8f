"""The Moving AI table: does antnav reach the goal wherever it can, and at what length?

Every map of a folder of Moving AI files (``*.map`` with its ``.scen``), 20 scenarios each
spread evenly over the ``.scen`` problems whose optimum is at least 10, run through the
grid-world runner (``antnav.gridworld.episode.run_episode``) with one cell of 1 m, the robot a
point (no expansion), a sensing radius of 4 cells and a step cap of 4 times the optimum, by
three variants:

* ``map``: antnav's defaults (improved ACO, the sub-goal with ``distance: map``);
* ``euclidean``: the same with the paper's ``distance: euclidean``;
* ``freespace``: the reference, the freespace-assumption replanning planner (D* Lite's moves,
  ``antnav.services.planner.freespace``) on the same memory, without sub-goals.

Per map and variant: episodes reached, collisions, mean executed length and corners over the
reached episodes, and on the episodes both a variant and the reference reached, the ratio of the
variant's mean length to the reference's and to the ``.scen`` optimum. The "all maps" row pools
every episode (so a ratio there is the ratio of the means over all of them). Seeds: the index of
the problem in its ``.scen`` file.

    antnav bench map --movingai [--data DIR] [--maps NAME ...] [--count 20] [--json]
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from antnav.gridworld.episode import EpisodeParams, EpisodeResult, load_occupancy, run_episode
from antnav.services.planner.registry import make_planner
from antnav.services.sim.movingai import read_scen
from antnav.services.subgoal.cost import SubgoalParams

# variant -> (planner name, sub-goal parameters)
VARIANTS: dict[str, tuple[str, dict]] = {
    "map": ("improved_aco", {}),
    "euclidean": ("improved_aco", {"distance": "euclidean"}),
    "freespace": ("freespace", {}),
}
REFERENCE = "freespace"
COUNT = 20
MIN_OPTIMUM = 10.0
STEP_CAP = 4.0
SENSING_RADIUS = 4


@dataclass(frozen=True)
class Problem:
    """One ``.scen`` problem in map cells (row 0 at the bottom, as ``load_occupancy`` flips)."""

    entry: int  # index among the .scen file's problems
    start: tuple[int, int]
    goal: tuple[int, int]
    optimum: float


def scen_for(map_path: Path) -> Path | None:
    """The ``.scen`` file of a map: ``NAME.map.scen`` or ``NAME-random-1.scen`` beside it."""
    for candidate in (map_path.with_name(map_path.name + ".scen"),
                      map_path.with_name(map_path.stem + "-random-1.scen")):
        if candidate.is_file():
            return candidate
    return None


def problems(map_path: Path, count: int = COUNT, min_optimum: float = MIN_OPTIMUM) -> list[Problem]:
    """``count`` problems spread evenly over the ``.scen`` problems with an optimum >= min_optimum."""
    scen = scen_for(map_path)
    if scen is None:
        raise FileNotFoundError(f"{map_path}: no .scen file beside it")
    height = load_occupancy(map_path).shape[0]
    entries = [(i, e) for i, e in enumerate(read_scen(scen)) if e.optimal_length >= min_optimum]
    if not entries:
        return []
    picks = np.unique(np.linspace(0, len(entries) - 1, min(count, len(entries))).round().astype(int))
    return [Problem(entry=i, start=(height - 1 - e.start_y, e.start_x), goal=(height - 1 - e.goal_y, e.goal_x),
                    optimum=float(e.optimal_length)) for i, e in (entries[k] for k in picks)]


def episode_params(problem: Problem) -> EpisodeParams:
    return EpisodeParams(lidar_radius=SENSING_RADIUS, cell_size=1.0, expansion_cells=0,
                         max_steps=int(math.ceil(STEP_CAP * problem.optimum)))


def run_problem(occupancy: np.ndarray, problem: Problem, variant: str) -> EpisodeResult:
    name, subgoal = VARIANTS[variant]
    return run_episode(occupancy, problem.start, problem.goal, make_planner(name), SubgoalParams(**subgoal),
                       seed=problem.entry, params=episode_params(problem))


def record(problem: Problem, result: EpisodeResult) -> dict:
    return {"entry": problem.entry, "optimum": problem.optimum, "reached": bool(result.reached),
            "reason": result.reason, "collision": result.reason == "collision",
            "length": float(result.length_cells), "corners": int(result.corners), "steps": int(result.steps)}


def run_maps(map_paths: list[Path], variants=tuple(VARIANTS), count: int = COUNT, progress=None) -> dict:
    """{map name: {variant: [episode records]}} for every map."""
    out: dict[str, dict[str, list[dict]]] = {}
    for path in map_paths:
        occ = load_occupancy(path)
        todo = problems(path, count)
        out[path.stem] = {}
        for variant in variants:
            out[path.stem][variant] = [record(p, run_problem(occ, p, variant)) for p in todo]
            if progress:
                rows = out[path.stem][variant]
                progress(f"{path.stem}: {variant} reached {sum(r['reached'] for r in rows)}/{len(rows)}")
    return out


def summarise(records: list[dict], reference: list[dict] | None) -> dict:
    """Figures of one variant on one map (or pooled), ratios against ``reference`` (same problems)."""
    reached = [r for r in records if r["reached"]]
    row = {
        "episodes": len(records),
        "reached": len(reached),
        "collisions": sum(r["collision"] for r in records),
        "mean_length": float(np.mean([r["length"] for r in reached])) if reached else None,
        "mean_corners": float(np.mean([r["corners"] for r in reached])) if reached else None,
    }
    both = [(r, ref) for r, ref in zip(records, reference or records) if r["reached"] and ref["reached"]]
    if both:
        row["vs_reference"] = float(sum(r["length"] for r, _ in both) / sum(ref["length"] for _, ref in both))
        row["corners_vs_reference"] = float(sum(r["corners"] for r, _ in both)
                                            / max(1, sum(ref["corners"] for _, ref in both)))
    mine = [r for r in reached]
    if mine:
        row["vs_optimum"] = float(sum(r["length"] for r in mine) / sum(r["optimum"] for r in mine))
    return row


def table(runs: dict) -> dict:
    """The acceptance table: per map and pooled over all maps, every variant's ``summarise``."""
    out: dict[str, dict] = {}
    pooled: dict[str, list] = {}
    for name, by_variant in runs.items():
        ref = by_variant.get(REFERENCE)
        out[name] = {v: summarise(recs, ref) for v, recs in by_variant.items()}
        for v, recs in by_variant.items():
            pooled.setdefault(v, []).extend(recs)
    ref = pooled.get(REFERENCE)
    out["all maps"] = {v: summarise(recs, ref) for v, recs in pooled.items()}
    return out


def render(tab: dict) -> str:
    def f(v, nd=2):
        return "-" if v is None else f"{v:.{nd}f}"

    variants = list(next(iter(tab.values())))
    head = "| map | " + " | ".join(
        f"{v} reached | {v} coll. | {v} length | {v} / ref | {v} / opt | {v} corners" for v in variants) + " |"
    lines = [head, "|" + " --- |" * (1 + 6 * len(variants))]
    for name, row in tab.items():
        cells = []
        for v in variants:
            s = row[v]
            cells += [f"{s['reached']}/{s['episodes']}", str(s["collisions"]), f(s["mean_length"]),
                      f(s.get("vs_reference"), 3), f(s.get("vs_optimum")), f(s["mean_corners"])]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def default_maps(data_dir: Path) -> list[Path]:
    """Every ``*.map`` in ``data_dir`` that has a ``.scen`` beside it, sorted by name."""
    return sorted(p for p in Path(data_dir).glob("*.map") if scen_for(p) is not None)
