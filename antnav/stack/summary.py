"""What a simulated run did, read back from its recording: the figures `antnav sim` prints."""
from __future__ import annotations

import numpy as np

from antnav.services.runtime.mcapfile import ReadStats, iter_decoded


def read_run(path: str, robot: str, stats: ReadStats | None = None) -> dict:
    """Messages of interest from a recording (every part of a split one), decoded with the type
    each topic carries, with their log times (ns); what does not decode is counted in `stats`."""
    wanted = {"scan", "cmd_vel", "sim/state", "sim/wheel_cmd", "event", "path", "subgoal", "grid", "map"}
    out: dict[str, list] = {t: [] for t in wanted}
    for topic, log_time, msg in iter_decoded(path, robot, wanted, stats):
        out[topic].append((log_time, msg))
    return out


def latencies_ms(run: dict) -> np.ndarray:
    """Scan-to-command latency of each cycle: receive time of the `cmd_vel` answering a scan minus the
    receive time of that scan (both logged by the recorder on one clock; the pair is matched by the
    command's `scan_stamp`)."""
    scan_time = {msg.stamp: t for t, msg in run["scan"]}
    lat = [(t - scan_time[msg.scan_stamp]) / 1e6 for t, msg in run["cmd_vel"]
           if msg.scan_stamp in scan_time and msg.scan_stamp]
    return np.asarray(lat, dtype=float)


def run_summary(path: str, robot: str) -> dict:
    stats = ReadStats()
    run = read_run(path, robot, stats)
    finished = [msg for _t, msg in run["event"] if msg.kind == "run_finished"]
    finished_at = [t for t, msg in run["event"] if msg.kind == "run_finished"]
    collisions = [msg for _t, msg in run["event"] if msg.kind == "collision"]
    states = [msg for _t, msg in run["sim/state"]]
    lat = latencies_ms(run)
    data = finished[-1].data if finished else {}
    last = states[-1] if states else None
    # the run proper: first scan to the first end-of-run event (start-up excluded)
    run_wall = (finished_at[0] - run["scan"][0][0]) / 1e9 if finished_at and run["scan"] else None
    # without an end-of-run event, the span of the ground truth (real-time stamps are wall time)
    sim_time = float(data.get("sim_time_s", ((last.stamp - states[0].stamp) / 1e9) if last else 0.0))
    return {
        "run_wall_s": run_wall,
        "speedup": sim_time / run_wall if run_wall else None,
        "reached": bool(data.get("reached", False)),
        "reason": data.get("reason", "unfinished"),
        "collisions": int(data.get("collisions", len(collisions))),
        "path_length_m": float(data.get("path_length_m", last.path_length if last else 0.0)),
        "sim_time_s": sim_time,
        "distance_to_goal_m": float(data.get("distance_to_goal_m", last.distance_to_goal if last else float("nan"))),
        "cycles": len(run["cmd_vel"]),
        "scan_to_cmd_ms_p50": float(np.percentile(lat, 50)) if lat.size else None,
        "scan_to_cmd_ms_p99": float(np.percentile(lat, 99)) if lat.size else None,
        "plan_failures": sum(1 for _t, p in run["path"] if p.status != "ok"),
        "recording_parts": len(stats.parts),
        "undecodable": sum(stats.undecodable.values()),
    }
