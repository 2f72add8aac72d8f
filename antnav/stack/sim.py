"""`antnav sim`: the whole stack in simulation, every stage its own process over Zenoh on 127.0.0.1.

Starts the simulator and every service (lidar, odometry, perception, mapper, subgoal, planner, motor,
recorder) with the launcher, waits until the goal is reached, a collision, or the time limit,
stops everything, and prints a summary (with --json, one JSON object). The exit code is 0 only
if the goal was reached without collision. When the sub-goal stage finds the goal unreachable on
the known map (an `Event` of kind `goal_unreachable`), the run stops there: a line on stderr says
why and the exit code is 3. With no arguments it runs the default scenario and
writes the recording and the plot to the current folder.

With --wait-goal the run starts when a goal arrives on antnav/<robot>/goal (a viewer's, through
`antnav foxglove`) instead of with the scenario's; with --foxglove the live bridge to the Foxglove
viewer runs beside the stack (docs/foxglove.md).

With --emulate-devices (real time only) the simulator also hosts an RPLIDAR and a motor
controller on pseudo-terminals, and the lidar and motor services drive them with their serial
backends, as on the robot (services/sim/emulators/hosted.py).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import threading
import time

from antnav.messages import Event, Health, MessageError
from antnav.launch.launcher import Launcher
from antnav.launch.profile import dump_profile, parse_profile
from antnav.services.runtime.config import ServiceConfig
from antnav.services.runtime.transport import ZenohTransport
from antnav.services.planner.registry import DEFAULT_PLANNER, planner_names
from antnav.services.sim.scenario import ScenarioError, list_scenarios, load_scenario

from .check import check_sim_run
from .profile import sim_profile
from .summary import run_summary


def free_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def connect(port: int, robot: str, timeout_s: float = 15.0) -> ZenohTransport:
    """A client session to the launcher's router, retried while the router comes up."""
    deadline = time.monotonic() + timeout_s
    cfg = ServiceConfig(service="sim-cli", robot=robot, mode="client", connect=(f"tcp/127.0.0.1:{port}",),
                        multicast=False)
    while True:
        try:
            return ZenohTransport(cfg)
        except Exception:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)


class RunWatch:
    """Listens to the run's events and ground truth from the CLI's own session."""

    def __init__(self, transport: ZenohTransport, robot: str, progress):
        self.finished = threading.Event()
        self.started = threading.Event()  # the simulator's "scenario" event: the run has begun
        self.result: dict = {}
        self.progress = progress
        self.last_print = 0.0
        transport.subscribe(f"antnav/{robot}/event", self._on_event)

    def _on_event(self, _key: str, payload: bytes) -> None:
        try:
            ev = Event.decode(payload)
        except MessageError:
            return
        if ev.kind == "scenario":
            self.started.set()
        if ev.kind == "run_finished" and not self.finished.is_set():
            self.result = dict(ev.data)
            self.finished.set()
        elif ev.kind == "goal_unreachable" and not self.finished.is_set():
            self.result = {"reached": False, "reason": "goal_unreachable", "unreachable": ev.text}
            self.finished.set()
        elif ev.kind in ("collision", "deadline_stop") and self.progress:
            self.progress(f"{ev.source}: {ev.kind}: {ev.text}")


def healths(transport: ZenohTransport, robot: str, service: str = "*", timeout_s: float = 1.0) -> list[Health]:
    """The status reports of the robot's services (one service's, or all)."""
    out = []
    for _key, payload in transport.query(f"antnav/{robot}/status/{service}", timeout_s=timeout_s):
        try:
            out.append(Health.decode(payload))
        except MessageError:
            continue
    return out


def slowest_service(transport: ZenohTransport, robot: str) -> dict | None:
    worst = None
    for h in healths(transport, robot):
        if h.service in ("recorder", "sim"):
            continue
        p99 = float(h.extra.get("proc_p99_ms", h.max_proc_ms))
        if worst is None or p99 > worst["proc_p99_ms"]:
            worst = {"service": h.service, "proc_p50_ms": float(h.extra.get("proc_p50_ms", 0.0)),
                     "proc_p99_ms": p99, "max_proc_ms": h.max_proc_ms}
    return worst


def wait_recorded(transport: ZenohTransport, robot: str, timeout_s: float = 5.0) -> dict[str, int]:
    """Wait until the recorder has written, topic by topic, as many messages as the simulator says
    it has sent by now; what is still missing at the deadline (empty: all of it).

    The stack is stopped only then: the run's last messages (the final state above all, from which
    the summary is made) may still be on their way to the recorder when the run's end reaches this
    session, and a recorder stopped at that moment would not have them. The simulator's data
    topics are counted because it sends them only once the run has started, that is once the
    recorder is alive and subscribed (`wait_for`), so every one of them must arrive; its events
    are not (its parameter report goes out when it starts, perhaps before the recorder does)."""
    sent = {topic: n for h in healths(transport, robot, "sim") for topic, n in h.msgs_out.items() if topic != "event"}
    deadline = time.monotonic() + timeout_s
    while True:
        reports = healths(transport, robot, "recorder", timeout_s=0.5)
        written = reports[0].msgs_in if reports else {}
        missing = {t: n - written.get(t, 0) for t, n in sent.items() if written.get(t, 0) < n}
        if not missing or time.monotonic() > deadline:
            return missing
        time.sleep(0.05)


