"""`antnav bench run` in the grid world: the files, the records, a report made from results.json alone.

The acceptance command (room-32-32-4, ``--count 20``) scaled down to three rows so that the test
stays small; docs/benchmarks.md has the figures of the full one.
"""
from __future__ import annotations

import json
import re
import shlex
import signal

import pytest

from antnav.bench import report, run
from antnav.services.planner.registry import planner_names
from antnav.services.sim.movingai import read_scen

PNG = b"\x89PNG\r\n\x1a\n"
FIELDS = ("scenario", "map", "scen_row", "planner", "settings", "seed", "reached", "reason", "collisions",
          "path_length_m", "optimal_length_m", "corners", "steps", "time_s", "plan_ms_p50", "plan_ms_p99",
          "min_clearance_m")


def _room(shared_data):
    root = shared_data / "movingai"
    return str(root / "room-32-32-4.map"), str(root / "room-32-32-4-random-1.scen")


@pytest.fixture(scope="module")
def room(tmp_path_factory, shared_data):
    out = tmp_path_factory.mktemp("room")
    map_path, scen = _room(shared_data)
    assert run.main(["--movingai", map_path, scen, "--count", "3", "--cell", "1", "--out", str(out)]) == 0
    return out


def _doc(folder):
    return json.loads((folder / "results.json").read_text())


def test_files_are_written(room):
    for name in ("results.json", "results.jsonl", "report.md", "success_length.png", "convergence.png",
                 "trajectories-room-32-32-4-gridworld.png", "distance-room-32-32-4-gridworld.png"):
        assert (room / name).stat().st_size > 0, name
    for png in room.glob("*.png"):
        assert png.read_bytes()[:8] == PNG
    for title in re.findall(r"- (.*?): !\[", (room / "report.md").read_text()):
        assert title  # every figure is listed with the title that says what it shows


def test_one_record_per_run_with_the_fields(room, shared_data):
    doc = _doc(room)
    runs = doc["runs"]
    assert len(runs) == doc["planned_runs"] == 3 * len(planner_names())
    assert {r["planner"] for r in runs} == set(planner_names())  # every planner the registry knows
    entries = read_scen(_room(shared_data)[1])
    for r in runs:
        for key in FIELDS:
            assert key in r, key
        assert r["mode"] == "gridworld" and r["map"] == "room-32-32-4.map" and r["time_s"] is None
        assert r["optimal_length_m"] == pytest.approx(entries[r["scen_row"]].optimal_length)
        assert r["min_clearance_m"] >= 0.5  # a point robot at cell centres, never in a blocked cell
        assert 0.0 <= r["cpu_s"] <= r["wall_s"] + 0.05  # one process's CPU over the run: never more than its wall time
        if r["reached"]:
            # the .scen optimum is exact for 8-connected moves without corner cutting
            assert r["length_ratio"] >= 1.0 - 1e-9
            assert r["plan_ms_p50"] <= r["plan_ms_p99"]
        else:
            assert r["reason"] in ("collision", "no_subgoal", "no_plan", "step_limit") and r["detail"]


def _reached_in_report(text: str) -> tuple[int, int]:
    total = int(re.search(r"\*\*Reached: (\d+) of \d+ runs\.\*\*", text).group(1))
    section = text.split("## All gridworld runs, per planner", 1)[1].split("\n## ", 1)[0]
    rows = [ln.split("|") for ln in section.splitlines() if ln.startswith("| ") and not ln.startswith("| planner")]
    return total, sum(int(cells[4]) for cells in rows)


def test_report_counts_the_reached_records_and_is_made_from_the_json_alone(room):
    first = (room / "report.md").read_text()
    reached = sum(r["reached"] for r in _doc(room)["runs"])
    assert _reached_in_report(first) == (reached, reached)
    for f in [room / "report.md", *room.glob("*.png")]:
        f.unlink()
    (room / "results.jsonl").unlink()  # only results.json is left
    assert report.main([str(room)]) == 0
    assert (room / "report.md").read_text() == first
    assert (room / "success_length.png").read_bytes()[:8] == PNG
    failed = [r for r in _doc(room)["runs"] if not r["reached"]]
    for r in failed:
        assert f"`{r['command']}`" in first


def test_a_records_command_replays_that_run_alone(room, tmp_path):
    runs = _doc(room)["runs"]
    target = next((r for r in runs if not r["reached"]), runs[0])
    argv = shlex.split(target["command"])[3:]
    argv[argv.index("--out") + 1] = str(tmp_path / "replay")
    assert run.main(argv) == 0
    [again] = _doc(tmp_path / "replay")["runs"]
    for key in ("case", "planner", "seed", "reached", "reason", "steps", "trajectory", "path_length_m"):
        assert again[key] == target[key], key


