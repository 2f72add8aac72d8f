"""``antnav bench run``: every planner on every map or scenario, side by side, one record per run.

    antnav bench run [--scenarios NAME...] [--movingai MAP SCEN [--count K | --rows R...] --cell M]
                     [--planners NAME...] [--seeds N | --seed S...] [--mode gridworld|stack|distributed]
                     [--set STAGE.PARAM=VALUE ...] [--compare A B] [--preset paper [--variant LABEL...]]
                     [--stall S] [--out DIR] [--jobs J]

Modes (each calls an existing runner): ``gridworld`` the paper's discrete world
(``antnav.gridworld.episode.run_episode``); ``stack`` the in-process lockstep stack
(``antnav.stack.inprocess.run_inprocess``: the real perception, sub-goal and planner stages in a
continuous world); ``distributed`` the same stack as processes over Zenoh in lockstep
(``antnav.stack.sim.run``, as ``antnav sim --lockstep``). The default is ``gridworld`` for Moving
AI rows and ``stack`` for scenarios. With no case named, every shipped scenario runs.
In ``stack`` mode a run whose robot makes no progress towards the goal for ``--stall`` seconds of
simulated time ends with reason ``stalled`` (``antnav.bench.stall``; 0 turns the rule off).

Writes ``DIR/results.json`` (and its append log ``results.jsonl``) as runs finish, then
``DIR/report.md`` and the figures (``antnav.bench.report``). Worker processes (``--jobs``) are
started with ``spawn``. Ctrl-C stops the runs in flight, keeps the finished ones, writes the
report and exits with 130. docs/benchmarks.md describes the records and the report.
"""
from __future__ import annotations

import argparse
import functools
import importlib
import math
import multiprocessing as mp
import os
import queue
import shlex
import signal
import sys
import tempfile
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import yaml

from antnav.services.planner.base import PlannerError
from antnav.services.planner import registry
from antnav.services.runtime.params import build_params
from antnav.services.sim.scenario import ScenarioError, list_scenarios

from . import records as rec
from .cases import Case, movingai_case, picture, scenario_case, select_rows
from .results import ResultsWriter
from .settings import (DEFAULT_VARIANT, MODES, Setting, SettingsError, Variant, apply_to_scenario, check,
                       compare_variants, parse_setting, planner_overrides, stage_values)
from .stall import DEFAULT_STALL_S, STALLED, StallWatch

PRESETS = {"paper": "antnav.gridworld.paper"}  # name -> module with preset(mode) -> (cases, pairs)
DEFAULT_OUT = "bench-results"


@dataclass(frozen=True)
class Task:
    index: int
    case: Case
    planner: str
    variant: Variant
    common: tuple[Setting, ...]
    seed: int
    mode: str
    optimal_length_m: float | None
    command: str
    stall_s: float = DEFAULT_STALL_S  # stack mode: the end-of-run rule's window (0: off)

    @property
    def settings(self) -> tuple[Setting, ...]:
        return self.common + self.variant.settings


# --------------------------------------------------------------------------- the three runners


@functools.lru_cache(maxsize=16)
def _occupancy(path: str) -> np.ndarray:
    from antnav.gridworld.episode import load_occupancy

    return load_occupancy(path)


def _episode_params(case: Case, settings):
    from antnav.gridworld.episode import EpisodeParams

    return build_params(EpisodeParams, {**case.grid.episode, **stage_values(settings, "episode")}, "episode")


def _episode_inputs(case: Case, planner: str, settings):
    from antnav.services.subgoal.cost import SubgoalParams

    return (registry.make_planner(planner, **planner_overrides(settings, planner)),
            build_params(SubgoalParams, stage_values(settings, "subgoal"), "subgoal"), _episode_params(case, settings))


