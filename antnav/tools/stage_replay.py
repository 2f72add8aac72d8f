"""`antnav replay FILE --stage perception|mapper|subgoal|planner [--json]`: re-run one stage on its recorded inputs.

The stage's algorithm runs in this process on the inputs it received in the recording, matched
through the source stamps each output carries (a Grid names its Scan and Odometry, a SubGoal its
Grid, a Path its SubGoal), with the parameters recorded in the file's metadata (the launch
profile), optionally overridden with --param KEY=VALUE or --profile FILE. Every output is
compared with the recorded one, field by field; the command prints matches and mismatches (with
the first difference) and exits 0 only if every output matched.

The mapper and the sub-goal stages keep state (the memory, the goal-distance field), so they are
replayed from the start of the recording over all of their inputs in order: the mapper over every
recorded scan, each paired with odometry by its stamp as the service pairs it.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from typing import Any, Iterable

import numpy as np
import yaml

from antnav.messages import decode_any
from antnav.messages.codec import MessageError
from antnav.services.runtime.config import ConfigError, parse_param
from antnav.services.runtime.mcapfile import iter_messages, read_metadata, read_summary

STAGES = ("perception", "mapper", "subgoal", "planner")
# Fields that measure the machine, not the algorithm.
TIMING_FIELDS = {"plan_time_us"}


class ReplayError(ValueError):
    pass


def first_difference(a, b, ignore: Iterable[str] = ()) -> str | None:
    """None if the two messages agree on every field (arrays exactly, NaN equal to NaN)."""
    if type(a) is not type(b):
        return f"type {type(a).__name__} != {type(b).__name__}"
    for f in dataclasses.fields(a):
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


def load_recording(path: str) -> tuple[dict[str, list], dict]:
    """Decoded messages by topic (robot part stripped), in log-time order, and the antnav metadata."""
    if read_summary(path) is None:
        raise ReplayError(f"{path}: no summary (was the writer killed?); run `antnav recover` on it first")
    meta = read_metadata(path, read_summary(path)).get("antnav", {})
    robot = meta.get("robot")
    by_topic: dict[str, list] = {}
    for channel, message in iter_messages(path):
        parts = channel.topic.split("/", 2)
        if len(parts) < 3 or parts[0] != "antnav" or (robot and parts[1] != robot):
            continue
        try:
            msg = decode_any(message.data)
        except MessageError:
            continue
        by_topic.setdefault(parts[2], []).append((message.log_time, msg))
    return by_topic, meta


def stage_config(meta: dict, stage: str, profile_path: str | None, overrides: list[str]) -> tuple[dict, int]:
    """The stage's parameter block and seed, from the recorded profile (or another), with overrides."""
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


def by_stamp(items: list) -> dict[int, Any]:
    return {msg.stamp: msg for _t, msg in items}


def replay_perception(rec: dict, params: dict, _seed: int):
    from antnav.services.perception.service import grid_message, stage_from_params

    stage = stage_from_params(params)
    scans, odoms = by_stamp(rec.get("scan", [])), by_stamp(rec.get("odom", []))
    for _t, grid in rec.get("grid", []):
        scan, odom = scans.get(grid.source_stamp), odoms.get(grid.odom_stamp)
        if scan is None or odom is None:
            yield grid, None, "its scan or odometry is not in the recording"
            continue
        yield grid, grid_message(scan, odom, stage.params, grid.stamp), None


def replay_mapper(rec: dict, params: dict, _seed: int):
    from antnav.services.mapper.errors import MapperError
    from antnav.services.mapper.service import stage_from_params

    stage = stage_from_params(params)
    recorded = {m.scan_stamp: m for _t, m in rec.get("map", [])}
    odoms = sorted((o for _t, o in rec.get("odom", [])), key=lambda o: o.stamp)
    k = 0
    for scan in sorted((sc for _t, sc in rec.get("scan", [])), key=lambda sc: sc.stamp):
        while k < len(odoms) and odoms[k].stamp < scan.stamp:
            k += 1
        if k == len(odoms):
            break  # no odometry at or after this scan: the service could not have used it either
        want = recorded.pop(scan.stamp, None)
        try:
            out = stage.integrate(scan, odoms[k], want.stamp if want is not None else scan.stamp)
        except MapperError:
            out = None
        if want is not None:
            yield want, out, None if out is not None else "the replayed mapper published no map for this scan"
        elif out is not None:
            yield out, None, f"the replayed mapper published a map for scan {scan.stamp} that was not recorded"
    for want in recorded.values():
        yield want, None, "its scan or odometry is not in the recording"


def replay_subgoal(rec: dict, params: dict, _seed: int):
    from antnav.services.subgoal.service import stage_from_params

    stage = stage_from_params(params)
    grids = by_stamp(rec.get("grid", []))
    goals = rec.get("goal", [])
    maps = rec.get("map", [])
    for t, sg in rec.get("subgoal", []):
        grid = grids.get(sg.source_stamp)
        if grid is None:
            yield sg, None, "its grid is not in the recording"
            continue
        # the goal in force: the newest recorded before this sub-goal was
        goal = None
        for tg, g in goals:
            if tg > t:
                break
            goal = g
        if goal is not None:
            stage.add_goal(goal)
        yield sg, stage.compute(grid, paired_map(stage, maps, grid, t), sg.stamp), None


def paired_map(stage, maps: list, grid, t: int):
    """The map the sub-goal stage used for a grid: with "wait", the newest of a scan at or before the
    grid's; with "latest", the newest recorded before the sub-goal (log time ``t``)."""
    if not stage.uses_map:
        return None
    scan = grid.scan_stamp or grid.source_stamp
    best = None
    for tm, m in maps:
        if stage.stage.map_pairing == "wait" and m.scan_stamp <= scan:
            best = m
        elif stage.stage.map_pairing == "latest" and tm <= t:
            best = m
    return best


def replay_planner(rec: dict, params: dict, seed: int):
    from antnav.services.planner.service import stage_from_params

    stage = stage_from_params(params, seed)
    grids, subgoals = by_stamp(rec.get("grid", [])), by_stamp(rec.get("subgoal", []))
    cmds = {c.source_stamp: c for _t, c in rec.get("cmd_vel", [])}
    for _t, path in rec.get("path", []):
        sg = subgoals.get(path.source_stamp)
        grid = grids.get(sg.source_stamp) if sg is not None else None
        if sg is None or grid is None:
            yield path, None, "its sub-goal or grid is not in the recording"
            continue
        new_path, new_cmd = stage.compute(grid, sg, path.stamp)
        yield path, new_path, None
        if sg.stamp in cmds:
            yield cmds[sg.stamp], new_cmd, None


REPLAYS = {"perception": replay_perception, "mapper": replay_mapper, "subgoal": replay_subgoal,
           "planner": replay_planner}


def run_stage(path: str, stage: str, profile: str | None = None, overrides: list[str] | None = None) -> dict:
    if stage not in STAGES:
        raise ReplayError(f"--stage: {stage!r} is not one of {', '.join(STAGES)}")
    rec, meta = load_recording(path)
    params, seed = stage_config(meta, stage, profile, overrides or [])
    report = {"stage": stage, "recording": path, "outputs": 0, "matches": 0, "mismatches": 0, "unmatched_inputs": 0,
              "first_mismatch": None, "params": params}
    for recorded, replayed, missing in REPLAYS[stage](rec, params, seed):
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
    except (ReplayError, ConfigError, OSError) as exc:
        print(f"antnav replay: {exc}", file=sys.stderr)
        return 2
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
