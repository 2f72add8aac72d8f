"""``antnav bench sim``: ray-cast latency and lockstep world rate, against their targets.

Generates a 50-obstacle scenario (boxes, rotated boxes and circles scattered over a
20 m square around the robot, 720 beams over 360 degrees, 8 m range), times the ray
cast alone (p50 / p99 over many sweeps), then times lockstep world steps
(``world.step`` followed by ``world.scan``, as the sim service does per command) on
that scenario and on the paper's Moving AI map. Every loop is bounded in count and
in wall time so that the benchmark never hogs a shared machine.
"""
from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from antnav.services.sim.raycast import cast_rays
from antnav.services.sim.scenario import load_scenario, scenario_from_dict
from antnav.services.sim.world import World

from .targets import exit_code

RAYCAST_P50_TARGET_S = 1e-3  # brief: 720 beams, 50 obstacles, p50 <= 1 ms
STEPS_PER_S_TARGET = 500.0  # lockstep: far above any real-time scan rate (5-10 Hz)
_MAX_WALL_S = 5.0  # per measured loop


def generated_scenario(n_obstacles: int = 50, seed: int = 0):
    """``n_obstacles`` shapes scattered over a 20 m square, none within 1 m of the robot at the origin."""
    rng = np.random.default_rng(seed)
    obstacles = []
    while len(obstacles) < n_obstacles:
        x, y = rng.uniform(-10.0, 10.0, size=2)
        if math.hypot(x, y) < 1.5:
            continue
        kind = len(obstacles) % 3
        if kind == 2:
            obstacles.append({"type": "circle", "center": [float(x), float(y)],
                              "radius": float(rng.uniform(0.1, 0.5))})
        else:
            obstacles.append({"type": "box", "center": [float(x), float(y)],
                              "size": [float(v) for v in rng.uniform(0.2, 1.0, size=2)],
                              "yaw": float(rng.uniform(-math.pi, math.pi)) if kind == 1 else 0.0})
    return scenario_from_dict({
        "name": f"bench{n_obstacles}",
        "description": "generated benchmark scenario",
        "start": {"x": 0.0, "y": 0.0},
        "goal": {"x": 9.0, "y": 9.0},
        "obstacles": obstacles,
        "lidar": {"beams": 720, "fov_deg": 360, "range_max": 8.0},
    })


def _percentiles(samples: list[float]) -> tuple[float, float]:
    a = np.asarray(samples)
    return float(np.percentile(a, 50)), float(np.percentile(a, 99))


def bench_raycast(world: World, sweeps: int = 2000) -> dict:
    g = world.static
    angles = world.beam_angles
    x, y, _ = world.pose
    cast_rays(x, y, angles, g.segments, g.circles, world.lidar.range_max)  # compile / load cache
    times = []
    deadline = time.perf_counter() + _MAX_WALL_S
    rng = np.random.default_rng(1)
    for _ in range(sweeps):
        yaw = float(rng.uniform(-math.pi, math.pi))
        t0 = time.perf_counter()
        cast_rays(x, y, angles + yaw, g.segments, g.circles, world.lidar.range_max)
        times.append(time.perf_counter() - t0)
        if t0 > deadline:
            break
    p50, p99 = _percentiles(times)
    return {"beams": int(angles.size), "segments": int(g.segments.shape[0]),
            "circles": int(g.circles.shape[0]), "sweeps": len(times), "p50_s": p50, "p99_s": p99}


def bench_lockstep(world: World, steps: int = 2000, dt: float = 0.1) -> dict:
    r = world.robot.wheel_radius
    # Drive a slow circle so that the robot keeps moving without leaving the obstacle field.
    wl, wr = 0.15 / r, 0.25 / r
    world.step(dt, wl, wr)
    world.scan()
    n = 0
    t0 = time.perf_counter()
    deadline = t0 + _MAX_WALL_S
    while n < steps and time.perf_counter() < deadline:
        world.step(dt, wl, wr)
        world.scan()
        n += 1
    elapsed = time.perf_counter() - t0
    return {"steps": n, "steps_per_s": n / elapsed if elapsed > 0 else math.inf,
            "segments": int(world.static.segments.shape[0]),
            "moving": len(world.scenario.moving_obstacles)}


def run() -> dict:
    world = generated_scenario()
    ray = bench_raycast(World(world, seed=0))
    lock = bench_lockstep(World(world, seed=0))
    lock_paper = bench_lockstep(World(load_scenario("paper_sim"), seed=0))
    lock_moving = bench_lockstep(World(load_scenario("moving"), seed=0))
    return {
        "raycast": {**ray, "target_p50_s": RAYCAST_P50_TARGET_S,
                    "ratio_p50_vs_target": ray["p50_s"] / RAYCAST_P50_TARGET_S},
        "lockstep_generated50": {**lock, "target_steps_per_s": STEPS_PER_S_TARGET,
                                 "ratio_vs_target": lock["steps_per_s"] / STEPS_PER_S_TARGET},
        "lockstep_paper_sim": {**lock_paper, "target_steps_per_s": STEPS_PER_S_TARGET,
                               "ratio_vs_target": lock_paper["steps_per_s"] / STEPS_PER_S_TARGET},
        "lockstep_moving": {**lock_moving, "target_steps_per_s": STEPS_PER_S_TARGET,
                            "ratio_vs_target": lock_moving["steps_per_s"] / STEPS_PER_S_TARGET},
    }


LOCKSTEP_CASES = (("lockstep_generated50", "generated 50 obstacles"),
                  ("lockstep_paper_sim", "paper_sim (Moving AI map)"),
                  ("lockstep_moving", "moving (2 moving obstacles)"))


def verdicts(result: dict, raycast_p50_s: float = RAYCAST_P50_TARGET_S,
             steps_per_s: float = STEPS_PER_S_TARGET) -> dict[str, bool]:
    """The ray-cast p50 and every lockstep rate of ``result`` (as ``run`` returns it) against the targets."""
    ray = result["raycast"]["p50_s"]
    out = {f"ray cast p50 {ray * 1e3:.3f} ms <= {raycast_p50_s * 1e3:g} ms": ray <= raycast_p50_s}
    for key, label in LOCKSTEP_CASES:
        rate = result[key]["steps_per_s"]
        out[f"lockstep {label}: {rate:.0f} >= {steps_per_s:.0f} steps/s"] = rate >= steps_per_s
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="antnav bench sim", description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    parser.add_argument("--check", action="store_true", help="exit 1 when a target is missed")
    args = parser.parse_args(argv)
    result = run()
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(format_text(result))
    return exit_code(verdicts(result), "antnav bench sim") if args.check else 0


def format_text(result: dict) -> str:
    lines = []
    ray = result["raycast"]
    lines.append(f"ray cast: {ray['beams']} beams, {ray['segments']} segments + {ray['circles']} circles, "
          f"{ray['sweeps']} sweeps: p50 {ray['p50_s'] * 1e3:.3f} ms, p99 {ray['p99_s'] * 1e3:.3f} ms "
          f"(target p50 <= {RAYCAST_P50_TARGET_S * 1e3:.1f} ms, ratio {ray['ratio_p50_vs_target']:.2f})")
    for key, label in LOCKSTEP_CASES:
        lock = result[key]
        lines.append(f"lockstep step+scan, {label}: {lock['steps_per_s']:.0f} steps/s over {lock['steps']} steps "
              f"(target >= {STEPS_PER_S_TARGET:.0f}, ratio {lock['ratio_vs_target']:.2f})")
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