def run_gridworld(task: Task) -> dict:
    from antnav.gridworld.episode import COLLISION, run_episode

    g = task.case.grid
    planner, subgoal, episode = _episode_inputs(task.case, task.planner, task.settings)
    occ = _occupancy(g.map_path)
    r = run_episode(occ, g.start, g.goal, planner, subgoal, task.seed, episode)
    s = episode.cell_size
    traj = r.trajectory
    return {
        "reached": bool(r.reached), "reason": r.reason, "detail": r.detail,
        "collisions": int(r.reason == COLLISION), "path_length_m": r.length_m, "corners": int(r.corners),
        "steps": int(r.steps), "time_s": None,
        "plan_ms": [round(t * 1e3, 4) for t in r.plan_times_s],
        "min_clearance_m": rec.grid_clearance(occ, traj) * s,
        "trajectory": rec.trajectory_rows(np.arange(len(traj)), traj[:, 1] * s, traj[:, 0] * s),
        "convergence": rec.convergence(r.plan_infos),
    }


def _scenario_for(task: Task):
    data = apply_to_scenario(task.case.scenario, task.planner, task.settings)
    return data, task.case.build_scenario(data)


def continuous_record(scenario, planner: str, states, paths, plan_infos, summary: dict,
                      stall: StallWatch | None = None) -> dict:
    """The record of a continuous run from its SimStates, Path messages and the run's summary
    (``stall``: the rule that ended it, when its reason is ``stalled``)."""
    from antnav.services.perception.params import PerceptionParams
    from antnav.services.sim.world import World
    from antnav.stack.profile import stack_params

    t = np.array([m.stamp / 1e9 for m in states])
    x = np.array([m.x for m in states])
    y = np.array([m.y for m in states])
    world = World(scenario, seed=0)
    clearance = min((world.clearance(float(a), float(b), float(c)) for a, b, c in zip(x, y, t)), default=None)
    perception = stack_params(scenario, planner, lockstep=True)["perception"]
    resolution = float(perception.get("resolution", PerceptionParams.__dataclass_fields__["resolution"].default))
    plans = [p for p in paths if p.status in rec.PLAN_STATUSES]
    reason = summary.get("reason", "unfinished")
    detail = {"reached": "goal reached", "collision": "touched an obstacle",
              "time_limit": f"goal not reached within the time limit ({scenario.time_limit_s:g} s)",
              STALLED: stall.detail() if stall is not None else "no progress towards the goal"}.get(reason, reason)
    failed = [p for p in plans if p.status != "ok"]
    if reason != "reached" and failed:
        detail += f"; {len(failed)} of {len(plans)} plans failed, last: {failed[-1].status}: {failed[-1].reason}"
    return {
        "reached": bool(summary.get("reached", False)), "reason": reason, "detail": detail,
        "collisions": int(summary.get("collisions", 0)), "path_length_m": float(summary.get("path_length_m", 0.0)),
        "corners": rec.polyline_corners(np.column_stack([x, y]), resolution), "steps": len(paths),
        "time_s": float(summary.get("sim_time_s", t[-1] if len(t) else 0.0)),
        "plan_ms": [round(p.plan_time_us / 1e3, 3) for p in plans],
        "min_clearance_m": clearance,
        "trajectory": rec.trajectory_rows(t, x, y),
        "convergence": rec.convergence(plan_infos) if plan_infos is not None else None,
    }


def run_stack(task: Task) -> dict:
    from antnav.stack.inprocess import run_inprocess

    _data, scenario = _scenario_for(task)
    stall = StallWatch(task.stall_s) if task.stall_s else None
    run = run_inprocess(scenario, planner=task.planner, seed=task.seed, stop=stall)
    return continuous_record(scenario, task.planner, run.states, run.outputs["path"], run.plan_infos, run.summary,
                             stall)


def _absolute_files(data: dict, base_dir: str | None) -> dict:
    """``data`` with the map's file names made absolute, so that the mapping can live in any folder."""
    out = dict(data)
    if isinstance(out.get("map"), dict):
        m = dict(out["map"])
        for key in ("movingai", "scen"):
            if key in m and not Path(m[key]).is_absolute():
                m[key] = str(Path(base_dir or ".") / m[key])
        out["map"] = m
    return out


