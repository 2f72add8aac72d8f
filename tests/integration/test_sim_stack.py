"""The whole stack as separate processes over Zenoh on 127.0.0.1: `antnav sim` end to end."""
from __future__ import annotations

import concurrent.futures
import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from antnav.services.sim.scenario import list_scenarios, load_scenario
from antnav.stack.inprocess import run_inprocess
from antnav.stack.summary import read_run
from antnav.tools.stage_replay import TIMING_FIELDS, first_difference, run_stage
from tests.netutil import antnav_sim

ROBOT = "sim"


@pytest.fixture(scope="module")
def lockstep_runs(tmp_path_factory):
    """One lockstep run of every shipped scenario with the default planner, two at a time (a
    lockstep stack waits on its own messages more than it computes; each has its own router, so
    they do not meet, and lockstep results do not depend on the host's speed)."""
    names = list_scenarios()
    folders = {name: tmp_path_factory.mktemp(f"ls-{name}") for name in names}

    def one(name):
        folder = folders[name]
        return antnav_sim(folder, "--scenario", name, "--lockstep", "--no-plot", "--record",
                          str(folder / f"{name}.mcap"), timeout=900)

    # paper_sim (about 1,070 cycles, two to five times any other) first, so that both lanes end together
    order = sorted(names, key=lambda name: name != "paper_sim")
    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
        return dict(zip(order, pool.map(one, order)))


@pytest.mark.parametrize("name", list_scenarios())
def test_every_shipped_scenario_reaches_its_goal_in_lockstep(lockstep_runs, name):
    code, s = lockstep_runs[name]
    assert s["reached"] is True, s
    assert s["collisions"] == 0
    assert code == 0
    assert s["cycles"] > 10 and s["path_length_m"] > 1.0


@pytest.mark.parametrize("name", ["default", "corridor", "rooms"])
def test_the_robot_ends_well_inside_the_goal_tolerance(lockstep_runs, name):
    """The lockstep run (above) ends the moment the true pose enters the tolerance, with the stack
    still driving on; judged where the stack stops the robot (the sim's `reached_at: rest`, in
    process: the same stages, tested equal below), it ends in the inner part of the circle, the
    sub-goal's finish radius (half the tolerance) plus the odometry's error, never on the edge."""
    _code, s = lockstep_runs[name]
    tolerance = load_scenario(name).goal.tolerance
    rest = run_inprocess(name, sim={"reached_at": "rest"})
    last = rest.outputs["subgoal"][-1]
    print(f"{name}: true final distance {rest.summary['distance_to_goal_m']:.3f} m of {tolerance} m "
          f"(the lockstep run's, judged at entry: {s['distance_to_goal_m']:.3f} m)")
    assert rest.summary["reason"] == "reached" and rest.summary["collisions"] == 0, rest.summary
    assert last.status == "reached" and last.reason == ""  # by the finish radius, not the grid's limit
    assert rest.summary["distance_to_goal_m"] <= 0.6 * tolerance


TRAPS = ["u_trap", "dead_end", "maze", "rooms"]


@pytest.mark.parametrize("name", TRAPS)
def test_the_trap_scenarios_catch_the_papers_distance(lockstep_runs, name):
    """The defaults (`distance: map`) reach each trap's goal through the process stack (above); the
    paper's `distance: euclidean` (in process: the same stages, tested equal in lockstep below) has
    not reached it 10 s of simulated time after the defaults did: it circles where the trap holds it."""
    _code, by_map = lockstep_runs[name]
    assert by_map["reached"] and by_map["collisions"] == 0
    scn = load_scenario(name)
    stack = {k: dict(v) for k, v in scn.stack.items()}
    stack.setdefault("subgoal", {})["distance"] = "euclidean"
    paper = run_inprocess(dataclasses.replace(scn, stack=stack, time_limit_s=by_map["sim_time_s"] + 10.0)).summary
    assert not paper["reached"] and paper["reason"] == "time_limit" and paper["collisions"] == 0, paper