class Stack:
    """The simulated stack launched in the background: profile, launcher thread, router port."""

    def __init__(self, scenario, planner: str, lockstep: bool, seed: int, record: str, robot: str = "sim",
                 port: int = 0, log_dir: str | None = None, scenario_ref: str | None = None,
                 edit_profile=None, emulate_devices: bool = False):
        self.scenario, self.robot, self.record = scenario, robot, os.path.abspath(record)
        self.port = port or free_port()
        self.work = tempfile.mkdtemp(prefix="antnav-sim-")
        self.log_dir = log_dir or os.path.join(self.work, "logs")
        os.makedirs(self.log_dir, exist_ok=True)
        self.profile_path = os.path.join(self.work, "profile.yaml")
        # Emulated devices: the ports' symlinks live here (created by the simulator process).
        self.device_dir = os.path.join(self.work, "dev") if emulate_devices else None
        profile = sim_profile(scenario, planner, lockstep, seed, self.record, self.port, robot,
                              scenario_ref or (str(scenario.source) if scenario.source else scenario.name),
                              emulate_devices, self.device_dir)
        if edit_profile is not None:
            edit_profile(profile)
        dump_profile(profile, self.profile_path)
        self.launcher = Launcher(parse_profile(self.profile_path), "all", self.log_dir, out=open(os.devnull, "w"),
                                 table_period_s=0)
        self.thread = threading.Thread(target=self.launcher.run, name="launcher", daemon=True)

    def __enter__(self) -> "Stack":
        self.t0 = time.monotonic()
        self.thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.wall = time.monotonic() - self.t0
        self.launcher.stop()
        self.thread.join(timeout=15)

    def child(self, name: str):
        return next(c for c in self.launcher.children if c.entry.name == name)


def _extras(profile: dict, args) -> None:
    """The profile changes of --wait-goal and --foxglove."""
    if getattr(args, "wait_goal", False):
        profile["services"]["sim"]["params"]["wait_for_goal"] = True
    if getattr(args, "foxglove", None) is not None:
        from antnav.foxglove.service import profile_entry

        profile["services"]["foxglove"] = profile_entry(args.foxglove)


def run(args) -> dict:
    scenario = load_scenario(args.scenario)
    robot = args.robot
    say = (lambda text: print(f"[sim] {text}", file=sys.stderr, flush=True)) if not args.quiet else None
    result: dict = {}
    slowest = None
    missing: dict[str, int] = {}
    emulate = bool(getattr(args, "emulate_devices", False))
    with Stack(scenario, args.planner, args.lockstep, args.seed, args.record, robot, args.port, args.log_dir,
               emulate_devices=emulate, edit_profile=lambda profile: _extras(profile, args)) as stack:
        if say:
            say(f"scenario {scenario.name}, planner {args.planner}, {'lockstep' if args.lockstep else 'real time'}, "
                f"seed {args.seed}{', emulated devices in ' + stack.device_dir if emulate else ''}; "
                f"logs in {stack.log_dir}")
        with connect(stack.port, robot) as transport:
            watch = RunWatch(transport, robot, say)
            if getattr(args, "wait_goal", False) and not args.wall_limit:
                if say:
                    say(f"waiting for a goal on antnav/{robot}/goal (Ctrl-C to stop)")
                while not watch.started.wait(1.0):
                    pass  # as long as it takes to pick a goal; the run's wall limit starts then
            wall_limit = args.wall_limit or max(120.0, 4.0 * scenario.time_limit_s)
            if not watch.finished.wait(wall_limit) and say:
                say(f"no end of run within {wall_limit:.0f} s of wall time: stopping")
            result = watch.result
            slowest = slowest_service(transport, robot)
            missing = wait_recorded(transport, robot)
    record = stack.record
    summary = {"scenario": scenario.name, "planner": args.planner, "lockstep": bool(args.lockstep), "seed": args.seed,
               "emulate_devices": emulate}
    try:
        summary.update(run_summary(record, robot))
    except Exception as exc:  # a recording that cannot be read is reported, not hidden
        summary.update({"reached": bool(result.get("reached")), "collisions": int(result.get("collisions", 0)),
                        "recording_error": repr(exc)})
    if missing:  # sent by the simulator and never written: lost on the way, or a recorder that died
        summary["recording_missing"] = missing
    if result.get("reason") == "goal_unreachable":  # the run was stopped, the simulator never finished it
        summary.update({"reached": False, "reason": "goal_unreachable", "unreachable": result["unreachable"]})
    summary["wall_time_s"] = stack.wall
    summary["recording"] = record
    summary["slowest_service"] = slowest
    if args.plot:
        try:
            from antnav.tools.plot import plot_recording

            plot_recording(record, os.path.abspath(args.plot), robot)
            summary["plot"] = os.path.abspath(args.plot)
        except Exception as exc:
            summary["plot_error"] = repr(exc)
    summary["logs"] = stack.log_dir
    return summary