def run_distributed(task: Task) -> dict:
    from antnav.services.sim.scenario import load_scenario
    from antnav.stack import sim
    from antnav.stack.summary import read_run

    data, _ = _scenario_for(task)
    robot = f"bench{task.index}"
    with tempfile.TemporaryDirectory(prefix="antnav-bench-") as work:
        path = Path(work) / "scenario.yaml"
        path.write_text(yaml.safe_dump(_absolute_files(data, task.case.base_dir), sort_keys=False))
        args = argparse.Namespace(scenario=str(path), planner=task.planner, lockstep=True, seed=task.seed,
                                  record=str(Path(work) / "run.mcap"), plot=None, robot=robot, port=0,
                                  log_dir=str(Path(work) / "logs"), wall_limit=None, quiet=True,
                                  emulate_devices=False)
        summary = sim.run(args)
        if summary.get("recording_error"):
            raise RuntimeError(f"the run's recording could not be read: {summary['recording_error']}")
        run = read_run(summary["recording"], robot)
        scenario = load_scenario(path)
        states = [m for _t, m in run["sim/state"]]
        paths = [m for _t, m in run["path"]]
        return continuous_record(scenario, task.planner, states, paths, None, summary)


RUNNERS = {"gridworld": run_gridworld, "stack": run_stack, "distributed": run_distributed}


def base_record(task: Task) -> dict:
    src = task.case.source
    return {
        "index": task.index, "case": task.case.id, "group": task.case.group,
        "scenario": src.get("scenario", task.case.id if "preset" in src else None),
        "map": Path(src["map"]).name if "map" in src else None,
        "scen": Path(src["scen"]).name if "scen" in src else None, "scen_row": src.get("row"),
        "mode": task.mode, "planner": task.planner, "variant": task.variant.label,
        "settings": {s.key: s.value for s in task.settings}, "seed": task.seed,
        "optimal_length_m": task.optimal_length_m, "command": task.command,
    }


def execute(task: Task) -> dict:
    """Run one task; a run that raises becomes a record with reason ``error`` (counted, not fatal)."""
    record = base_record(task)
    t0, cpu0 = time.perf_counter(), time.process_time()
    try:
        body = RUNNERS[task.mode](task)
    except Exception as exc:  # noqa: BLE001 - any failure of one run is that run's result
        if _interrupted:  # the stop surfaced as another error (inside a compiled kernel): no result
            raise KeyboardInterrupt from exc
        body = {"reached": False, "reason": "error", "detail": f"{type(exc).__name__}: {exc}", "collisions": 0,
                "path_length_m": None, "corners": None, "steps": 0, "time_s": None, "plan_ms": [],
                "min_clearance_m": None, "trajectory": [], "convergence": None}
    plan_ms = body.get("plan_ms") or []
    record.update(body)
    record["plan_ms_p50"] = rec.percentile(plan_ms, 50)
    record["plan_ms_p99"] = rec.percentile(plan_ms, 99)
    opt, length = task.optimal_length_m, record.get("path_length_m")
    record["length_ratio"] = length / opt if record["reached"] and opt and length is not None else None
    record["wall_s"] = round(time.perf_counter() - t0, 3)
    record["cpu_s"] = round(time.process_time() - cpu0, 3)  # this process's CPU: what the run costs on a shared machine
    return record


# --------------------------------------------------------------------------- workers


_interrupted = False  # set by _stop_once in the process that runs the tasks


def _stop_once(_signum, _frame):
    """SIGINT where runs execute: stop the run in flight (its context managers clean up), ignore
    any repeat. Raised while a numba kernel runs, the KeyboardInterrupt comes out of the kernel
    as a SystemError ("returned a result with an exception set"); the flag tells execute() that
    the run was stopped, so that it is neither recorded as an error nor followed by the next."""
    global _interrupted
    _interrupted = True
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    raise KeyboardInterrupt


def _worker(tasks, results, parent: int) -> None:
    signal.signal(signal.SIGINT, _stop_once)
    try:
        while os.getppid() == parent:  # a parent killed outright leaves no one to report to: stop
            try:
                task = tasks.get(timeout=1.0)
            except queue.Empty:
                continue
            if task is None:
                break
            results.put(("done", execute(task)))
    except KeyboardInterrupt:
        pass
    finally:
        results.put(("exit", os.getpid()))


