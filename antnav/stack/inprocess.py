"""The whole stack in one process, in lockstep: the same stages and parameters as `antnav sim --lockstep`.

No transport: the declared stages (antnav/stages.py) are wired by their topics in a `Pipeline`, and each
cycle feeds them what the simulator publishes (wheel ticks, goal, scan), with `now` = the newest
stamp, exactly as the services see it under `--clock stamps`; the commands that come out drive the
motor stage and the world. A lockstep run
over Zenoh must give the same trajectory; the tests hold the two to that.

A run ends where the simulator ends it (goal, collision, time limit), after ``max_cycles``, or
when ``stop`` (called with each cycle's SimState) names a reason: the run then ends at that
state, and the summary's ``reason`` is the one ``stop`` gave (the benchmark's ``stalled``).
``sim`` overrides simulator parameters (e.g. ``{"reached_at": "rest"}``: judge where the robot stops).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

from antnav.messages import CmdVel, SimState, WheelTicks
from antnav.services.motor.service import MotorParams, MotorStage
from antnav.services.runtime.params import build_params
from antnav.services.runtime.stage import Pipeline
from antnav.services.sim.scenario import Scenario, load_scenario
from antnav.services.sim.service import SimCore, SimParams

from .profile import stack_params
from antnav.stages import STAGES

RECORDED = ("grid", "map", "subgoal", "path", "cmd_vel", "event")  # the outputs a run keeps


@dataclass
class InProcessRun:
    summary: dict
    states: list = field(default_factory=list)  # SimState per cycle, as the sim service publishes them
    outputs: dict = field(default_factory=dict)  # topic -> list of messages (RECORDED)
    plan_infos: list = field(default_factory=list)  # PlanResult.info of every planner call, in order


def run_inprocess(scenario: Scenario | str, planner: str = "improved_aco", seed: int = 0,
                  max_cycles: int | None = None,
                  stop: Callable[[SimState], str | None] | None = None,
                  sim: dict | None = None) -> InProcessRun:
    scn = load_scenario(scenario) if isinstance(scenario, str) else scenario
    params = stack_params(scn, planner, lockstep=True, seed=seed)
    sim_params = dict(params["sim"])
    sim_params.pop("wait_for")
    sim_params.pop("scenario")
    sim_params.update(sim or {})  # overrides of the simulator's parameters (SimParams)
    core = SimCore(scn, build_params(SimParams, sim_params, "sim"))
    motor = MotorStage(build_params(MotorParams, params["motor"], "motor"))
    pipeline = Pipeline.build(STAGES.values(), params, seed)
    run = InProcessRun(summary={}, outputs={topic: [] for topic in RECORDED})
    pipeline.stage("planner").plan_infos = run.plan_infos  # the benchmark's per-plan records
    cycles = 0
    stopped = None
    while True:
        stamp = core.sim_stamp()
        ticks = core.ticks_msg(stamp)
        run.states.append(core.state_msg(stamp))
        if stop is not None:
            stopped = stop(run.states[-1])
            if stopped:
                break
        # what the sim publishes this cycle, in the order the services see it: the motor service
        # republishes the simulator's counts on wheel_ticks (same stamp and counts), then goal, scan
        inputs = [WheelTicks(stamp=ticks.stamp, left=ticks.left, right=ticks.right), core.goal_msg(stamp),
                  core.scan_msg(stamp)]
        wheels = None
        for msg in inputs:
            for out in pipeline.feed(msg, stamp):
                if out.TOPIC in run.outputs:
                    run.outputs[out.TOPIC].append(out)
                if isinstance(out, CmdVel):
                    if motor.expired(stamp):
                        core.wheels = (0.0, 0.0)
                    wheels = motor.command(out, stamp)
        if wheels is not None:
            core.wheels = wheels
        core.advance(core.scan_period)
        cycles += 1
        if core.finished() is not None or (max_cycles is not None and cycles >= max_cycles):
            run.states.append(core.state_msg(core.sim_stamp()))
            break
    run.summary = core.summary()
    if stopped:
        run.summary["reason"] = stopped
    return run
