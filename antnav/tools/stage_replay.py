"""`antnav replay FILE --stage perception|mapper|subgoal|planner [--json]`: re-run one stage on its recorded inputs.

The stage's algorithm runs in this process on the inputs it received in the recording, matched
through the source stamps each output carries (a Grid names its Scan and Odometry, a SubGoal its
Grid, a Path its SubGoal), with the parameters the stage's service announced into the recording
(an Event "params"; else the launch profile in the file's metadata), optionally overridden with
--param KEY=VALUE or --profile FILE. Every output is
compared with the recorded one, field by field; the command prints matches and mismatches (with
the first difference) and exits 0 only if every output matched.

How a stage is recomputed is its spec's `replay` (services/*/service.py). A stage that keeps state
(the mapper's memory, the sub-goal's maps and field) is replayed from the start of the recording
over all of its inputs in order: the mapper over every recorded scan, each paired with odometry
by its stamp as the service pairs it.
"""
from __future__ import annotations

import argparse
import json
import sys
from typing import Iterable

import msgspec
import numpy as np
import yaml

from antnav.services.runtime.config import ConfigError, parse_param
from antnav.services.runtime.mcapfile import McapFileError, ReadStats, iter_decoded, read_metadata
from antnav.stages import STAGES as ALL_STAGES

# The stages whose outputs a recording holds with the stamps of their inputs (odometry's output
# is a pure function of the ticks and is replayed by running the stack, not compared here).
STAGES = tuple(name for name, spec in ALL_STAGES.items() if spec.replay is not None)
# Fields that measure the machine, not the algorithm.
TIMING_FIELDS = {"plan_time_us"}


class ReplayError(ValueError):
    pass


def first_difference(a, b, ignore: Iterable[str] = ()) -> str | None:
    """None if the two messages agree on every field (arrays exactly, NaN equal to NaN)."""
    if type(a) is not type(b):
        return f"type {type(a).__name__} != {type(b).__name__}"
    for f in msgspec.structs.fields(a):
        if f.name in ignore:
            continue
        va, vb = getattr(a, f.name), getattr(b, f.name)
        if isinstance(va, np.ndarray) or isinstance(vb, np.ndarray):
            va, vb = np.asarray(va), np.asarray(vb)
            if va.shape != vb.shape:
                return f"{f.name}: shape {va.shape} != {vb.shape}"
            if not np.array_equal(va, vb, equal_nan=va.dtype.kind == "f"):
                idx = np.argwhere(~((va == vb) | (np.isnan(va) & np.isnan(vb)) if va.dtype.kind == "f" else va == vb))
                where = tuple(int(i) for i in idx[0]) if len(idx) else ()
                return f"{f.name}{list(where)}: replayed {va[where] if where else va} != recorded {vb[where] if where else vb}"
        elif isinstance(va, float) and isinstance(vb, float) and np.isnan(va) and np.isnan(vb):
            continue
        elif va != vb:
            return f"{f.name}: replayed {va!r} != recorded {vb!r}"
    return None


def load_recording(path: str, stats: ReadStats | None = None) -> tuple[dict[str, list], dict]:
    """Decoded messages by topic (robot part stripped), in log-time order, and the antnav metadata;
    every part of a split recording, payloads that do not decode with the contract skipped."""
    meta = read_metadata(path, stats=stats).get("antnav", {})
    by_topic: dict[str, list] = {}
    for topic, log_time, msg in iter_decoded(path, meta.get("robot") or None, stats=stats):
        by_topic.setdefault(topic, []).append((log_time, msg))
    return by_topic, meta


def recorded_params(rec: dict, stage: str) -> tuple[dict, int] | None:
    """The stage's parameter block and seed as its service announced them into the recording
    (the first Event "params" from it), or None when the recording has none."""
    for _t, ev in rec.get("event", []):
        if ev.kind == "params" and ev.source == stage and isinstance(ev.data.get("params"), str):
            try:
                params = json.loads(ev.data["params"])
                seed = int(ev.data.get("seed", 0))
            except (ValueError, TypeError):
                continue
            if isinstance(params, dict):
                return params, seed
    return None


