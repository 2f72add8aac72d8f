"""``antnav bench report DIR``: ``report.md`` and the figures, made from ``DIR/results.json`` alone.

``antnav bench run`` calls it when its runs end (or are interrupted); calling it again on the
same folder writes the same report. Tables: per map or scenario and per planner (and setting),
the success rate, the driven length over the optimum (mean, median, worst, over the runs that
reached the goal), corners, planning time p50 / p99 (pooled over every plan of those runs) and
the smallest clearance; a headline table per mode over all cases; every failed run with its
reason and the command that replays it alone. Figures (PNG, beside the report): trajectories on
one case per map or scenario, distance to the goal over time, success and length ratio as bars,
the ACO's best score over its iterations, and small pictures of the failures.
"""
from __future__ import annotations

import argparse
import math
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from .records import percentile, pooled_convergence
from .results import ResultsError, load_results
from .settings import slug
from .stall import DEFAULT_PROGRESS_M

REPORT = "report.md"
MAX_FAILURE_PICTURES = 24


# --------------------------------------------------------------------------- tables


def _series(doc: dict, runs: list[dict]) -> list[tuple[str, str]]:
    """(planner, variant) in the order of the header, then any others found in the runs."""
    order = [(p, v["label"]) for v in doc.get("variants", []) for p in doc.get("planners", [])]
    seen = {(r["planner"], r["variant"]) for r in runs}
    return [s for s in order if s in seen] + sorted(seen - set(order))


def _groups(runs: list[dict]) -> dict[tuple[str, str], list[dict]]:
    out: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for r in sorted(runs, key=lambda r: r.get("index", 0)):
        out[(r["mode"], r["group"])].append(r)
    return out


def stats(runs: list[dict]) -> dict:
    """The figures of one table row."""
    reached = [r for r in runs if r["reached"]]
    ratios = [r["length_ratio"] for r in reached if r.get("length_ratio") is not None]
    plan = [t for r in runs for t in (r.get("plan_ms") or [])]
    corners = [r["corners"] for r in reached if r.get("corners") is not None]
    clear = [r["min_clearance_m"] for r in runs if r.get("min_clearance_m") is not None]
    times = [r["time_s"] for r in reached if r.get("time_s") is not None]
    return {
        "runs": len(runs), "reached": len(reached), "success": len(reached) / len(runs) if runs else None,
        "ratio_mean": float(np.mean(ratios)) if ratios else None,
        "ratio_median": float(np.median(ratios)) if ratios else None,
        "ratio_worst": float(np.max(ratios)) if ratios else None,
        "corners": float(np.mean(corners)) if corners else None,
        "steps": float(np.mean([r["steps"] for r in reached])) if reached else None,
        "time_s": float(np.mean(times)) if times else None,
        "plan_p50": percentile(plan, 50), "plan_p99": percentile(plan, 99),
        "clearance": float(np.min(clear)) if clear else None,
        "collisions": sum(int(r.get("collisions") or 0) for r in runs),
    }


def _f(value, digits: int = 2, unit: str = "") -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return f"{value:.{digits}f}{unit}"


HEAD = ("| planner | setting | runs | reached | success | length / optimum: mean | median | worst "
        "| corners | plan ms p50 | p99 | min clearance m |\n|---|---|---|---|---|---|---|---|---|---|---|---|")


def _row(planner: str, variant: str, s: dict) -> str:
    return (f"| {planner} | {variant} | {s['runs']} | {s['reached']} | {_f(100 * s['success'], 0, '%')} | "
            f"{_f(s['ratio_mean'], 3)} | {_f(s['ratio_median'], 3)} | {_f(s['ratio_worst'], 3)} | "
            f"{_f(s['corners'], 1)} | {_f(s['plan_p50'], 3)} | {_f(s['plan_p99'], 3)} | {_f(s['clearance'], 3)} |")


def _table(doc: dict, runs: list[dict]) -> str:
    rows = [HEAD]
    for planner, variant in _series(doc, runs):
        mine = [r for r in runs if r["planner"] == planner and r["variant"] == variant]
        rows.append(_row(planner, variant, stats(mine)))
    return "\n".join(rows)


def _cell(text) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def failures_table(runs: list[dict]) -> str:
    rows = ["| case | mode | planner | setting | seed | reason | detail | replay alone |",
            "|---|---|---|---|---|---|---|---|"]
    for r in runs:
        if not r["reached"]:
            detail = str(r.get("detail") or "")
            detail = detail if len(detail) <= 160 else detail[:157] + "..."
            rows.append(f"| {_cell(r['case'])} | {r['mode']} | {r['planner']} | {_cell(r['variant'])} | {r['seed']} "
                        f"| {r['reason']} | {_cell(detail)} | `{r['command']}` |")
    return "\n".join(rows)