def run_tasks(tasks: list[Task], jobs: int, on_record) -> None:
    """Execute ``tasks`` (in this process for one job, else in ``jobs`` spawned workers)."""
    global _interrupted
    jobs = min(jobs, len(tasks))
    if jobs <= 1:
        _interrupted = False
        previous = signal.signal(signal.SIGINT, _stop_once)
        try:
            for task in tasks:
                on_record(execute(task))
        finally:
            signal.signal(signal.SIGINT, previous)
        return
    ctx = mp.get_context("spawn")  # never fork: a distributed run's parent may hold a Zenoh session
    todo, done = ctx.Queue(), ctx.Queue()
    for task in tasks:
        todo.put(task)
    workers = [ctx.Process(target=_worker, args=(todo, done, os.getpid()), daemon=True) for _ in range(jobs)]
    for w in workers:
        todo.put(None)
        w.start()
    exited: set[int] = set()

    def collect(timeout: float) -> None:
        try:
            kind, payload = done.get(timeout=timeout)
        except queue.Empty:
            exited.update(w.pid for w in workers if not w.is_alive())  # a worker that died without a word
            return
        if kind == "done":
            on_record(payload)
        else:
            exited.add(payload)

    try:
        while len(exited) < len(workers):
            collect(1.0)
    except KeyboardInterrupt:
        for w in workers:
            if w.is_alive():
                os.kill(w.pid, signal.SIGINT)
        deadline = time.monotonic() + 60.0
        while len(exited) < len(workers) and time.monotonic() < deadline:
            collect(0.5)  # runs that finished just before the interrupt are kept
        raise
    finally:
        for w in workers:
            w.join(timeout=10.0)
            if w.is_alive():
                w.terminate()
        # Tasks nobody will take are still buffered on the queue: without this the interpreter waits
        # at exit for them to be written (an interrupted run that printed its report never ended).
        todo.cancel_join_thread()


# --------------------------------------------------------------------------- the plan


def replay_command(case: Case, planner: str, variant: Variant, common, seed: int, mode: str,
                   stall_s: float = DEFAULT_STALL_S) -> str:
    """The command that runs this one run again, alone."""
    src = case.source
    parts = ["antnav", "bench", "run"]
    settings = list(common)
    if "preset" in src:
        parts += ["--preset", src["preset"], "--variant", variant.label]
    else:
        settings += list(variant.settings)
        if "scenario" in src:
            parts += ["--scenarios", src["scenario"]]
        else:
            parts += ["--movingai", src["map"], src["scen"], "--rows", str(src["row"]), "--cell", f"{src['cell']:g}"]
    parts += ["--planners", planner, "--seed", str(seed), "--mode", mode]
    for s in settings:
        parts += ["--set", s.text]
    if mode == "stack" and stall_s != DEFAULT_STALL_S:
        parts += ["--stall", f"{stall_s:g}"]
    return shlex.join(parts + ["--out", "bench-replay"])


def _check_stages(case: Case, mode: str, planner: str, settings) -> None:
    """Build the stages of one run with ``settings`` so that a wrong name or value fails now, not per run."""
    if mode == "gridworld":
        _episode_inputs(case, planner, settings)
        return
    from antnav.services.motor.service import MotorParams
    from antnav.stack.profile import stack_params
    from antnav.stages import STAGES

    data = apply_to_scenario(case.scenario, planner, settings)
    params = stack_params(case.build_scenario(data), planner, lockstep=True)
    for spec in STAGES.values():
        spec.build(params[spec.name], 0)
    build_params(MotorParams, params["motor"], "motor")


def _optimum(case: Case, mode: str, planner: str, settings) -> float | None:
    """The case's yardstick under ``settings`` (which may move the robot's radius or the expansion)."""
    if mode == "gridworld":
        g = case.grid
        if g.optimal_length_m is not None:
            return g.optimal_length_m
        from antnav.gridworld.fullmap import full_map_optimum

        episode = _episode_params(case, settings)
        cells, _ = full_map_optimum(_occupancy(g.map_path), g.start, g.goal, episode.expansion_cells,
                                    episode.expansion_metric)
        return cells * episode.cell_size if np.isfinite(cells) else None
    if case.optimal_length_m is not None:
        return case.optimal_length_m
    from .optimum import scenario_optimum

    return scenario_optimum(case.build_scenario(apply_to_scenario(case.scenario, planner, settings)))


