"""The memory in the process stack: an unreachable goal stops `antnav sim` with a clear line, and
the mapper's maps are recorded and replay exactly."""
from __future__ import annotations

import json
import subprocess
import sys

from antnav.stack.summary import read_run
from antnav.tools.stage_replay import run_stage

ROBOT = "sim"
WALLED_IN = """
name: walled_in
description: the robot starts in a closed room, the goal is outside it
start: {x: 0.0, y: 0.0, yaw: 0.0}
goal: {x: 5.0, y: 0.0, tolerance: 0.3}
obstacles:
  - {type: wall, from: [-1.5, -1.5], to: [1.5, -1.5], thickness: 0.1}
  - {type: wall, from: [1.5, -1.5], to: [1.5, 1.5], thickness: 0.1}
  - {type: wall, from: [1.5, 1.5], to: [-1.5, 1.5], thickness: 0.1}
  - {type: wall, from: [-1.5, 1.5], to: [-1.5, -1.5], thickness: 0.1}
robot: {v_max: 0.4}
lidar: {beams: 720, fov_deg: 360, range_max: 3.0, rate_hz: 10}
time_limit_s: 60
stack:
  perception: {resolution: 0.1, safety_distance: 0.2}
"""


def test_an_unreachable_goal_ends_the_run_with_a_clear_line_and_exit_code_3(tmp_path):
    scenario = tmp_path / "walled_in.yaml"
    scenario.write_text(WALLED_IN)
    record = tmp_path / "walled.mcap"
    cmd = [sys.executable, "-m", "antnav.cli", "sim", "--json", "--quiet", "--lockstep", "--no-plot",
           "--scenario", str(scenario), "--record", str(record)]
    out = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=400)
    assert out.returncode == 3, out.stderr[-3000:]
    summary = json.loads([ln for ln in out.stdout.splitlines() if ln.startswith("{")][-1])
    assert summary["reason"] == "goal_unreachable" and not summary["reached"]
    assert "walled off" in summary["unreachable"]
    assert "antnav sim: goal unreachable: no way to the goal (5.00, 0.00)" in out.stderr
    # long before the 60 s limit: the room is seen whole from the start
    assert summary["sim_time_s"] < 10.0
    rec = read_run(str(record), ROBOT)
    events = [m for _t, m in rec["event"] if m.kind == "goal_unreachable"]
    assert len(events) == 1 and events[0].source == "subgoal" and events[0].text == summary["unreachable"]
    assert {m.status for _t, m in rec["subgoal"]} == {"unreachable"}
    report = run_stage(str(record), "mapper")
    assert report["ok"] and report["outputs"] == len(rec["subgoal"])
