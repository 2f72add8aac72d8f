"""`antnav replay --run` over a real laser log: the CARMEN log imported, the perception, sub-goal and
planner stages run offline over it, an output for every scan, the same outputs twice, and stage
replay of the result with no mismatch."""
from __future__ import annotations

import numpy as np
import pytest

from antnav.importers.cli import import_carmen
from antnav.tools.offline import run_offline
from antnav.tools.stage_replay import TIMING_FIELDS, ReplayError, first_difference, load_recording, run_stage

STAGES = ["perception", "subgoal", "planner"]
GOAL = (10.0, 20.0)  # inside the building the log walks through (odometry frame)


@pytest.fixture(scope="module")
def runs(shared_data, tmp_path_factory):
    folder = tmp_path_factory.mktemp("offline")
    log = folder / "orebro.mcap"
    import_carmen(str(shared_data / "carmen" / "orebro-corrected.log.gz"), str(log))
    outs = []
    for k in range(2):
        out = folder / f"run{k}.mcap"
        report = run_offline(str(log), STAGES, str(out), goal=GOAL)
        outs.append((report, load_recording(str(out))[0]))
    return log, folder, outs


def test_every_scan_gets_a_grid_a_subgoal_a_path_and_a_command(runs):
    _log, _folder, outs = runs
    report, rec = outs[0]
    n_scans = len(rec["scan"])
    assert n_scans == 237 and report["fed"] == {"goal": 1, "scan": 237, "odom": 237}
    for topic in ("grid", "subgoal", "path", "cmd_vel"):
        assert len(rec[topic]) == n_scans == report["produced"][topic], topic
    assert [g.source_stamp for _t, g in rec["grid"]] == [s.stamp for _t, s in rec["scan"]]
    # the given goal is the one in force, and most steps find a sub-goal and a path to it
    assert {(sg.goal_x, sg.goal_y) for _t, sg in rec["subgoal"] if sg.status == "ok"} == {GOAL}
    assert sum(p.status == "ok" for _t, p in rec["path"]) > 0.9 * n_scans


def test_a_second_run_gives_identical_outputs(runs):
    _log, _folder, ((_r1, first), (_r2, second)) = runs
    for topic in ("grid", "subgoal", "path", "cmd_vel"):
        assert len(first[topic]) == len(second[topic])
        for (ta, a), (tb, b) in zip(first[topic], second[topic]):
            assert ta == tb and first_difference(a, b, TIMING_FIELDS) is None, topic


@pytest.mark.parametrize("stage", STAGES)
def test_stage_replay_of_the_run_reports_no_mismatch(runs, stage):
    _log, folder, _outs = runs
    report = run_stage(str(folder / "run0.mcap"), stage)
    assert report["ok"] and report["mismatches"] == 0 and report["outputs"] >= 237


def test_stage_replay_on_the_import_says_there_is_nothing_to_compare_and_offers_run(runs):
    log, _folder, _outs = runs
    with pytest.raises(ReplayError, match="holds no grid .* --run perception"):
        run_stage(str(log), "perception")


def test_bad_run_options_are_refused(runs, tmp_path):
    log, _folder, _outs = runs
    with pytest.raises(ReplayError, match="the stages are"):
        run_offline(str(log), ["perception", "mapperx"], str(tmp_path / "x.mcap"))
    with pytest.raises(ReplayError, match="STAGE.PARAM=VALUE"):
        run_offline(str(log), ["perception"], str(tmp_path / "x.mcap"), sets=["resolution=0.2"])
    with pytest.raises(ReplayError, match="resolution"):
        run_offline(str(log), ["perception"], str(tmp_path / "x.mcap"), sets=["perception.resolution=-1"])


def test_plots_of_a_real_log_draw_what_it_holds(runs, tmp_path):
    from antnav.tools.plot import distance_series, load_run, plot_moment, plot_recording, point_map

    log, folder, _outs = runs
    _robot, imported = load_run(str(log), None)
    # the import holds scans and odometry, no goal: a point map and no distance panel
    pts = point_map(imported)
    n_returns = sum(int(np.isfinite(s.ranges).sum()) for _t, s in imported["scan"])
    assert 0 < len(pts) <= n_returns and np.ptp(pts[:, 0]) > 20  # a building tens of metres across
    assert distance_series(imported, []) is None
    _robot, ran = load_run(str(folder / "run0.mcap"), None)
    t, d, source = distance_series(ran, [g for _t, g in ran["goal"]])
    assert source == "odometry" and len(t) == len(ran["odom"]) and d.min() > 0
    for out in (plot_recording(str(log), str(tmp_path / "imported.png")),
                plot_recording(str(folder / "run0.mcap"), str(tmp_path / "run.png")),
                plot_moment(str(folder / "run0.mcap"), str(tmp_path / "at.png"), 20.0)):
        data = open(out, "rb").read()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