def report_markdown(doc: dict, figures: list[tuple[str, str]]) -> str:
    runs = doc["runs"]
    reached = sum(bool(r["reached"]) for r in runs)
    load0 = doc.get("host", {}).get("load_average_at_start")
    load1 = doc.get("load_average_at_end")
    lines = ["# Benchmark report", "", f"Command: `{doc.get('command', '?')}`", ""]
    done = f"{len(runs)} of {doc.get('planned_runs', len(runs))} planned"
    if doc.get("interrupted"):
        done += " (interrupted: these are the runs that finished)"
    lines += [f"- runs: {done}; modes: {', '.join(doc.get('modes', []))}; seeds: "
              f"{', '.join(str(s) for s in doc.get('seeds', []))}; jobs: {doc.get('jobs', 1)}",
              f"- wall time: {_f(doc.get('wall_s'), 1, ' s')}; load average (1, 5, 15 min) at start "
              f"{'/'.join(_f(v, 2) for v in load0) if load0 else '-'}, at end "
              f"{'/'.join(_f(v, 2) for v in load1) if load1 else '-'} on {doc.get('host', {}).get('cpus', '?')} CPUs"]
    cpu = [r["cpu_s"] for r in runs if r.get("cpu_s") is not None]
    if cpu:
        lines.append(f"- CPU time of the runs: {sum(cpu):.1f} s in all, {sum(cpu) / len(cpu):.2f} s per run on "
                     f"average (the workers' own time, which other load on the machine does not add to)")
    for note in doc.get("skipped") or []:
        lines.append(f"- skipped: {note} (docs/benchmarks.md, Moving AI rows)")
    if doc.get("stall_s") is not None:
        lines.append("- end-of-run rule (stack mode): " + (
            f"a run ends with reason `stalled` (not reached) after {doc['stall_s']:g} s of simulated time in which "
            f"the robot came no {DEFAULT_PROGRESS_M:g} m closer to the goal than its best (`--stall`)"
            if doc["stall_s"] else "off (`--stall 0`): runs end at the goal, a collision or the time limit"))
    if doc.get("common_settings"):
        lines.append("- set for every run: " + ", ".join(f"`{k}={v}`" for k, v in doc["common_settings"].items()))
    lines += ["", f"**Reached: {reached} of {len(runs)} runs.**", ""]
    groups = _groups(runs)
    for mode in dict.fromkeys(m for m, _g in groups):
        mine = [r for r in runs if r["mode"] == mode]
        lines += [f"## All {mode} runs, per planner", "", _table(doc, mine), ""]
    for (mode, group), mine in groups.items():
        cases = list(dict.fromkeys(r["case"] for r in mine))
        seeds = sorted({r["seed"] for r in mine})
        lines += [f"## {group} ({mode}: {len(cases)} case{'s' * (len(cases) != 1)} x {len(seeds)} "
                  f"seed{'s' * (len(seeds) != 1)})", "", _table(doc, mine), ""]
    failed = [r for r in runs if not r["reached"]]
    lines += [f"## Failures ({len(failed)} of {len(runs)} runs)", ""]
    lines += [failures_table(runs) if failed else "None.", ""]
    if figures:
        lines += ["## Figures", ""] + [f"- {title}: ![{title}]({name})" for name, title in figures] + [""]
    if doc.get("preset") == "paper":
        from antnav.gridworld.paper import paper_markdown

        lines += [paper_markdown(doc), ""]
    lines += [
        "## Columns", "",
        "- success: share of the runs that reached the goal (`reached` records).",
        "- length / optimum: driven length over the optimum of the case, runs that reached the goal only "
        "(Moving AI: the `.scen` optimum times the cell size; grid maps: the full-map A* optimum with the "
        "runs' expansion; scenarios: the shortest way of the robot's disc around the static obstacles, to "
        "the goal's tolerance; docs/benchmarks.md).",
        "- corners: mean over the runs that reached the goal; plan ms: every plan() call of the runs, pooled; "
        "min clearance: the smallest gap to an obstacle over the runs.",
    ]
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- figures


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def draw_case(ax, pic: dict) -> None:
    """The map of a case (grid cells, shapes, moving obstacles' paths), its start and goal."""
    from matplotlib.patches import Circle as CirclePatch

    grid = pic.get("grid")
    if grid:
        rows, s = grid["rows"], grid["cell_size"]
        blocked = np.array([[ch != "." for ch in row] for row in rows], dtype=float)[::-1]
        h, w = blocked.shape
        ax.imshow(blocked, origin="lower", cmap="Greys", vmin=0.0, vmax=1.0, interpolation="nearest",
                  extent=(-0.5 * s, (w - 0.5) * s, -0.5 * s, (h - 0.5) * s))
    for poly in pic.get("polygons", []):
        ax.fill(*zip(*poly), color="0.25")
    for cx, cy, r in pic.get("circles", []):
        ax.add_patch(CirclePatch((cx, cy), r, color="0.25"))
    for path in pic.get("movers", []):
        p = np.asarray(path, dtype=float).reshape(-1, 2)
        ax.plot(p[:, 0], p[:, 1], "o--" if len(p) > 1 else "o", color="tab:orange", ms=3, lw=0.8, alpha=0.7)
    ax.plot(*pic["start"], "o", color="tab:green", ms=7)
    ax.plot(*pic["goal"], "*", color="tab:red", ms=12)
    ax.set_aspect("equal")