def build_tasks(args) -> tuple[list[Task], dict, list[str]]:
    """Tasks, the cases' pictures and the planners; raises on any bad argument."""
    common = tuple(parse_setting(t) for t in args.set or [])
    skipped: list[str] = []
    if args.preset:
        cases, pairs = importlib.import_module(PRESETS[args.preset]).preset(args.mode or "gridworld")
        if args.variant:
            known = {v.label for _p, v in pairs}
            for label in args.variant:
                if label not in known:
                    raise SettingsError(f"--variant {label!r}: the preset has {', '.join(sorted(known))}")
            pairs = [(p, v) for p, v in pairs if v.label in args.variant]
        if args.planners:
            pairs = [(p, v) for p, v in pairs if p in args.planners]
        # a --set of the run replaces the preset's own setting of the same parameter
        keys = {s.key for s in common}
        pairs = [(p, Variant(v.label, tuple(s for s in v.settings if s.key not in keys))) for p, v in pairs]
    else:
        cases = [scenario_case(name) for name in args.scenarios or []]
        for map_path, scen_path in args.movingai or []:
            rows = args.rows if args.rows else select_rows(scen_path, args.count)
            if not rows:
                skipped.append(f"{Path(scen_path).name}: every row is trivial")
            cases += [movingai_case(map_path, scen_path, r, args.cell) for r in rows]
        if not args.scenarios and not args.movingai:
            cases = [scenario_case(name) for name in list_scenarios()]
        if not cases:
            raise ScenarioError("nothing to run: " + "; ".join(skipped))
        planners = list(dict.fromkeys(args.planners or registry.planner_names()))
        for p in planners:
            registry.planner_class(p)  # UnknownPlannerError names the known ones
        variants = compare_variants(*args.compare) if args.compare else (DEFAULT_VARIANT,)
        pairs = [(p, v) for v in variants for p in planners]
    if not pairs:
        raise SettingsError("no planner left to run")
    planners = list(dict.fromkeys(p for p, _v in pairs))
    seeds = list(dict.fromkeys(args.seed)) if args.seed else list(range(args.seeds))
    modes = {}
    for case in cases:
        mode = args.mode or case.default_mode
        if mode == "gridworld" and case.grid is None:
            raise SettingsError(f"{case.id}: gridworld mode runs on a grid map (a Moving AI row, or a scenario "
                                "with a map and no shapes); use --mode stack")
        modes[case.id] = mode
    variants = list(dict.fromkeys(v for _p, v in pairs))
    check(list(common) + [s for v in variants for s in v.settings], modes.values(), planners)
    first_of_mode = {}
    for case in cases:
        first_of_mode.setdefault(modes[case.id], case)
    for mode, case in first_of_mode.items():
        for planner, variant in pairs:
            _check_stages(case, mode, planner, common + variant.settings)
    optimum = {(c.id, v.label): _optimum(c, modes[c.id], planners[0], common + v.settings)
               for c in cases for v in variants}
    tasks = []
    for seed in seeds:
        for case in cases:
            for planner, variant in pairs:
                mode = modes[case.id]
                tasks.append(Task(len(tasks), case, planner, variant, common, seed, mode,
                                  optimum[(case.id, variant.label)],
                                  replay_command(case, planner, variant, common, seed, mode, args.stall),
                                  args.stall))
    pictures = {c.id: picture(c, modes[c.id]) for c in cases}
    header = {
        "preset": args.preset, "modes": sorted(set(modes.values())), "planners": planners,
        "variants": [{"label": v.label, "settings": v.as_dict()} for v in variants],
        "common_settings": {s.key: s.value for s in common}, "seeds": seeds, "planned_runs": len(tasks),
        "skipped": skipped, "cases": pictures,
        "stall_s": args.stall if "stack" in modes.values() else None,
    }
    return tasks, header, planners