def test_summary_has_the_documented_fields(lockstep_runs):
    _code, s = lockstep_runs["corridor"]
    for key in ("reached", "collisions", "path_length_m", "sim_time_s", "wall_time_s", "scan_to_cmd_ms_p50",
                "scan_to_cmd_ms_p99", "recording", "cycles", "slowest_service"):
        assert key in s, key
    assert 0 < s["scan_to_cmd_ms_p50"] <= s["scan_to_cmd_ms_p99"]
    assert s["slowest_service"]["service"] in ("lidar", "motor", "odometry", "perception", "mapper", "subgoal", "planner")


@pytest.mark.parametrize("name", ["corridor", "moving"])
def test_lockstep_run_matches_the_in_process_runner(lockstep_runs, name):
    """Over Zenoh, one process per stage, and in one process, the same run: the same poses and
    every algorithm output the same (so the process stack's run is also the same every time)."""
    _code, s = lockstep_runs[name]
    rec = read_run(s["recording"], ROBOT)
    run = run_inprocess(name, seed=0)
    over_zenoh = np.array([(m.stamp, m.x, m.y, m.yaw) for _t, m in rec["sim/state"]])
    in_process = np.array([(m.stamp, m.x, m.y, m.yaw) for m in run.states])
    assert over_zenoh.shape == in_process.shape
    np.testing.assert_array_equal(over_zenoh, in_process)
    for topic in ("grid", "map", "subgoal", "path", "cmd_vel"):
        recorded = [m for _t, m in rec[topic]]
        assert len(recorded) == len(run.outputs[topic]) > 10, topic
        for i, (a, b) in enumerate(zip(recorded, run.outputs[topic])):
            assert first_difference(a, b, TIMING_FIELDS) is None, (topic, i)


@pytest.mark.parametrize("stage", ["perception", "mapper", "subgoal", "planner"])
def test_stage_replay_reports_no_mismatch_on_a_fresh_recording(lockstep_runs, stage):
    _code, s = lockstep_runs["default"]
    report = run_stage(s["recording"], stage)
    assert report["ok"], report["first_mismatch"]
    assert report["outputs"] >= s["cycles"] and report["mismatches"] == 0


@pytest.mark.parametrize("stage,override", [
    ("perception", "safety_distance=0.35"),
    ("mapper", "hit=3"),
    ("subgoal", "alpha=0.5"),
    ("planner", "planner_params.gamma=1.0"),
])
def test_stage_replay_catches_a_changed_parameter(lockstep_runs, stage, override):
    _code, s = lockstep_runs["default"]
    report = run_stage(s["recording"], stage, overrides=[override])
    assert not report["ok"]
    assert report["mismatches"] > 0 and report["first_mismatch"]["diff"]


def test_stage_replay_command_exit_codes(lockstep_runs):
    _code, s = lockstep_runs["u_shape"]
    ok = subprocess.run([sys.executable, "-m", "antnav.cli", "replay", s["recording"], "--stage", "planner"],
                        capture_output=True, text=True, timeout=300)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    assert "0 mismatch" in ok.stdout
    bad = subprocess.run([sys.executable, "-m", "antnav.cli", "replay", s["recording"], "--stage", "subgoal",
                          "--param", "beta=9", "--json"], capture_output=True, text=True, timeout=300)
    assert bad.returncode == 1
    assert json.loads(bad.stdout)["mismatches"] > 0


def test_plot_command_draws_any_recording(lockstep_runs, tmp_path):
    _code, s = lockstep_runs["moving"]
    out = tmp_path / "moving.png"
    res = subprocess.run([sys.executable, "-m", "antnav.cli", "plot", s["recording"], "-o", str(out)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert out.read_bytes()[:4] == b"\x89PNG" and out.stat().st_size > 20_000
