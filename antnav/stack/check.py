"""Checks of an `antnav sim` run before anything starts.

The flags (planner name, robot name, router port), the scenario (its `stack:` block names only
blocks the stack reads, and planners that exist; its start and goal are places the robot can
be) and then the very launch profile the run would start, through the launcher's checks
(antnav.launch.check: every service's parameters as the service builds them, the motor's
deadline limit, the grid size, the recording that must not be overwritten). A problem is one
line on stderr and exit code 2; no process is started.
"""
from __future__ import annotations

import os
import sys
import tempfile

from antnav.launch.check import MAX_GRID_SIDE, check_port_free, check_profile, perception_grid_side
from antnav.launch.profile import dump_profile, parse_profile
from antnav.messages.keys import check_name
from antnav.services.runtime.config import ConfigError
from antnav.services.sim.scenario import Scenario, ScenarioError

# The blocks of a scenario's `stack:` that antnav.stack.profile.stack_params reads.
STACK_BLOCKS = ("follower", "motor", "perception", "planners", "subgoal")


def check_stack_block(scenario: Scenario) -> None:
    from antnav.services.planner.registry import planner_names

    stack = dict(scenario.stack or {})
    for key in stack:
        if key not in STACK_BLOCKS:
            raise ScenarioError(f"stack.{key}: unknown block (the stack reads {', '.join(STACK_BLOCKS)})")
    for name in dict(stack.get("planners") or {}):
        if name not in planner_names():
            raise ScenarioError(f"stack.planners.{name}: no such planner (known: {', '.join(planner_names())})")


def check_sim_args(args, scenario: Scenario) -> None:
    """ConfigError / ScenarioError (one line) for the first problem of an `antnav sim` run."""
    from antnav.services.planner.registry import planner_names
    from antnav.services.sim.world import check_placement
    from antnav.stack.profile import sim_profile

    if args.planner not in planner_names():
        raise ConfigError(f"--planner: {args.planner!r} is not a planner (one of {', '.join(planner_names())})")
    try:
        check_name(args.robot, "robot")
    except ValueError as exc:
        raise ConfigError(f"--robot: {exc}") from None
    if not 0 <= args.port <= 65535:
        raise ConfigError(f"--port: {args.port} is not a port (0..65535)")
    if args.port:
        check_port_free("127.0.0.1", args.port, "--port")
    if args.wall_limit is not None and not args.wall_limit > 0:
        raise ConfigError(f"--wall-limit: must be > 0 s, got {args.wall_limit}")
    from antnav.services.runtime.mcapfile import parts_of

    if any(os.path.exists(p) for p in parts_of(args.record)):
        raise ConfigError(f"--record: {args.record} exists; a recording is never overwritten (give another "
                          f"--record, or move the old one away)")
    check_stack_block(scenario)
    check_placement(scenario)
    emulate = bool(getattr(args, "emulate_devices", False))
    with tempfile.TemporaryDirectory(prefix="antnav-check-") as work:
        ref = str(scenario.source) if scenario.source else scenario.name
        profile = sim_profile(scenario, args.planner, args.lockstep, args.seed, os.path.abspath(args.record),
                              args.port, args.robot, ref, emulate, os.path.join(work, "dev") if emulate else None)
        path = os.path.join(work, "profile.yaml")
        dump_profile(profile, path)
        check_profile(parse_profile(path))
        from antnav.services.perception.service import stage_from_params

        params = stage_from_params(profile["services"]["perception"]["params"]).params
        side = perception_grid_side(params, scenario.lidar.range_max)
        if side is not None and side > MAX_GRID_SIDE:
            raise ConfigError(f"perception: a grid of {side} x {side} cells is over the limit of {MAX_GRID_SIDE} per "
                              f"side (resolution {params.resolution} m, range {params.max_range or scenario.lidar.range_max} m)")


def check_sim_run(args, scenario: Scenario) -> int:
    """0 when the run can start; else the problem on one line of stderr, and exit code 2."""
    try:
        check_sim_args(args, scenario)
    except ValueError as exc:  # ConfigError, ScenarioError
        print(f"antnav sim: {(str(exc).splitlines() or ['invalid configuration'])[0]}", file=sys.stderr)
        return 2
    return 0
