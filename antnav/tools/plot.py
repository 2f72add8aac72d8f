"""`antnav plot FILE.mcap [-o OUT.png] [--at T]`: what a recording holds, as a picture.

The whole run: the map, the trajectory, goals, sub-goals and sub-paths, moving obstacles' tracks,
and beside it the distance to the goal over time (the paper's Fig. 5b / 11). For a simulated run
the map comes from the recording itself (the simulator publishes its scenario, YAML and any Moving
AI map text, as an event at the start); for a real log it is the point map of the scans placed
along the odometry, with the latest local grid. With --at T, one moment as a close-up: the scan,
the grid built from it, its sub-goal and sub-path.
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


GRID_COLOURS = ("white", "black", "0.72", "#dde6f0")  # free, occupied, expanded, unknown (common.grid codes)


def _pose_at(odoms: list, stamp: int):
    """The odometry sample nearest `stamp` (odoms sorted by stamp), or None."""
    if not odoms:
        return None
    stamps = np.fromiter((o.stamp for o in odoms), dtype=np.int64, count=len(odoms))
    k = int(np.clip(np.searchsorted(stamps, stamp), 0, len(odoms) - 1))
    if k > 0 and abs(stamps[k - 1] - stamp) <= abs(stamps[k] - stamp):
        k -= 1
    return odoms[k]


def scan_points(scan, pose) -> np.ndarray:
    """The returns of a scan in the world frame at `pose` (Eq. 1), (k, 2)."""
    from antnav.services.perception.points import beam_angles, to_world

    r = np.asarray(scan.ranges, dtype=np.float64)
    theta = beam_angles(r.size, scan.angle_min, scan.angle_increment)
    valid = np.isfinite(r) & (r >= scan.range_min) & (r <= scan.range_max)
    return to_world(r[valid], theta[valid], (pose.x, pose.y, pose.yaw))


def point_map(run: dict, max_points: int = 60000) -> np.ndarray:
    """Every scan's returns, placed at the odometry pose of its time: the map the recording implies."""
    odoms = sorted((m for _t, m in run.get("odom", [])), key=lambda o: o.stamp)
    clouds = [scan_points(s, pose) for _t, s in run.get("scan", []) if (pose := _pose_at(odoms, s.stamp))]
    if not clouds:
        return np.zeros((0, 2))
    pts = np.concatenate(clouds)
    step = max(1, len(pts) // max_points)
    return pts[::step]


def draw_grid(ax, grid, alpha: float = 0.55) -> None:
    """A Grid message as an image in its world extent, coloured by cell code."""
    from matplotlib.colors import ListedColormap

    n_rows, n_cols = grid.cells.shape
    s = grid.resolution
    ax.imshow(grid.cells, origin="lower", cmap=ListedColormap(GRID_COLOURS), vmin=-0.5, vmax=3.5, alpha=alpha,
              extent=(grid.origin_x - s / 2, grid.origin_x + (n_cols - 0.5) * s,
                      grid.origin_y - s / 2, grid.origin_y + (n_rows - 0.5) * s), zorder=2, interpolation="nearest")


def draw_world(ax, scenario) -> None:
    """The simulated world of a recorded scenario: map, obstacles, start and goal."""
    from matplotlib.patches import Circle as CirclePatch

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
    ax.plot([scenario.start.x], [scenario.start.y], marker="o", ms=9, color="tab:blue", zorder=5, label="start")


def draw_goals(ax, goals: list) -> None:
    from matplotlib.patches import Circle as CirclePatch

    for k, g in enumerate(goals):
        ax.add_patch(CirclePatch((g.x, g.y), g.tolerance, fill=False, color="tab:green", lw=2, zorder=4))
        ax.plot([g.x], [g.y], marker="*", ms=16, color="tab:green", zorder=5, label="goal" if k == 0 else None)


def distance_series(run: dict, goals: list) -> tuple[np.ndarray, np.ndarray, str] | None:
    """Time (s from the first sample) and distance to the goal: the simulator's truth where the
    recording has it, else the odometry against the goal in force; None without a goal."""
    states = [m for _t, m in run.get("sim/state", [])]
    if states:
        t0 = states[0].stamp
        return (np.array([(s.stamp - t0) / 1e9 for s in states]), np.array([s.distance_to_goal for s in states]),
                "true pose")
    odoms = [m for _t, m in run.get("odom", [])]
    if not (odoms and goals):
        return None
    goals = sorted(goals, key=lambda g: g.stamp)
    t, d = [], []
    for o in odoms:
        in_force = [g for g in goals if g.stamp <= o.stamp]
        if in_force:
            g = in_force[-1]
            t.append((o.stamp - odoms[0].stamp) / 1e9)
            d.append(float(np.hypot(g.x - o.x, g.y - o.y)))
    return (np.array(t), np.array(d), "odometry") if t else None


def plot_recording(path: str, out: str, robot: str | None = None, every_s: float = 2.0,
                   stats: ReadStats | None = None) -> str:
    """The whole recording: the world (simulated, or the point map of its scans), the latest grid,
    goals, sub-goals and sub-paths, the trajectories; and, where there is a goal, the distance to it
    over time (the paper's Fig. 5b / 11). Panels with nothing to show are left out."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    robot, run = load_run(path, robot, stats)
    states = [m for _t, m in run.get("sim/state", [])]
    odoms = [m for _t, m in run.get("odom", [])]
    if not states and not odoms:
        raise PlotError(f"{path}: no trajectory (neither sim/state nor odom) for robot {robot!r}")
    scenario = scenario_from_run(run)
    goals = [m for _t, m in run.get("goal", [])]
    if scenario is not None and not goals:
        from antnav.messages import Goal

        g = scenario.goal
        goals = [Goal(stamp=0, x=g.x, y=g.y, tolerance=g.tolerance)]
    series = distance_series(run, goals)
    xs = [s.x for s in states] or [o.x for o in odoms]
    ys = [s.y for s in states] or [o.y for o in odoms]
    wide = (max(xs) - min(xs) + 2.0) > 2.5 * (max(ys) - min(ys) + 2.0)  # corridors: map above, curve below
    if series is None:
        fig, ax = plt.subplots(1, 1, figsize=(10, 8))
        ax2 = None
    elif wide:
        fig, (ax, ax2) = plt.subplots(2, 1, figsize=(13, 8.5), gridspec_kw={"height_ratios": [1.2, 1]})
    else:
        fig, (ax, ax2) = plt.subplots(1, 2, figsize=(15, 6.8), gridspec_kw={"width_ratios": [1.3, 1]})

    if scenario is not None:
        draw_world(ax, scenario)
        title = f"{scenario.name}: trajectory, sub-goals and planned sub-paths"
    else:
        pts = point_map(run)
        if len(pts):
            ax.plot(pts[:, 0], pts[:, 1], ",", color="0.25", alpha=0.6, zorder=1)
            ax.plot([], [], "s", ms=3, color="0.25", label=f"scan returns along the odometry ({len(run['scan'])} scans)")
        grids = run.get("grid", [])
        if grids:
            draw_grid(ax, grids[-1][1])
            ax.plot([], [], "s", color=GRID_COLOURS[2], label="latest local grid (expanded: grey)")
        title = f"{os.path.basename(path)}: point map of the scans, odometry" + (", plans" if run.get("path") else "")
    draw_goals(ax, goals)
    ax.set_title(title, fontsize=10)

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
    for _t, ev in run.get("event", []):
        if ev.kind == "collision":
            ax.plot([ev.data.get("x", np.nan)], [ev.data.get("y", np.nan)], "x", color="red", ms=14, mew=3, zorder=9)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0) if wide or ax2 is None else (0.0, -0.08),
              ncol=1 if wide or ax2 is None else 4, fontsize=8, framealpha=0.85)

    if ax2 is not None:
        t, d, source = series
        ax2.plot(t, d, color="tab:blue", lw=2)
        ax2.set_xlabel("time (s)")
        ax2.set_ylabel(f"distance to goal (m, {source})")
        if goals:
            ax2.axhline(goals[-1].tolerance, color="tab:green", ls="--", lw=1, label="goal tolerance")
            ax2.legend(fontsize=8)
        finished = [ev for _t, ev in run.get("event", []) if ev.kind == "run_finished"]
        verdict = ""
        if finished:
            f = finished[-1].data
            verdict = (f"\n{'goal reached' if f.get('reached') else 'goal NOT reached: ' + str(f.get('reason'))}, "
                       f"{f.get('collisions', 0)} collision(s), path {float(f.get('path_length_m', 0)):.2f} m, "
                       f"{float(f.get('sim_time_s', 0)):.1f} s")
        planner = f"; planner {paths[0].planner}" if paths else ""
        ax2.set_title(f"distance to goal over time{planner}{verdict}", fontsize=10)
        ax2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def plot_moment(path: str, out: str, at_s: float, robot: str | None = None, stats: ReadStats | None = None) -> str:
    """One moment, `at_s` seconds after the recording's first message: the scan nearest it at its
    pose, the grid built from it, its sub-goal and sub-path, the robot's pose, as a close-up."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    robot, run = load_run(path, robot, stats)
    scans = run.get("scan", [])
    if not scans:
        raise PlotError(f"{path}: no scan for robot {robot!r}")
    t0 = min(t for items in run.values() for t, _m in items)
    target = t0 + int(at_s * 1e9)
    _t, scan = min(scans, key=lambda item: abs(item[0] - target))
    grids = [g for _t, g in run.get("grid", []) if g.source_stamp == scan.stamp]
    grid = grids[0] if grids else None
    odoms = sorted((m for _t, m in run.get("odom", [])), key=lambda o: o.stamp)
    if grid is not None:
        x, y, yaw = grid.x, grid.y, grid.yaw
    else:
        pose = _pose_at(odoms, scan.stamp)
        if pose is None:
            raise PlotError(f"{path}: no pose for the scan at {at_s} s (no grid and no odometry)")
        x, y, yaw = pose.x, pose.y, pose.yaw
    fig, ax = plt.subplots(1, 1, figsize=(9, 8.5))
    if grid is not None:
        draw_grid(ax, grid, alpha=0.8)
        for code, name in enumerate(("free", "occupied", "expanded", "unknown")):
            ax.plot([], [], "s", ms=8, color=GRID_COLOURS[code], mec="0.5", label=f"grid: {name}")
    from types import SimpleNamespace

    pts = scan_points(scan, SimpleNamespace(x=x, y=y, yaw=yaw))
    ax.plot(pts[:, 0], pts[:, 1], ".", ms=3, color="tab:red", zorder=5, label=f"scan returns ({len(pts)})")
    subgoals = [m for _t, m in run.get("subgoal", []) if grid is not None and m.source_stamp == grid.stamp]
    sg = subgoals[0] if subgoals else None
    if sg is not None and sg.status == "ok":
        ax.plot([sg.x], [sg.y], marker="*", color="tab:orange", ms=16, zorder=7, label="sub-goal")
        paths = [m for _t, m in run.get("path", []) if m.source_stamp == sg.stamp and len(m.waypoints)]
        if paths:
            wp = paths[0].waypoints
            ax.plot(wp[:, 0], wp[:, 1], "-o", ms=3, color="tab:orange", lw=2, zorder=6,
                    label=f"sub-path ({paths[0].planner}, {paths[0].corners} corners)")
    ax.arrow(x, y, 0.3 * np.cos(yaw), 0.3 * np.sin(yaw), width=0.03, color="tab:blue", zorder=8)
    ax.plot([x], [y], "o", color="tab:blue", ms=8, zorder=8, label="robot")
    goals = [g for _t, g in run.get("goal", []) if g.stamp <= scan.stamp]
    if goals:
        g = goals[-1]
        ax.annotate("goal", xy=(g.x, g.y), xytext=(x + 0.8 * np.cos(np.arctan2(g.y - y, g.x - x)),
                                                     y + 0.8 * np.sin(np.arctan2(g.y - y, g.x - x))),
                    arrowprops={"arrowstyle": "->", "color": "tab:green"}, color="tab:green")
    if grid is not None:
        n = grid.cells.shape[0]
        half = (n / 2 + 1) * grid.resolution
        ax.set_xlim(x - half, x + half)
        ax.set_ylim(y - half, y + half)
    status = f"; sub-goal {sg.status}" if sg is not None else ""
    ax.set_title(f"{os.path.basename(path)} at {(scan.stamp - scans[0][1].stamp) / 1e9 + (scans[0][0] - t0) / 1e9:.2f} s: "
                 f"scan {scan.seq}, grid{'' if grid is not None else ' (none recorded)'}{status}", fontsize=10)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="antnav plot", description=__doc__.split("\n\n")[0])
    parser.add_argument("recording")
    parser.add_argument("-o", "--out", default=None, help="PNG path (default: the recording's name with .png)")
    parser.add_argument("--robot", default=None)
    parser.add_argument("--every", type=float, default=2.0, help="seconds between drawn sub-paths")
    parser.add_argument("--at", type=float, default=None, metavar="T",
                        help="draw one moment, T seconds into the recording: scan, grid, sub-goal, sub-path")
    args = parser.parse_args(argv)
    suffix = f"-at{args.at:g}s" if args.at is not None else ""
    out = args.out or os.path.splitext(args.recording)[0] + suffix + ".png"
    stats = ReadStats()
    try:
        if args.at is not None:
            plot_moment(args.recording, out, args.at, args.robot, stats)
        else:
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