def stage_config(meta: dict, stage: str, profile_path: str | None, overrides: list[str],
                 recorded: tuple[dict, int] | None = None) -> tuple[dict, int]:
    """The stage's parameter block and seed: from another profile when given, else as the service
    announced them into the recording (`recorded`), else from the recorded profile; with overrides."""
    if recorded is not None and not profile_path:
        params, seed = dict(recorded[0]), recorded[1]
    else:
        if profile_path:
            with open(profile_path, encoding="utf-8") as fh:
                profile = yaml.safe_load(fh) or {}
        else:
            profile = yaml.safe_load(meta.get("profile") or "") or {}
        entry = ((profile.get("services") or {}).get(stage)) or {}
        params = dict(entry.get("params") or {})
        args = [str(a) for a in entry.get("args") or []]
        seed = int(args[args.index("--seed") + 1]) if "--seed" in args else 0
    for text in overrides:
        key, value = parse_param(text)
        node = params
        *heads, last = key.split(".")
        for h in heads:  # dotted keys reach into sub-blocks, e.g. follower.v_max
            node = node.setdefault(h, {})
        node[last] = value
    return params, seed


def run_stage(path: str, stage: str, profile: str | None = None, overrides: list[str] | None = None) -> dict:
    if stage not in STAGES:
        raise ReplayError(f"--stage: {stage!r} is not one of {', '.join(STAGES)}")
    stats = ReadStats()
    rec, meta = load_recording(path, stats)
    params, seed = stage_config(meta, stage, profile, overrides or [], recorded_params(rec, stage))
    spec = ALL_STAGES[stage]
    if not any(rec.get(topic) for topic in spec.output_topics):
        raise ReplayError(f"{path} holds no {' or '.join(spec.output_topics)} of the {stage} stage to compare with; "
                          f"to run it over the recording instead: antnav replay {path} --run {stage} -o OUT.mcap")
    built = spec.build(params, seed)
    report = {"stage": stage, "recording": path, "outputs": 0, "matches": 0, "mismatches": 0, "unmatched_inputs": 0,
              "first_mismatch": None, "params": params, "recording_problem": stats.problem_line()}
    for recorded, replayed, missing in spec.replay(built, rec):
        report["outputs"] += 1
        if missing:
            report["unmatched_inputs"] += 1
            report["mismatches"] += 1
            report["first_mismatch"] = report["first_mismatch"] or {"stamp": recorded.stamp, "diff": missing}
            continue
        diff = first_difference(replayed, recorded, TIMING_FIELDS)
        if diff is None:
            report["matches"] += 1
        else:
            report["mismatches"] += 1
            if report["first_mismatch"] is None:
                report["first_mismatch"] = {"type": recorded.TYPE, "stamp": recorded.stamp, "diff": diff}
    report["ok"] = report["outputs"] > 0 and report["mismatches"] == 0
    return report


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="antnav replay --stage", description=__doc__.split("\n\n")[0])
    parser.add_argument("recording")
    parser.add_argument("--stage", required=True, choices=STAGES)
    parser.add_argument("--profile", default=None, help="take the parameters from this profile, not the recording's")
    parser.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                        help="override a parameter of the stage (dotted keys reach sub-blocks)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    try:
        report = run_stage(args.recording, args.stage, args.profile, args.param)
    except (ReplayError, ConfigError, McapFileError, OSError, yaml.YAMLError) as exc:
        print(f"antnav replay: {exc}", file=sys.stderr)
        return 2
    if report["recording_problem"]:
        print(f"antnav replay: {report['recording_problem']}", file=sys.stderr)
    if args.json:
        print(json.dumps(report, default=str))
    else:
        print(f"stage {report['stage']}: {report['outputs']} outputs, {report['matches']} match, "
              f"{report['mismatches']} mismatch")
        if report["first_mismatch"]:
            fm = report["first_mismatch"]
            print(f"first mismatch: {fm.get('type', '')} stamp {fm['stamp']}: {fm['diff']}")
    return 0 if report["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
