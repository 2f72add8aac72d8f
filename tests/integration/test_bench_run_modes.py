"""`antnav bench run` in the continuous world: stack and distributed agree; Ctrl-C keeps what finished.

Both cases are kept short with a setting every mode takes (the scenario's time limit)."""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time

from antnav.bench import run

SHORT = ["--scenarios", "default", "--planners", "astar", "--set", "scenario.time_limit_s=3"]


def _runs(folder):
    return json.loads((folder / "results.json").read_text())["runs"]


def test_distributed_gives_the_stack_modes_trajectory(tmp_path):
    assert run.main([*SHORT, "--seed", "0", "--mode", "stack", "--out", str(tmp_path / "stack")]) == 0
    assert run.main([*SHORT, "--seed", "0", "--mode", "distributed", "--out", str(tmp_path / "dist")]) == 0
    [a], [b] = _runs(tmp_path / "stack"), _runs(tmp_path / "dist")
    assert (a["mode"], b["mode"]) == ("stack", "distributed")
    assert a["reason"] == b["reason"] == "time_limit" and a["time_s"] == b["time_s"]
    assert len(a["trajectory"]) == a["steps"] + 1 > 20  # one state per cycle, and the final one
    assert a["trajectory"] == b["trajectory"]
    for key in ("steps", "path_length_m", "corners", "min_clearance_m", "collisions"):
        assert a[key] == b[key], key
    assert a["path_length_m"] > 0.5 and 0 < a["min_clearance_m"] < 1.0
    assert len(a["plan_ms"]) == len(b["plan_ms"]) == a["steps"]


def test_an_interrupted_run_keeps_a_valid_results_file(tmp_path):
    """400 planned runs: more tasks than a pipe holds, so the process must also end with tasks
    still queued for its workers (it once printed its report and never exited)."""
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "antnav.cli", "bench", "run", "--scenarios", "default", "--planners", "astar",
           "--seeds", "400", "--mode", "stack", "--jobs", "2", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 300
        log = out / "results.jsonl"
        while time.monotonic() < deadline and proc.poll() is None:
            if log.is_file() and len(log.read_text().splitlines()) >= 2:  # the header and one finished run
                break
            time.sleep(0.05)
        assert proc.poll() is None, proc.communicate()
        os.kill(proc.pid, signal.SIGINT)
        _stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, stderr[-2000:]
    assert "interrupted" in stderr and "Traceback" not in stderr
    doc = json.loads((out / "results.json").read_text())
    assert doc["interrupted"] is True and doc["planned_runs"] == 400
    assert 1 <= len(doc["runs"]) < 400
    assert all(r["reached"] and r["reason"] == "reached" for r in doc["runs"])
    assert len({r["seed"] for r in doc["runs"]}) == len(doc["runs"])  # each finished run once
    again = subprocess.run([sys.executable, "-m", "antnav.cli", "bench", "report", str(out)],
                           capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    text = (out / "report.md").read_text()
    assert re.search(rf"\*\*Reached: {len(doc['runs'])} of {len(doc['runs'])} runs\.\*\*", text)
    assert "interrupted" in text


def _children(pid: int) -> list[int]:
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid and fields[0] != "Z":
                out.append(int(entry))
    return out


def test_a_killed_run_leaves_its_log_and_no_worker_behind(tmp_path):
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "antnav.cli", "bench", "run", "--scenarios", "default", "--planners", "astar",
           "--seeds", "8", "--mode", "stack", "--jobs", "2", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 300
        log = out / "results.jsonl"
        while time.monotonic() < deadline and not (log.is_file() and len(log.read_text().splitlines()) >= 2):
            assert proc.poll() is None
            time.sleep(0.05)
        workers = _children(proc.pid)
        assert workers, "no worker process found"
    finally:
        proc.kill()
        proc.wait(timeout=60)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.2)  # each worker finishes its run in flight, then sees that its parent is gone
    assert not any(_alive(w) for w in workers)
    logged = len((out / "results.jsonl").read_text().splitlines()) - 1
    again = subprocess.run([sys.executable, "-m", "antnav.cli", "bench", "report", str(out)],
                           capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    doc = json.loads((out / "results.json").read_text())
    assert len(doc["runs"]) >= logged >= 1 and doc["interrupted"] is True


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False
