"""`antnav plot FILE.mcap -o OUT.png`: the map, the trajectory, sub-goals and sub-paths, moving obstacles'
tracks, and beside it the distance to the goal over time (the paper's Fig. 5b / 11).

The map comes from the recording itself: the simulator publishes its scenario (YAML and any
Moving AI map text) as an event at the start of every run.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile

import numpy as np

from antnav.services.runtime.mcapfile import McapFileError, ReadStats, iter_decoded, iter_messages


class PlotError(ValueError):
    pass


def robots_in(path: str) -> list[str]:
    robots = set()
    for channel, _message in iter_messages(path):
        parts = channel.topic.split("/")
        if len(parts) >= 3 and parts[0] == "antnav":
            robots.add(parts[1])
    return sorted(robots)


def load_run(path: str, robot: str | None, stats: ReadStats | None = None):
    if robot is None:
        found = robots_in(path)
        if not found:
            raise PlotError(f"{path}: no antnav topics in this recording")
        robot = found[0]
    run: dict[str, list] = {}
    for topic, log_time, msg in iter_decoded(path, robot, stats=stats):  # what does not decode is counted
        run.setdefault(topic, []).append((log_time, msg))
    return robot, run


def scenario_from_run(run: dict):
    """The scenario the simulator announced, rebuilt from the text carried in the recording."""
    from antnav.services.sim.scenario import load_scenario

    for _t, ev in run.get("event", []):
        if ev.kind != "scenario":
            continue
        data = ev.data
        if "yaml" in data:
            folder = tempfile.mkdtemp(prefix="antnav-plot-")
            if "map_text" in data and "map_name" in data:
                with open(os.path.join(folder, os.path.basename(str(data["map_name"]))), "w") as fh:
                    fh.write(str(data["map_text"]))
            scen_path = os.path.join(folder, "scenario.yaml")
            with open(scen_path, "w") as fh:
                fh.write(str(data["yaml"]))
            try:
                return load_scenario(scen_path)
            except Exception:
                pass
        try:
            if data.get("source") and os.path.isfile(str(data["source"])):
                return load_scenario(str(data["source"]))
            return load_scenario(str(data.get("name")))
        except ValueError:  # a scenario this installation cannot load: draw without the map
            return None
    return None


def plot_recording(path: str, out: str, robot: str | None = None, every_s: float = 2.0,
                   stats: ReadStats | None = None) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle as CirclePatch

    robot, run = load_run(path, robot, stats)
    states = [m for _t, m in run.get("sim/state", [])]
    odoms = [m for _t, m in run.get("odom", [])]
    if not states and not odoms:
        raise PlotError(f"{path}: no trajectory (neither sim/state nor odom) for robot {robot!r}")
    scenario = scenario_from_run(run)
    xs = [s.x for s in states] or [o.x for o in odoms]
    ys = [s.y for s in states] or [o.y for o in odoms]
    wide = (max(xs) - min(xs) + 2.0) > 2.5 * (max(ys) - min(ys) + 2.0)  # corridors: map above, curve below
    if wide:
        fig, (ax, ax2) = plt.subplots(2, 1, figsize=(13, 8.5), gridspec_kw={"height_ratios": [1.2, 1]})
    else:
        fig, (ax, ax2) = plt.subplots(1, 2, figsize=(15, 6.8), gridspec_kw={"width_ratios": [1.3, 1]})

    # the world
    if scenario is not None:
        from antnav.services.sim.world import World

        world = World(scenario)
        if scenario.map is not None:
            grid = ~scenario.map.grid.world_passable()
            s = scenario.map.cell_size
            h, w = grid.shape
            ax.imshow(grid, origin="lower", cmap="Greys", vmin=0, vmax=1.4, alpha=0.9,
                      extent=(-s / 2, (w - 0.5) * s, -s / 2, (h - 0.5) * s), zorder=0)
        segs, ring = world.static.segments, world.static.seg_poly
        for k in np.unique(ring):
            pts = segs[ring == k]
            poly = np.vstack([pts[:, :2], pts[-1:, 2:]])
            ax.fill(poly[:, 0], poly[:, 1], color="0.55", alpha=0.9, zorder=1, lw=0,
                    label="obstacle" if k == ring.min() else None)
        for cx, cy, r in world.static.circles:
            ax.add_patch(CirclePatch((cx, cy), r, color="0.4", zorder=1))
        g = scenario.goal
        ax.add_patch(CirclePatch((g.x, g.y), g.tolerance, fill=False, color="tab:green", lw=2, zorder=4))
        ax.plot([g.x], [g.y], marker="*", ms=16, color="tab:green", zorder=5, label="goal")
        ax.plot([scenario.start.x], [scenario.start.y], marker="o", ms=9, color="tab:blue", zorder=5, label="start")
        ax.set_title(f"{scenario.name}: trajectory, sub-goals and planned sub-paths", fontsize=10)

    # moving obstacles' tracks
    if states and states[0].movers.size:
        movers = np.stack([s.movers for s in states])
        for k in range(movers.shape[1]):
            ax.plot(movers[:, k, 0], movers[:, k, 1], ls=":", color="tab:purple", lw=1.5,
                    label="moving obstacle track" if k == 0 else None, zorder=2)
            ax.plot(movers[-1, k, 0], movers[-1, k, 1], "s", color="tab:purple", ms=8, zorder=3)

    # sub-paths and sub-goals at intervals
    paths = [m for _t, m in run.get("path", []) if m.status == "ok" and len(m.waypoints)]
    subgoals = {m.stamp: m for _t, m in run.get("subgoal", []) if m.status == "ok"}
    last = -np.inf
    shown = 0
    for p in paths:
        if (p.scan_stamp - last) / 1e9 < every_s:
            continue
        last = p.scan_stamp
        ax.plot(p.waypoints[:, 0], p.waypoints[:, 1], color="tab:orange", lw=1.3, alpha=0.85, zorder=6,
                label="planned sub-path" if shown == 0 else None)
        sg = subgoals.get(p.source_stamp)
        if sg is not None:
            ax.plot([sg.x], [sg.y], marker="*", color="tab:red", ms=10, zorder=7,
                    label="sub-goal" if shown == 0 else None)
        shown += 1

    # trajectories
    if states:
        xy = np.array([(s.x, s.y) for s in states])
        ax.plot(xy[:, 0], xy[:, 1], color="tab:blue", lw=2.2, zorder=8, label="robot (true)")
    if odoms:
        oxy = np.array([(o.x, o.y) for o in odoms])
        ax.plot(oxy[:, 0], oxy[:, 1], color="tab:cyan", lw=1, ls="--", zorder=8, label="robot (odometry)")
    collisions = [ev for _t, ev in run.get("event", []) if ev.kind == "collision"]
    for ev in collisions:
        ax.plot([ev.data.get("x", np.nan)], [ev.data.get("y", np.nan)], "x", color="red", ms=14, mew=3, zorder=9)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0) if wide else (0.0, -0.08),
              ncol=1 if wide else 4, fontsize=8, framealpha=0.85)

    # distance to goal over time (Fig. 5b / 11)
    if states:
        t0 = states[0].stamp
        t = np.array([(s.stamp - t0) / 1e9 for s in states])
        d = np.array([s.distance_to_goal for s in states])
        ax2.plot(t, d, color="tab:blue", lw=2)
        ax2.set_xlabel("time (s)")
        ax2.set_ylabel("distance to goal (m)")
        if scenario is not None:
            ax2.axhline(scenario.goal.tolerance, color="tab:green", ls="--", lw=1, label="goal tolerance")
            ax2.legend(fontsize=8)
    finished = [ev for _t, ev in run.get("event", []) if ev.kind == "run_finished"]
    verdict = ""
    if finished:
        f = finished[-1].data
        verdict = (f"{'goal reached' if f.get('reached') else 'goal NOT reached: ' + str(f.get('reason'))}, "
                   f"{f.get('collisions', 0)} collision(s), path {float(f.get('path_length_m', 0)):.2f} m, "
                   f"{float(f.get('sim_time_s', 0)):.1f} s")
    planner = paths[0].planner if paths else "?"
    ax2.set_title(f"distance to goal; planner {planner}\n{verdict}", fontsize=10)
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="antnav plot", description=__doc__.split("\n\n")[0])
    parser.add_argument("recording")
    parser.add_argument("-o", "--out", default=None, help="PNG path (default: the recording's name with .png)")
    parser.add_argument("--robot", default=None)
    parser.add_argument("--every", type=float, default=2.0, help="seconds between drawn sub-paths")
    args = parser.parse_args(argv)
    out = args.out or os.path.splitext(args.recording)[0] + ".png"
    stats = ReadStats()
    try:
        plot_recording(args.recording, out, args.robot, args.every, stats)
    except McapFileError as exc:
        print(f"antnav plot: {exc}", file=sys.stderr)
        return 2
    except (PlotError, OSError) as exc:
        print(f"antnav plot: {exc}", file=sys.stderr)
        return 1
    print(out)
    if stats.problem_line():  # drawn from what could be read; say what could not
        print(f"antnav plot: {stats.problem_line()}", file=sys.stderr)
    return 1 if stats.damaged else 0


if __name__ == "__main__":
    sys.exit(main())
