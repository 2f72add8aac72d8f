"""The stack's launch profile, built from a scenario: which services, with which parameters.

`antnav sim` writes this profile and launches it; the in-process runner builds the very same
stages from the very same parameter blocks, so both run identical algorithms.

A scenario's `stack` block may hold per-service overrides: `perception`, `mapper`, `subgoal`,
`follower`, `motor`, and `planners: {<name>: {...}}` (the parameter block of each planner).

With `emulate_devices` (real time only) the simulator hosts an RPLIDAR and a ROSArduinoBridge
controller on ptys under `device_dir`, and the lidar and motor services use their serial
backends (`rplidar`, `serial`) on those ports instead of their `sim` backends.
"""
from __future__ import annotations

from typing import Any

from antnav.launch.registry import service_class
from antnav.services.sim.scenario import Scenario

PIPELINE = ("lidar", "motor", "odometry", "perception", "mapper", "subgoal", "planner")


def stack_params(scenario: Scenario, planner: str = "improved_aco", lockstep: bool = False,
                 seed: int = 0, scenario_ref: str | None = None, emulate_devices: bool = False,
                 device_dir: str | None = None) -> dict[str, dict[str, Any]]:
    """Parameter block of every service of the simulated stack (recorder excluded)."""
    if emulate_devices and lockstep:
        raise ValueError("emulated devices run in real time only; lockstep cannot be combined with them")
    stack = dict(scenario.stack or {})
    robot = scenario.robot
    perception = {"robot_radius": robot.radius, **dict(stack.get("perception") or {})}
    perception["pairing"] = "wait" if lockstep else "latest"
    follower = {"v_max": robot.v_max, "omega_max": min(robot.omega_max, 1.5), **dict(stack.get("follower") or {})}
    planners = dict(stack.get("planners") or {})
    motor = {"backend": "sim", "wheel_radius": robot.wheel_radius, "wheel_base": robot.wheel_base,
             "max_forward": robot.v_max, "max_omega": robot.omega_max, **dict(stack.get("motor") or {})}
    sim = {"scenario": scenario_ref or str(scenario.source or scenario.name), "lockstep": lockstep, "seed": seed,
           "wait_for": list(PIPELINE) + ["recorder"]}
    lidar: dict[str, Any] = {"backend": "sim"}
    if emulate_devices:
        from antnav.services.sim.emulators.hosted import PID_RATE_HZ, device_lidar_beams, device_paths

        ports = device_paths(device_dir or "")
        sim.update({"emulate_devices": True, "device_dir": device_dir})
        # The device measures what the scenario's LiDAR does; a pty has no DTR line for the motor.
        # A revolution reaches the stack one period after its sweep began: stamped with its first
        # sample and paired with the odometry of that time, it is drawn from the pose it was taken at
        # (the newest odometry would be up to a period late, and smear obstacles while turning).
        lidar = {"backend": "rplidar", "port": ports.lidar, "motor": "none", "beams": device_lidar_beams(scenario),
                 "range_min": scenario.lidar.range_min, "range_max": scenario.lidar.range_max, "stamp": "start"}
        perception["pairing"] = "wait"
        # The emulated firmware counts the robot's encoder ticks; no bootloader wait on a pty.
        motor.update({"backend": "serial", "port": ports.motor, "boot_wait_s": 0.0,
                      "ticks_per_rev": float(robot.ticks_per_rev), "pid_rate_hz": PID_RATE_HZ})
    return {
        "sim": sim,
        "lidar": lidar,
        "motor": motor,
        "odometry": {"wheel_radius": robot.wheel_radius, "wheel_base": robot.wheel_base,
                     "ticks_per_rev": float(robot.ticks_per_rev),
                     "initial_pose": [scenario.start.x, scenario.start.y, scenario.start.yaw]},
        "perception": perception,
        "mapper": mapper_params(perception, stack, lockstep),
        "subgoal": subgoal_params(stack, lockstep),
        "planner": {"planner": planner, "planner_params": dict(planners.get(planner) or {}), "follower": follower},
    }


# -- the mapper and the sub-goal's map input (docs/mapper.md) ---------------------------------
# The mapper's memory shares perception's lattice and margin; in lockstep it publishes a map per
# scan and the sub-goal waits for the map of each grid's scan (exact), in real time it publishes
# at 2 Hz and the sub-goal uses the newest map.
_SHARED_WITH_PERCEPTION = ("resolution", "robot_radius", "safety_distance", "expansion_metric", "max_range")


def mapper_params(perception: dict, stack: dict, lockstep: bool) -> dict[str, Any]:
    shared = {k: perception[k] for k in _SHARED_WITH_PERCEPTION if k in perception}
    return {**shared, "publish_period_s": 0.0 if lockstep else 0.5, **dict(stack.get("mapper") or {})}


def subgoal_params(stack: dict, lockstep: bool) -> dict[str, Any]:
    return {"map_pairing": "wait" if lockstep else "latest", **dict(stack.get("subgoal") or {})}


def sim_profile(scenario: Scenario, planner: str, lockstep: bool, seed: int, record_path: str, port: int,
                robot_name: str = "sim", scenario_ref: str | None = None, emulate_devices: bool = False,
                device_dir: str | None = None) -> dict:
    """A launch profile (deploy/ format) for the whole simulated stack on 127.0.0.1:`port`."""
    params = stack_params(scenario, planner, lockstep, seed, scenario_ref, emulate_devices, device_dir)
    clock = ["--clock", "stamps"] if lockstep else []
    services: dict[str, dict] = {}
    for name, block in params.items():
        services[name] = {"host": service_class(name).host,
                          "params": block, "args": clock + (["--seed", str(seed)] if name == "planner" else [])}
    services["recorder"] = {"host": "laptop", "params": {"path": record_path}, "restart": True}
    return {"robot": robot_name,
            "zenoh": {"router": f"tcp/127.0.0.1:{port}", "listen": "tcp/127.0.0.1:0", "multicast": False},
            "restart": {"enabled": True, "backoff_s": 0.5, "max_backoff_s": 4.0, "max_restarts": 5},
            "services": services}
