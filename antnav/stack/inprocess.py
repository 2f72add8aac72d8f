"""The whole stack in one process, in lockstep: the same stages and parameters as `antnav sim --lockstep`.

No transport: each stage's algorithm is called in the order the messages would flow
(sim -> motor ticks -> odometry -> perception and mapper -> subgoal -> planner -> motor -> sim), with
`now` = the newest stamp, exactly as the services see it under `--clock stamps`. A lockstep run
over Zenoh must give the same trajectory; the tests hold the two to that.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from antnav.messages import WheelTicks
from antnav.services.mapper.service import stage_from_params as mapper_stage
from antnav.services.motor.service import MotorParams, MotorStage
from antnav.services.odometry.service import stage_from_params as odometry_stage
from antnav.services.perception.service import stage_from_params as perception_stage
from antnav.services.planner.service import stage_from_params as planner_stage
from antnav.services.runtime.params import build_params
from antnav.services.sim.scenario import Scenario, load_scenario
from antnav.services.sim.service import SimCore, SimParams
from antnav.services.subgoal.service import stage_from_params as subgoal_stage

from .profile import stack_params


@dataclass
class InProcessRun:
    summary: dict
    states: list = field(default_factory=list)  # SimState per cycle, as the sim service publishes them
    outputs: dict = field(default_factory=dict)  # topic -> list of messages (grid, map, subgoal, path, cmd_vel)


def run_inprocess(scenario: Scenario | str, planner: str = "improved_aco", seed: int = 0,
                  max_cycles: int | None = None) -> InProcessRun:
    scn = load_scenario(scenario) if isinstance(scenario, str) else scenario
    params = stack_params(scn, planner, lockstep=True, seed=seed)
    sim_params = dict(params["sim"])
    sim_params.pop("wait_for")
    sim_params.pop("scenario")
    core = SimCore(scn, build_params(SimParams, sim_params, "sim"))
    motor = MotorStage(build_params(MotorParams, params["motor"], "motor"))
    odo = odometry_stage(params["odometry"])
    per = perception_stage(params["perception"])
    mapper = mapper_stage(params["mapper"])
    sub = subgoal_stage(params["subgoal"])
    plan = planner_stage(params["planner"], seed)
    run = InProcessRun(summary={}, outputs={"grid": [], "map": [], "subgoal": [], "path": [], "cmd_vel": []})
    cycles = 0
    while True:
        stamp = core.sim_stamp()
        ticks = core.ticks_msg(stamp)
        run.states.append(core.state_msg(stamp))
        # the motor service republishes the simulator's counts on wheel_ticks (same stamp and counts)
        odom = odo.add_ticks(WheelTicks(stamp=ticks.stamp, left=ticks.left, right=ticks.right))
        sub.add_goal(core.goal_msg(stamp))
        scan = core.scan_msg(stamp)
        grids = (per.add_odom(odom, stamp) if odom is not None else []) + per.add_scan(scan, stamp)
        maps = (mapper.add_odom(odom, stamp) if odom is not None else []) + mapper.add_scan(scan, stamp)
        run.outputs["map"] += maps
        subgoals = [sg for m in maps for sg in sub.add_map(m, stamp)]
        outputs = []
        for grid in grids:
            run.outputs["grid"].append(grid)
            subgoals += sub.add_grid(grid, stamp)
            outputs += plan.add_grid(grid, stamp)
        for sg in subgoals:
            run.outputs["subgoal"].append(sg)
            outputs += plan.add_subgoal(sg, stamp)
        wheels = None
        for path, cmd in outputs:
            run.outputs["path"].append(path)
            run.outputs["cmd_vel"].append(cmd)
            if motor.expired(stamp):
                core.wheels = (0.0, 0.0)
            wheels = motor.command(cmd, stamp)
        if wheels is not None:
            core.wheels = wheels
        core.advance(core.scan_period)
        cycles += 1
        if core.finished() is not None or (max_cycles is not None and cycles >= max_cycles):
            run.states.append(core.state_msg(core.sim_stamp()))
            break
    run.summary = core.summary()
    return run