def test_compare_runs_two_settings_on_the_same_runs(tmp_path, shared_data):
    map_path, scen = _room(shared_data)
    assert run.main(["--movingai", map_path, scen, "--rows", "5", "40", "--planners", "astar", "--seeds", "2",
                     "--compare", "subgoal.beta=1.8", "subgoal.beta=0,episode.max_steps=40",
                     "--out", str(tmp_path)]) == 0
    runs = _doc(tmp_path)["runs"]
    by = {}
    for r in runs:
        by.setdefault(r["variant"], set()).add((r["case"], r["seed"]))
    assert set(by) == {"subgoal.beta=1.8", "subgoal.beta=0,episode.max_steps=40"}
    assert by["subgoal.beta=1.8"] == by["subgoal.beta=0,episode.max_steps=40"] == {
        (c, s) for c in ("room-32-32-4#5", "room-32-32-4#40") for s in (0, 1)}
    b = [r for r in runs if r["variant"].startswith("subgoal.beta=0")]
    assert all(r["settings"] == {"subgoal.beta": 0, "episode.max_steps": 40} and r["steps"] <= 40 for r in b)
    text = (tmp_path / "report.md").read_text()
    assert "| astar | subgoal.beta=1.8 |" in text and "| astar | subgoal.beta=0,episode.max_steps=40 |" in text


def test_the_subgoal_distance_and_the_freespace_reference_run_like_any_setting_and_planner(tmp_path, shared_data):
    map_path, scen = _room(shared_data)
    assert run.main(["--movingai", map_path, scen, "--rows", "40", "--planners", "astar", "freespace",
                     "--set", "subgoal.distance=euclidean", "--out", str(tmp_path)]) in (0, 1)
    runs = _doc(tmp_path)["runs"]
    assert {r["planner"] for r in runs} == {"astar", "freespace"}
    assert all(r["settings"] == {"subgoal.distance": "euclidean"} for r in runs)
    assert all(r["reached"] for r in runs if r["planner"] == "freespace")  # the reference needs no sub-goal


@pytest.mark.parametrize("args,message", [
    (["--planners", "nosuch"], "unknown planner 'nosuch'"),
    (["--set", "subgoal.nosuch=1"], "subgoal: unknown parameter(s) nosuch"),
    (["--set", "subgoal.alpha=-1"], "alpha"),
    (["--set", "perception.resolution=0.2"], "no stage 'perception' in gridworld mode"),
    (["--rows", "100000"], "row 100000 is outside"),
])
def test_bad_arguments_are_one_line_and_exit_2(tmp_path, shared_data, capsys, args, message):
    map_path, scen = _room(shared_data)
    assert run.main(["--movingai", map_path, scen, "--count", "1", "--out", str(tmp_path), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err and "Traceback" not in err
    assert not (tmp_path / "results.json").exists()


def test_gridworld_needs_a_grid_map(tmp_path, capsys):
    assert run.main(["--scenarios", "default", "--mode", "gridworld", "--out", str(tmp_path)]) == 2
    assert "gridworld mode runs on a grid map" in capsys.readouterr().err


def test_a_scen_file_of_trivial_rows_is_skipped_and_said(tmp_path, shared_data, capsys):
    root = shared_data / "movingai"
    empty = [str(root / "empty-16-16.map"), str(root / "empty-16-16-random-1.scen")]
    assert run.main(["--movingai", *empty, "--out", str(tmp_path / "a")]) == 2
    assert "nothing to run: empty-16-16-random-1.scen: every row is trivial" in capsys.readouterr().err
    map_path, scen = _room(shared_data)
    assert run.main(["--movingai", *empty, "--movingai", map_path, scen, "--count", "1", "--planners", "astar",
                     "--out", str(tmp_path / "b")]) == 0
    doc = _doc(tmp_path / "b")
    assert [r["map"] for r in doc["runs"]] == ["room-32-32-4.map"]
    assert doc["skipped"] == ["empty-16-16-random-1.scen: every row is trivial"]
    assert "skipped: empty-16-16-random-1.scen" in (tmp_path / "b" / "report.md").read_text()


def _interrupted_inside_a_kernel(_task):
    """What Ctrl-C in a numba kernel looks like to the caller: the SIGINT handler has run (and
    raised), and the kernel's dispatcher reports the pending exception as a SystemError."""
    try:
        run._stop_once(None, None)
    except KeyboardInterrupt:
        pass
    raise SystemError("CPUDispatcher(<function _search>) returned a result with an exception set")


def test_an_interrupt_inside_a_kernel_stops_the_runs_and_is_no_error_record(tmp_path, shared_data, monkeypatch):
    map_path, scen = _room(shared_data)
    tasks, _header, _planners = run.build_tasks(run.build_parser().parse_args(
        ["--movingai", map_path, scen, "--rows", "5", "40", "--planners", "astar", "--out", str(tmp_path)]))
    assert len(tasks) == 2
    monkeypatch.setitem(run.RUNNERS, tasks[0].mode, _interrupted_inside_a_kernel)
    records, handler = [], signal.getsignal(signal.SIGINT)
    with pytest.raises(KeyboardInterrupt):
        run.run_tasks(tasks, 1, records.append)
    assert records == []  # neither an "error" record for the stopped run nor a start of the next one
    assert signal.getsignal(signal.SIGINT) is handler  # the caller's handler is back
    # a failure that is not an interrupt stays one run's error record, and the runs go on
    monkeypatch.setitem(run.RUNNERS, tasks[0].mode, lambda _task: 1 / 0)
    run.run_tasks(tasks, 1, records.append)
    assert [r["reason"] for r in records] == ["error", "error"]
    assert records[0]["detail"].startswith("ZeroDivisionError")