def render(s: dict) -> str:
    def f(v, unit="", nd=2):
        return "-" if v is None else (f"{v:.{nd}f}{unit}" if isinstance(v, float) else f"{v}{unit}")

    slow = s.get("slowest_service") or {}
    lines = [
        f"scenario      {s['scenario']} (planner {s['planner']}, {'lockstep' if s['lockstep'] else 'real time'}, "
        f"seed {s['seed']}{', emulated devices' if s.get('emulate_devices') else ''})",
        f"reached       {'yes' if s.get('reached') else 'no'} ({s.get('reason', '?')})",
        f"collisions    {s.get('collisions')}",
        f"path length   {f(s.get('path_length_m'), ' m')}",
        f"sim time      {f(s.get('sim_time_s'), ' s', 1)}   wall time {f(s.get('wall_time_s'), ' s', 1)}"
        + (f"   (the run itself {s['run_wall_s']:.1f} s: {s['speedup']:.1f}x real time)" if s.get("speedup") else ""),
        f"cycles        {s.get('cycles')}",
        f"scan->cmd     p50 {f(s.get('scan_to_cmd_ms_p50'), ' ms')}   p99 {f(s.get('scan_to_cmd_ms_p99'), ' ms')}",
        f"slowest       {slow.get('service', '-')} (per message p50 {f(slow.get('proc_p50_ms'), ' ms')}, "
        f"p99 {f(slow.get('proc_p99_ms'), ' ms')}, max {f(slow.get('max_proc_ms'), ' ms')})",
        f"recording     {s['recording']}",
    ]
    if s.get("plot"):
        lines.append(f"plot          {s['plot']}")
    if s.get("unreachable"):
        lines.insert(2, f"unreachable   {s['unreachable']}")
    if s.get("recording_missing"):
        lines.append(f"recording     lacks {', '.join(f'{n} {t}' for t, n in sorted(s['recording_missing'].items()))}")
    for key in ("recording_error", "plot_error"):
        if s.get(key):
            lines.append(f"{key:13s} {s[key]}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="antnav sim", description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="default",
                        help=f"a shipped scenario ({', '.join(list_scenarios())}) or a YAML file")
    parser.add_argument("--planner", default=DEFAULT_PLANNER, metavar="NAME",
                        help=f"a registered planner: {', '.join(planner_names())}")
    parser.add_argument("--lockstep", action="store_true", help="deterministic: step the world per answered scan")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--record", default=None,
                        help="MCAP output (default: antnav-<scenario>-<planner>-<time>.mcap here)")
    parser.add_argument("--plot", default=None, help="PNG output (default: the recording's name with .png)")
    parser.add_argument("--no-plot", action="store_true")
    parser.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    parser.add_argument("--robot", default="sim")
    parser.add_argument("--port", type=int, default=0, help="router port on 127.0.0.1 (default: a free one)")
    parser.add_argument("--log-dir", default=None)
    parser.add_argument("--wall-limit", type=float, default=None, help="give up after this many wall seconds")
    parser.add_argument("--quiet", action="store_true")
    parser.add_argument("--wait-goal", action="store_true",
                        help="start the run when a goal arrives on antnav/<robot>/goal (e.g. from the viewer "
                             "through antnav foxglove) instead of with the scenario's goal")
    parser.add_argument("--foxglove", type=int, nargs="?", const=8765, default=None, metavar="PORT",
                        help="also run the live bridge to the Foxglove viewer on ws://127.0.0.1:PORT (8765)")
    parser.add_argument("--emulate-devices", action="store_true",
                        help="real time only: drive an emulated RPLIDAR and motor controller on ptys "
                             "with the serial backends")
    args = parser.parse_args(argv)
    if args.emulate_devices and args.lockstep:
        print("antnav sim: --emulate-devices runs in real time only (the emulated devices keep wall-clock "
              "time and cannot wait for the pipeline); drop --lockstep", file=sys.stderr)
        return 2
    try:
        scenario = load_scenario(args.scenario)
    except ScenarioError as exc:
        print(f"antnav sim: {exc}", file=sys.stderr)
        return 2
    # default names carry the scenario, the planner and the time, so that runs never overwrite each other
    args.record = args.record or f"antnav-{scenario.name}-{args.planner}-{time.strftime('%Y%m%d-%H%M%S')}.mcap"
    args.plot = None if args.no_plot else (args.plot or os.path.splitext(args.record)[0] + ".png")
    if code := check_sim_run(args, scenario):  # everything checked before anything starts
        return code
    summary = run(args)
    print(json.dumps(summary, default=str) if args.json else render(summary))
    if summary.get("reason") == "goal_unreachable":
        print(f"antnav sim: goal unreachable: {summary['unreachable']}", file=sys.stderr)
        return 3
    return 0 if summary.get("reached") and summary.get("collisions", 1) == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
