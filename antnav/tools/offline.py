"""`antnav replay FILE --run perception,subgoal,planner [--goal X Y] [--set STAGE.PARAM=VALUE] -o OUT.mcap`.

Runs the named stages in this process over the recorded inputs, as fast as they go, and writes
a new recording: every recorded message the run does not replace, plus the stages' outputs. The
stages are wired by their declared topics (`Pipeline`, services/runtime/stage.py); each stage is
fed every recorded message of the topics it reads that no stage of the run produces, in log-time
order, with `now` = the newest stamp seen (the services' `--clock stamps`), so a real log runs
with its own time, whatever its time base. Each output is logged at the log time of the input
that caused it. Deterministic: the same recording and options give the same outputs (except
`Path.plan_time_us`, which measures the machine).

Parameters: the recorded profile's block of each stage where the recording has one (a fresh
antnav recording), else the stage's defaults; perception pairs each scan with the first odometry
at or after its stamp (`pairing: wait`, the deterministic choice) unless `--set
perception.pairing=...` says otherwise, and, where there are maps (the mapper runs, or the
recording has them), the sub-goal answers each grid with the map of its scan (`map_pairing: wait`)
unless `--set subgoal.map_pairing=...` says otherwise; then the `--set` overrides. The output's metadata holds
the profile of the run's stages, so `antnav replay OUT.mcap --stage S` reproduces it.
"""
from __future__ import annotations

import argparse
import sys

import yaml

from antnav.messages import Goal
from antnav.messages.keys import topic_key
from antnav.services.runtime.config import ConfigError, parse_param
from antnav.services.runtime.mcapwriter import RecordingWriter, WriterOptions
from antnav.services.runtime.stage import Pipeline
from antnav.stages import STAGES
from antnav.tools.stage_replay import ReplayError, load_recording, stage_config


# the deterministic pairing of each stage that pairs inputs, unless --set says otherwise
DETERMINISTIC = {"perception": "pairing=wait", "subgoal": "map_pairing=wait"}


def parse_sets(texts: list[str], stages: list[str]) -> dict[str, list[str]]:
    """`STAGE.PARAM=VALUE` -> {stage: ["PARAM=VALUE", ...]} (dotted keys reach sub-blocks)."""
    out: dict[str, list[str]] = {name: [] for name in stages}
    for text in texts:
        head, _, rest = text.partition(".")
        if head not in out or not rest or "=" not in rest:
            raise ReplayError(f"--set {text!r}: expected STAGE.PARAM=VALUE with STAGE one of {', '.join(stages)}")
        parse_param(rest)  # a malformed value fails here, with the flag named
        out[head].append(rest)
    return out