def _trajectory(run: dict) -> np.ndarray:
    return np.asarray(run.get("trajectory") or [], dtype=float).reshape(-1, 3)


def _shown_runs(doc: dict, mine: list[dict]) -> tuple[str, int, list[dict]]:
    """The first case of a group and its lowest seed: one run per planner and setting."""
    case = mine[0]["case"]
    seed = min(r["seed"] for r in mine if r["case"] == case)
    shown = [r for r in mine if r["case"] == case and r["seed"] == seed]
    order = {s: i for i, s in enumerate(_series(doc, mine))}
    return case, seed, sorted(shown, key=lambda r: order.get((r["planner"], r["variant"]), 0))


def _label(run: dict, doc: dict) -> str:
    several = len(doc.get("variants", [])) > 1
    return run["planner"] + (f" [{run['variant']}]" if several else "")


def figure_trajectories(plt, doc, mode, group, mine, path: Path) -> str:
    case, seed, shown = _shown_runs(doc, mine)
    fig, ax = plt.subplots(figsize=(7.5, 7))
    draw_case(ax, doc["cases"][case])
    for i, r in enumerate(shown):
        tr = _trajectory(r)
        if len(tr):  # thinner lines on top, so that planners that drove the same way all show
            ax.plot(tr[:, 1], tr[:, 2], "-", lw=max(0.8, 3.2 - 0.4 * i), alpha=0.85,
                    label=f"{_label(r, doc)} ({r['reason']})")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    title = f"Trajectories of every planner on {case}, seed {seed} ({mode})"
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return title


def figure_distance(plt, doc, mode, group, mine, path: Path) -> str:
    case, seed, shown = _shown_runs(doc, mine)
    goal = np.asarray(doc["cases"][case]["goal"], dtype=float)
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for r in shown:
        tr = _trajectory(r)
        if len(tr):
            ax.plot(tr[:, 0], np.hypot(tr[:, 1] - goal[0], tr[:, 2] - goal[1]), label=_label(r, doc))
    ax.set_xlabel("step" if mode == "gridworld" else "simulated time (s)")
    ax.set_ylabel("distance to the goal (m)")
    title = f"Distance to the goal over time on {case}, seed {seed} ({mode})"
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return title


def figure_bars(plt, doc, groups, path: Path) -> str:
    keys = list(groups)
    series = _series(doc, doc["runs"])
    width = 0.8 / max(len(series), 1)
    fig, (ax_s, ax_r) = plt.subplots(2, 1, figsize=(max(7.0, 1.2 * len(keys) * max(1, len(series)) / 3), 7.5))
    x = np.arange(len(keys))
    for i, (planner, variant) in enumerate(series):
        succ, ratio = [], []
        for key in keys:
            s = stats([r for r in groups[key] if r["planner"] == planner and r["variant"] == variant])
            succ.append(100 * s["success"] if s["success"] is not None else np.nan)
            ratio.append(s["ratio_mean"] if s["ratio_mean"] is not None else np.nan)
        label = planner + (f" [{variant}]" if len(doc.get("variants", [])) > 1 else "")
        ax_s.bar(x + (i - (len(series) - 1) / 2) * width, succ, width, label=label)
        ax_r.bar(x + (i - (len(series) - 1) / 2) * width, ratio, width, label=label)
    names = [f"{g}\n({m})" for m, g in keys]
    for ax in (ax_s, ax_r):
        ax.set_xticks(x, names, fontsize=7, rotation=30 if len(keys) > 4 else 0)
        ax.grid(True, axis="y", alpha=0.3)
    ax_s.set_ylabel("success (%)")
    ax_s.set_ylim(0, 125)
    ax_s.set_title("Success rate per planner: share of runs that reached the goal", fontsize=10)
    ax_r.set_ylabel("driven length / optimum")
    ax_r.axhline(1.0, color="0.4", lw=0.8, ls=":")
    ax_r.set_title("Mean driven length over the optimum, runs that reached the goal", fontsize=10)
    ax_s.legend(fontsize=7, ncol=min(len(series), 5), loc="upper center")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return "Success rate and length ratio per planner, by map or scenario"


