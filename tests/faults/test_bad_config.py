"""Bad configuration is refused before anything starts: one line on stderr, exit code 2, no process.

`antnav sim` (flags and scenarios), `antnav launch` (profiles) and `antnav run` (one service) with
each of the bad configurations of the fault-tolerance issue. Most are run in this process (they
must end before starting anything); a few as programs, which must leave no process behind.
"""
from __future__ import annotations

import socket
from pathlib import Path

import pytest
import yaml

from antnav.services.sim.scenario import SCENARIO_DIR

from ..netutil import free_port
from .cliutil import assert_one_line_error, call_cli, left_behind, new_marker, run_cli

DEFAULT = yaml.safe_load((SCENARIO_DIR / "default.yaml").read_text())


@pytest.fixture
def busy_port():
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        sock.listen()
        yield sock.getsockname()[1]


def scenario_file(tmp_path: Path, changes: dict) -> str:
    data = {**DEFAULT, **changes}
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


SCENARIOS = {
    "a typo in the stack block": ({"stack": {"perceptoin": {"resolution": 0.1}}}, "stack.perceptoin"),
    "a planner block for no planner": ({"stack": {"planners": {"acoo": {}}}}, "stack.planners.acoo"),
    "2,000,000 beams": ({"lidar": {**DEFAULT["lidar"], "beams": 2_000_000}}, "lidar.beams"),
    "the goal inside an obstacle": ({"goal": {"x": 2.0, "y": 0.2}}, "goal"),
    "the start inside an obstacle": ({"start": {"x": 3.8, "y": -0.9}}, "start"),
    "a motor deadline of 1000 s": ({"stack": {**DEFAULT["stack"], "motor": {"deadline_s": 1000}}}, "deadline_s"),
    "a motor deadline of abc": ({"stack": {**DEFAULT["stack"], "motor": {"deadline_s": "abc"}}}, "deadline_s"),
    "a grid of a million cells a side": ({"stack": {"perception": {"resolution": 0.000001}}}, "grid"),
    "a scenario named a/b": ({"name": "a/b"}, "name"),
}


@pytest.mark.parametrize("case", sorted(SCENARIOS))
def test_antnav_sim_refuses_a_bad_scenario(tmp_path, case, monkeypatch):
    changes, word = SCENARIOS[case]
    monkeypatch.chdir(tmp_path)
    code, _out, err = call_cli("sim", "--scenario", scenario_file(tmp_path, changes), "--no-plot")
    assert_one_line_error(err, code, 2, word)
    assert list(tmp_path.iterdir()) == [tmp_path / "bad.yaml"]  # no recording, no folder


def test_antnav_sim_refuses_a_start_or_goal_outside_the_map(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    arena = SCENARIO_DIR / "empty-16-16.map"
    base = {"name": "off_map", "map": {"movingai": str(arena), "cell_size": 0.5}, "time_limit_s": 30}
    for start, goal, word in (({"x": -3.0, "y": 1.0}, {"x": 4.0, "y": 4.0}, "start"),
                              ({"x": 1.0, "y": 1.0}, {"x": 40.0, "y": 4.0}, "goal")):
        path = tmp_path / "off.yaml"
        path.write_text(yaml.safe_dump({**base, "start": start, "goal": goal}))
        code, _out, err = call_cli("sim", "--scenario", str(path), "--no-plot")
        assert_one_line_error(err, code, 2, "outside the map")
        assert word in err


@pytest.mark.parametrize("flags,word", [
    (["--planner", "nope"], "--planner"),
    (["--robot", "bad/name"], "--robot"),
    (["--scenario", "a/b"], "a/b"),
    (["--scenario", "nope"], "nope"),
])
def test_antnav_sim_refuses_bad_flags(tmp_path, monkeypatch, flags, word):
    monkeypatch.chdir(tmp_path)
    code, _out, err = call_cli("sim", *flags, "--no-plot")
    assert_one_line_error(err, code, 2, word)
    assert list(tmp_path.iterdir()) == []


def test_antnav_sim_refuses_a_port_in_use_and_an_existing_recording(tmp_path, monkeypatch, busy_port):
    monkeypatch.chdir(tmp_path)
    code, _out, err = call_cli("sim", "--port", str(busy_port), "--no-plot")
    assert_one_line_error(err, code, 2, "in use")
    (tmp_path / "earlier.mcap").write_bytes(b"an earlier run")
    code, _out, err = call_cli("sim", "--record", "earlier.mcap", "--no-plot")
    assert_one_line_error(err, code, 2, "exists")
    assert (tmp_path / "earlier.mcap").read_bytes() == b"an earlier run"


def profile_file(tmp_path: Path, **changes) -> str:
    data = {"robot": "badcfg", "zenoh": {"router": f"tcp/127.0.0.1:{free_port()}", "multicast": False},
            "services": {"odometry": {"host": "robot"}, "motor": {"host": "robot", "params": {"backend": "sim"}}}}
    for key, value in changes.items():
        if key == "services":
            data["services"] = {**data["services"], **value}
        else:
            data[key] = value
    path = tmp_path / "profile.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


PROFILES = {
    "an unknown service": ({"services": {"nope": {}}}, "services.nope"),
    "a misspelt parameter": ({"services": {"motor": {"params": {"deadlin_s": 0.3}}}}, "deadlin_s"),
    "a motor deadline of abc": ({"services": {"motor": {"params": {"deadline_s": "abc"}}}}, "deadline_s"),
    "a router address of garbage": ({"zenoh": {"router": "garbage"}}, "garbage"),
    "a robot named bad/name": ({"robot": "bad/name"}, "bad/name"),
    "a bad argument": ({"services": {"odometry": {"args": ["--seed", "x"]}}}, "--seed"),
}


@pytest.mark.parametrize("case", sorted(PROFILES))
def test_antnav_launch_refuses_a_bad_profile(tmp_path, case):
    changes, word = PROFILES[case]
    code, _out, err = call_cli("launch", profile_file(tmp_path, **changes), "--table-period", "0")
    assert_one_line_error(err, code, 2, word)


def test_antnav_launch_refuses_a_router_port_in_use(tmp_path, busy_port):
    path = profile_file(tmp_path, zenoh={"router": f"tcp/127.0.0.1:{busy_port}"})
    code, _out, err = call_cli("launch", path, "--table-period", "0")
    assert_one_line_error(err, code, 2, "in use")


@pytest.mark.parametrize("argv,word", [
    (["run", "odometry", "--connect", "garbage"], "garbage"),
    (["run", "perception", "--robot", "bad/name"], "bad/name"),
    (["run", "nope"], "nope"),
])
def test_antnav_run_refuses_bad_flags(argv, word):
    code, _out, err = call_cli(*argv)  # (refused while the flags are parsed: nothing is opened)
    assert_one_line_error(err, code, 2, word)


def test_programs_fail_at_once_and_leave_no_process(tmp_path, busy_port):
    cases = [
        (["sim", "--planner", "nope", "--no-plot"], "--planner"),
        (["launch", profile_file(tmp_path, services={"nope": {}}), "--table-period", "0"], "services.nope"),
        (["run", "motor", "--param", "deadline_s=abc", "--multicast", "off", "--listen", "tcp/127.0.0.1:0"],
         "deadline_s"),
        (["run", "odometry", "--multicast", "off", "--listen", f"tcp/127.0.0.1:{busy_port}"], "in use"),
    ]
    for argv, word in cases:
        marker = new_marker()
        res = run_cli(*argv, cwd=tmp_path, marker=marker, timeout=180)
        assert_one_line_error(res.stderr, res.returncode, 2, word)
        assert not left_behind(marker), argv