def run_offline(path: str, stages: list[str], out: str, goal: tuple[float, float] | None = None,
                sets: list[str] | None = None, seed: int | None = None) -> dict:
    """Run `stages` over the recording at `path` into `out`; returns what was fed and produced."""
    unknown = [s for s in stages if s not in STAGES]
    if unknown or not stages:
        raise ReplayError(f"--run: {', '.join(unknown) or 'no stage'}: the stages are {', '.join(STAGES)}")
    stages = [name for name in STAGES if name in stages]  # data-flow order
    rec, meta = load_recording(path)
    robot = meta.get("robot") or "replay"
    overrides = parse_sets(sets or [], stages)
    params, seeds = {}, {}
    maps = "mapper" in stages or bool(rec.get("map"))  # with no map ever, a sub-goal must not wait for one
    for name in stages:
        if name == "subgoal" and not maps:
            params[name], seeds[name] = stage_config(meta, name, None, overrides[name])
            continue
        key = DETERMINISTIC.get(name, "").split("=", 1)[0]
        explicit = [o for o in overrides[name] if o.split("=", 1)[0] == key]
        defaults = [DETERMINISTIC[name]] if name in DETERMINISTIC and not explicit else []
        params[name], seeds[name] = stage_config(meta, name, None, defaults + overrides[name])
    if seed is not None:
        seeds = dict.fromkeys(seeds, seed)
    specs = [STAGES[name] for name in stages]
    try:
        pipeline = Pipeline((spec, spec.build(params[spec.name], seeds[spec.name])) for spec in specs)
    except (ConfigError, ValueError) as exc:
        raise ReplayError(f"--run: {exc}") from None
    produced = {t for spec in specs for t in spec.output_topics}
    fed = {t for spec in specs for t in spec.input_topics} - produced
    if goal is not None:
        fed.discard("goal")  # the given goal replaces the recorded ones
    inputs = sorted(((t, k, topic, msg) for topic in fed for k, (t, msg) in enumerate(rec.get(topic, []))),
                    key=lambda item: (item[0], item[1]))
    if not inputs:
        raise ReplayError(f"{path} holds nothing the stages read ({', '.join(sorted(fed))})")
    # what the run replaces is not copied: the stages' outputs, the goals when one is given, and the
    # parameter reports of the stages it runs (its own are in the metadata's profile)
    def replaced(topic, msg) -> bool:
        return (topic in produced or (goal is not None and topic == "goal")
                or (topic == "event" and msg.kind == "params" and msg.source in stages))

    rows = [(t, k, topic, msg) for topic, items in rec.items() for k, (t, msg) in enumerate(items)
            if not replaced(topic, msg)]
    if goal is not None:
        first_t, _k, _topic, first = inputs[0]
        g = Goal(stamp=first.stamp, x=float(goal[0]), y=float(goal[1]), goal_id=1)
        inputs.insert(0, (first_t, -1, "goal", g))
        rows.append((first_t, -1, "goal", g))
    counts = {"fed": {}, "produced": {}}
    newest = 0
    for t, _k, topic, msg in inputs:
        counts["fed"][topic] = counts["fed"].get(topic, 0) + 1
        newest = max(newest, msg.stamp)
        for k, result in enumerate(pipeline.feed(msg, newest, topic)):
            rows.append((t, 10**9 + k, result.TOPIC, result))  # after the recorded messages of that time
            counts["produced"][result.TOPIC] = counts["produced"].get(result.TOPIC, 0) + 1
    rows.sort(key=lambda item: (item[0], item[1]))
    profile = {"robot": robot, "services": {name: {"params": params[name], "args": ["--seed", str(seeds[name])]}
                                            for name in stages}}
    run_meta = {k: v for k, v in meta.items() if k not in ("profile",)}
    run_meta.update({"robot": robot, "profile": yaml.safe_dump(profile, sort_keys=False),
                     "offline_run": {"source": path, "stages": stages, "goal": list(goal) if goal else None,
                                     "set": sets or []}})
    with RecordingWriter(WriterOptions(path=out), metadata=run_meta) as writer:
        for t, _k, topic, msg in rows:
            writer.write(topic_key(robot, topic), msg.encode(), t)
    return {"recording": path, "out": out, "stages": stages, **counts}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="antnav replay --run", description=__doc__.split("\n\n")[0])
    parser.add_argument("recording")
    parser.add_argument("--run", required=True, metavar="STAGE[,STAGE...]",
                        help=f"the stages to run: {', '.join(STAGES)}")
    parser.add_argument("-o", "--out", required=True, help="the new recording")
    parser.add_argument("--goal", nargs=2, type=float, metavar=("X", "Y"), help="a goal in the odometry frame")
    parser.add_argument("--set", action="append", default=[], metavar="STAGE.PARAM=VALUE")
    parser.add_argument("--seed", type=int, default=None, help="the planner's seed (default: the recorded one, or 0)")
    args = parser.parse_args(argv)
    try:
        report = run_offline(args.recording, [s for s in args.run.split(",") if s], args.out,
                             tuple(args.goal) if args.goal else None, args.set, args.seed)
    except (ReplayError, ConfigError, OSError) as exc:
        print(f"antnav replay: {exc}", file=sys.stderr)
        return 2
    fed = ", ".join(f"{n} {t}" for t, n in report["fed"].items())
    made = ", ".join(f"{n} {t}" for t, n in report["produced"].items()) or "nothing"
    print(f"ran {', '.join(report['stages'])} over {fed}: wrote {made} -> {report['out']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