def figure_convergence(plt, doc, path: Path) -> str | None:
    pooled = {}
    for planner, variant in _series(doc, doc["runs"]):
        c = pooled_convergence([r.get("convergence") for r in doc["runs"]
                                if r["planner"] == planner and r["variant"] == variant])
        if c is not None:
            pooled[(planner, variant)] = c
    if not pooled:
        return None
    fig, (ax_r, ax_f) = plt.subplots(1, 2, figsize=(12, 4.5))
    for (planner, variant), c in pooled.items():
        it = np.arange(1, c["iterations"] + 1)
        label = planner + (f" [{variant}]" if len(doc.get("variants", [])) > 1 else "")
        label += f" ({c['plans']} plans, final best at iteration {_f(c['iterations_to_best'], 1)} on average)"
        ax_r.plot(it, c["ratio"], "-", label=label)
        ax_f.plot(it, 100 * c["found_share"], "-", label=label)
    ax_r.set_xlabel("iteration")
    ax_r.set_ylabel("best score so far / the plan's final best")
    ax_r.set_title("Best ant score over the iterations, relative to each plan's final best (mean)", fontsize=9)
    ax_f.set_xlabel("iteration")
    ax_f.set_ylabel("plans with a path found (%)")
    ax_f.set_title("Share of plans in which an ant has reached the sub-goal", fontsize=9)
    ax_r.ticklabel_format(axis="y", useOffset=False)
    for ax in (ax_r, ax_f):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    title = "ACO convergence (the paper's Fig. 3): best score over the iterations of each plan"
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return title


def figure_failures(plt, doc, path: Path) -> str | None:
    failed = [r for r in doc["runs"] if not r["reached"]]
    if not failed:
        return None
    shown = failed[:MAX_FAILURE_PICTURES]
    cols = min(6, len(shown))
    rows = math.ceil(len(shown) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(2.6 * cols, 2.8 * rows), squeeze=False)
    for ax, r in zip(axes.flat, shown):
        draw_case(ax, doc["cases"][r["case"]])
        tr = _trajectory(r)
        if len(tr):
            ax.plot(tr[:, 1], tr[:, 2], "-", color="tab:blue", lw=1.2)
            ax.plot(tr[-1, 1], tr[-1, 2], "x", color="tab:blue", ms=7)
        ax.set_title(f"{r['planner']} {r['case']} s{r['seed']}\n{r['reason']}", fontsize=6.5)
        ax.set_xticks([])
        ax.set_yticks([])
    for ax in list(axes.flat)[len(shown):]:
        ax.axis("off")
    more = f" (the first {len(shown)} of {len(failed)})" if len(failed) > len(shown) else ""
    title = f"Failed runs{more}: trajectory (x: where it ended), start (green), goal (red)"
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return title


def draw_figures(doc: dict, folder: Path) -> list[tuple[str, str]]:
    """Every figure of the report; returns (file name, title) in report order."""
    if not doc["runs"]:
        return []
    plt = _plt()
    groups = _groups(doc["runs"])
    out = []
    for (mode, group), mine in groups.items():
        stem = slug(f"{group}-{mode}")
        out.append((f"trajectories-{stem}.png",
                    figure_trajectories(plt, doc, mode, group, mine, folder / f"trajectories-{stem}.png")))
        out.append((f"distance-{stem}.png",
                    figure_distance(plt, doc, mode, group, mine, folder / f"distance-{stem}.png")))
    out.append(("success_length.png", figure_bars(plt, doc, groups, folder / "success_length.png")))
    for name, fn in (("convergence.png", figure_convergence), ("failures.png", figure_failures)):
        title = fn(plt, doc, folder / name)
        if title:
            out.append((name, title))
    return out


def write_report(folder: str | Path) -> Path:
    folder = Path(folder)
    doc = load_results(folder)
    figures = draw_figures(doc, folder)
    path = folder / REPORT
    path.write_text(report_markdown(doc, figures), encoding="utf-8")
    return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="antnav bench report", description=__doc__.split("\n\n")[0])
    ap.add_argument("folder", help="the --out folder of an `antnav bench run`")
    args = ap.parse_args(argv)
    try:
        path = write_report(args.folder)
    except ResultsError as exc:
        print(f"antnav bench report: {exc}", file=sys.stderr)
        return 2
    print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