def build_parser(prog: str = "antnav bench run") -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenarios", nargs="+", metavar="NAME", help="shipped scenario names or YAML files")
    ap.add_argument("--movingai", nargs=2, action="append", metavar=("MAP", "SCEN"),
                    help="a Moving AI map and its .scen file (repeatable)")
    ap.add_argument("--count", type=_positive, default=20, help="rows per .scen file, spread over its non-trivial rows")
    ap.add_argument("--rows", type=int, nargs="+", metavar="R", help="exactly these .scen rows (0 = the first problem)")
    ap.add_argument("--cell", type=float, default=1.0, help="metres per Moving AI cell (default 1)")
    ap.add_argument("--planners", nargs="+", metavar="NAME", help=f"default: all ({', '.join(registry.planner_names())})")
    ap.add_argument("--seeds", type=_positive, default=1, help="seeds 0..N-1 (default 1)")
    ap.add_argument("--seed", type=int, nargs="+", metavar="S", help="exactly these seeds")
    ap.add_argument("--mode", choices=MODES, help="default: gridworld for Moving AI rows, stack for scenarios")
    ap.add_argument("--set", action="append", metavar="STAGE.PARAM=VALUE", help="override for every run (repeatable)")
    ap.add_argument("--compare", nargs=2, metavar=("A", "B"),
                    help="run every case with setting A and with setting B (STAGE.PARAM=VALUE[,...] or 'default')")
    ap.add_argument("--preset", choices=sorted(PRESETS), help="a predefined set of runs (paper: the paper's tables)")
    ap.add_argument("--variant", nargs="+", metavar="LABEL", help="with --preset: only these of its settings")
    ap.add_argument("--stall", type=_stall, default=DEFAULT_STALL_S, metavar="S",
                    help=f"stack mode: end a run with reason 'stalled' after S s of simulated time without "
                         f"progress towards the goal (default {DEFAULT_STALL_S:g}; 0: off)")
    ap.add_argument("--out", default=DEFAULT_OUT, help=f"output folder (default {DEFAULT_OUT})")
    ap.add_argument("--jobs", type=_positive, default=1, help="worker processes (default 1: this process)")
    return ap


def _stall(text: str) -> float:
    value = float(text)
    if not (value == 0 or 0 < value < math.inf):
        raise argparse.ArgumentTypeError(f"must be 0 (off) or a positive number of seconds, got {text}")
    return value


def _positive(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def execute_plan(args, argv: list[str], prog: str = "antnav bench run") -> tuple[int, Path]:
    """Run what ``args`` asks and write results and report; (exit code, output folder)."""
    try:
        tasks, header, _planners = build_tasks(args)
    except (ValueError, PlannerError, OSError) as exc:  # SettingsError, ScenarioError, ConfigError, ...
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2, Path(args.out)
    from tqdm import tqdm

    from .report import write_report

    for note in header["skipped"]:
        print(f"{prog}: skipped {note}", file=sys.stderr)
    out = Path(args.out)
    header.update(command=shlex.join(prog.split() + argv), jobs=args.jobs,
                  started_at=datetime.now(timezone.utc).isoformat(timespec="seconds"), finished_at=None,
                  interrupted=False, host={"cpus": os.cpu_count(), "load_average_at_start": list(os.getloadavg())})
    writer = ResultsWriter(out, header)
    bar = tqdm(total=len(tasks), unit="run", desc="bench", dynamic_ncols=True, file=sys.stderr, disable=None)
    reached = [0]

    def on_record(record: dict) -> None:
        writer.add(record)
        reached[0] += bool(record.get("reached"))
        bar.update(1)
        bar.set_postfix_str(f"reached {reached[0]}/{len(writer.runs)}")

    t0 = time.monotonic()
    interrupted = False
    try:
        run_tasks(tasks, args.jobs, on_record)
    except KeyboardInterrupt:
        interrupted = True
    bar.close()
    writer.close(interrupted=interrupted, wall_s=round(time.monotonic() - t0, 2),
                 finished_at=datetime.now(timezone.utc).isoformat(timespec="seconds"),
                 load_average_at_end=list(os.getloadavg()))
    write_report(out)
    runs = writer.runs
    errors = sum(r["reason"] == "error" for r in runs)
    word = "interrupted: " if interrupted else ""
    print(f"{word}{len(runs)} of {len(tasks)} runs, {sum(r['reached'] for r in runs)} reached"
          f"{f', {errors} errors' if errors else ''}; {out / 'report.md'}", file=sys.stderr)
    return (130 if interrupted else 1 if errors else 0), out


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    return execute_plan(args, argv)[0]


if __name__ == "__main__":
    raise SystemExit(main())
