"""`antnav sim` as the README gives it: the default scenario in real time, recording and plot."""
from __future__ import annotations

import json
import subprocess
import sys


def test_readme_main_command_runs_the_default_scenario_in_real_time(tmp_path):
    """`antnav sim` with no arguments: the default scenario, in real time, recording and plot here."""
    cmd = [sys.executable, "-m", "antnav.cli", "sim", "--json"]
    out = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=400)
    s = json.loads([ln for ln in out.stdout.splitlines() if ln.startswith("{")][-1])
    assert out.returncode == 0, out.stderr[-3000:]
    assert s["reached"] and s["collisions"] == 0 and not s["lockstep"]
    (mcap,) = tmp_path.glob("antnav-default-improved_aco-*.mcap")  # scenario, planner and time in the name
    assert mcap.stat().st_size > 10_000 and s["recording"] == str(mcap)
    png = mcap.with_suffix(".png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    # real time (how closely it keeps pace on a busy machine is `antnav bench sim`'s figure)
    assert s["run_wall_s"] > 0 and s["sim_time_s"] > 0
    assert s["scan_to_cmd_ms_p50"] is not None
