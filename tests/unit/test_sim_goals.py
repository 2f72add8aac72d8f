"""The simulator takes a newer goal from outside, and can wait for one before the run starts."""
from __future__ import annotations

import math

import pytest

from antnav.messages import Event, Goal
from antnav.services.runtime import MemoryBus, ServiceConfig, memory_service
from antnav.services.sim.scenario import load_scenario
from antnav.services.sim.service import SimCore, SimParams, SimService


def test_a_goal_with_a_higher_id_becomes_the_goal_in_force():
    core = SimCore(load_scenario("default"), SimParams(scenario="default"))
    assert core.goal_msg(0).goal_id == 1 and core.goal_msg(0).x == 7.5
    assert not core.adopt_goal(Goal(stamp=0, x=1.0, y=1.0, tolerance=0.2, goal_id=1))  # not newer
    assert not core.adopt_goal(Goal(stamp=0, x=1.0, y=1.0, tolerance=0.0, goal_id=5))  # never reachable
    assert core.adopt_goal(Goal(stamp=0, x=0.5, y=0.0, tolerance=0.6, goal_id=2))
    g = core.goal_msg(7)
    assert (g.x, g.y, g.tolerance, g.goal_id) == (0.5, 0.0, 0.6, 2)
    assert math.isclose(core.world.distance_to_goal, 0.5)  # the robot starts at the origin
    assert core.world.reached_goal and core.finished() == "reached"


def test_waiting_for_a_goal_holds_the_start_until_one_arrives():
    bus = MemoryBus()
    cfg = ServiceConfig(service="sim", robot="r", params={"scenario": "default", "lockstep": True,
                                                          "wait_for_goal": True, "start_delay_s": 0.0})
    sim, _t = memory_service(SimService, bus, cfg)
    outside = bus.transport()
    sim.tick_start()
    sim.tick_start()
    assert not sim.started and not any(k.endswith("/sim/scan") for k, _ in bus.published)
    outside.publish("antnav/r/goal", Goal(stamp=0, x=2.0, y=0.5, tolerance=0.3, goal_id=1).encode())
    sim.drain()
    sim.tick_start()
    sim.tick_start()
    assert sim.started
    goals = [Goal.decode(p) for k, p in bus.published if k == "antnav/r/goal"]
    assert (goals[-1].x, goals[-1].y, goals[-1].goal_id) == (2.0, 0.5, 1)  # republished by the sim
    events = [Event.decode(p) for k, p in bus.published if k == "antnav/r/event"]
    assert [e.kind for e in events][:2] == ["goal", "scenario"]
    assert any(k == "antnav/r/sim/scan" for k, _ in bus.published)


def test_antnav_sim_flags_put_the_wait_and_the_bridge_in_the_profile(tmp_path):
    import argparse

    from antnav.foxglove.service import BridgeParams, FoxgloveBridge
    from antnav.launch.profile import dump_profile, parse_profile
    from antnav.launch.registry import service_class
    from antnav.services.runtime.params import build_params
    from antnav.stack.profile import sim_profile
    from antnav.stack.sim import _extras

    profile = sim_profile(load_scenario("default"), "improved_aco", True, 0, str(tmp_path / "r.mcap"), 7447)
    _extras(profile, argparse.Namespace(wait_goal=True, foxglove=9001, lockstep=True))
    dump_profile(profile, str(tmp_path / "p.yaml"))
    parsed = {e.name: e for e in parse_profile(str(tmp_path / "p.yaml")).services}
    assert build_params(SimParams, parsed["sim"].params, "sim").wait_for_goal is True
    bridge = parsed["foxglove"]
    assert service_class(bridge.cls) is FoxgloveBridge
    assert build_params(BridgeParams, bridge.params, "foxglove").port == 9001
    plain = sim_profile(load_scenario("default"), "improved_aco", True, 0, str(tmp_path / "r.mcap"), 7447)
    _extras(plain, argparse.Namespace(wait_goal=False, foxglove=None, lockstep=True))
    assert "foxglove" not in plain["services"] and "wait_for_goal" not in plain["services"]["sim"]["params"]


def test_the_simulated_controller_stops_the_wheels_after_its_timeout_of_silence():
    """The motor's process can die between two set-points: the controller stops on its own (in
    the stack the restarted motor's first zero may come sooner; tests/faults/test_kills.py)."""
    import time

    from antnav.messages import WheelCmd

    bus = MemoryBus()
    cfg = ServiceConfig(service="sim", robot="r", params={"scenario": "default", "lockstep": False})
    sim, _t = memory_service(SimService, bus, cfg)
    motor = bus.transport()
    motor.publish("antnav/r/sim/wheel_cmd", WheelCmd(stamp=1, source_stamp=1, scan_stamp=1, left=3.0, right=3.0,
                                                     reason="follow").encode())
    sim.drain()
    assert sim.core.wheels == (3.0, 3.0)
    sim._controller_timeout()  # just after the command: within the timeout, the wheels go on
    assert sim.core.wheels == (3.0, 3.0)
    timeout_s = sim.params.wheel_timeout_s
    deadline = time.monotonic() + 30.0
    while sim.core.wheels != (0.0, 0.0) and time.monotonic() < deadline:
        time.sleep(0.01)
        sim._controller_timeout()
    assert sim.core.wheels == (0.0, 0.0)
    stops = [Event.decode(p) for k, p in bus.published if k == "antnav/r/event"]
    stops = [e for e in stops if e.kind == "wheel_timeout"]
    assert len(stops) == 1 and stops[0].data["silence_ms"] > timeout_s * 1e3
    assert stops[0].data["left"] == 3.0 and stops[0].data["last_command_stamp"] == 1


def test_reached_at_rest_ends_the_run_only_once_the_wheels_stop_inside_the_tolerance():
    scenario = load_scenario("default")
    entry = SimCore(scenario, SimParams(scenario="default"))
    rest = SimCore(scenario, SimParams(scenario="default", reached_at="rest"))
    for core in (entry, rest):
        core.adopt_goal(Goal(stamp=0, x=0.2, y=0.0, tolerance=0.3, goal_id=2))  # the robot is inside it
        core.wheels = (1.0, 1.0)
    assert entry.finished() == "reached"
    assert rest.finished() is None  # still driving: the run goes on
    rest.wheels = (0.0, 0.0)
    assert rest.finished() == "reached"
    with pytest.raises(ValueError, match="reached_at"):
        SimParams(reached_at="exit")
