"""``antnav bench foxglove``: what the live bridge costs a real-time run, measured in one invocation.

Runs the real-time `antnav sim` stack (every stage its own process over Zenoh on 127.0.0.1) several
times, alternating: without the bridge, and with `antnav foxglove` beside it and a viewer subscribed
to the channels of the shipped layout (--viewer all: every channel; none: no viewer), reading all of
it (the simulator waits for the bridge, so the whole run is watched). Prints the scan-to-command latency p50 and p99 of each run (from its recording, as
`antnav sim` does), then the p50 over every cycle of each kind of run and their ratio against the
target (the bridge adds at most 10 %), and the median of the runs' p50s. With --stress the watched runs also have a second client that
subscribes to everything and never reads, and a third that connects and disconnects in a loop.
Each viewer is a process of its own at niceness 10, standing for the app on the laptop.

Needs the `websockets` package for the viewer (installed with antnav's test extras).
"""
from __future__ import annotations

import argparse
import asyncio
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time

from antnav.messages import Health, MessageError
from antnav.services.sim.scenario import ScenarioError, load_scenario
from antnav.stack.sim import RunWatch, Stack, connect, free_port
from antnav.stack.summary import latencies_ms, read_run, run_summary

RATIO_TARGET = 1.10
ROBOT = "sim"
# What the shipped layout (deploy/foxglove/antnav.json) shows: the 3D panel's channels and the frames
# it needs, the two plots, the log and the health table (tests/unit/test_foxglove_layout.py keeps it so).
LAYOUT_CHANNELS = ("/scan", "/grid", "/map", "/path", "/subgoal", "/goal", "/pose", "/tf", "/antnav/sim/state",
                   "/antnav/path", "/log", "/health")
SUBPROTOCOLS = ["foxglove.websocket.v1", "foxglove.sdk.v1"]


VIEWER_NICE = 10  # the viewer stands for the app, which runs on the laptop: it must not take the stack's CPU


class Viewer:
    """A client of the bridge in a process of its own, at niceness VIEWER_NICE: `reader` subscribes to
    `topics` (None: every channel) and reads everything; `staller` subscribes to everything and never
    reads; `churner` connects, subscribes and disconnects, over and over. Counts what it got."""

    def __init__(self, url: str, role: str = "reader", topics: tuple[str, ...] | None = None):
        self.url, self.role, self.topics = url, role, topics
        self.messages = self.bytes = self.connections = 0
        self.error = ""
        self._stop = threading.Event()
        self._proc: subprocess.Popen | None = None

    def start(self) -> "Viewer":
        code = "from antnav.bench.foxglove import viewer_process; viewer_process()"
        self._proc = subprocess.Popen([sys.executable, "-c", code, self.url, self.role, json.dumps(self.topics)],
                                      stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
        return self

    def stop(self) -> None:
        """Close its stdin (its signal to stop) and take its counts."""
        try:
            out, _ = self._proc.communicate(input=b"", timeout=30)
            counts = json.loads(out.decode().strip().splitlines()[-1])
        except Exception as exc:  # a viewer that died or said nothing: reported, not hidden
            self._proc.kill()
            self.error = f"viewer process: {exc!r}"
            return
        self.messages, self.bytes = counts["messages"], counts["bytes"]
        self.connections, self.error = counts["connections"], counts["error"]

    def run_here(self) -> None:
        """The viewer's own process: run until stdin closes, then print the counts as one JSON line."""
        os.nice(VIEWER_NICE)
        threading.Thread(target=lambda: (sys.stdin.buffer.read(), self._stop.set()), daemon=True).start()
        asyncio.run(self._main())
        print(json.dumps({"messages": self.messages, "bytes": self.bytes, "connections": self.connections,
                          "error": self.error}), flush=True)

    async def _open(self, deadline: float, **kw):
        import websockets

        while True:
            try:
                return await websockets.connect(self.url, subprotocols=SUBPROTOCOLS, max_size=None, **kw)
            except OSError:
                if time.monotonic() > deadline or self._stop.is_set():
                    raise
                await asyncio.sleep(0.2)

    async def _subscribe_all(self, ws) -> None:
        channels: list[int] = []
        while not channels:
            frame = await ws.recv()
            if isinstance(frame, str) and json.loads(frame).get("op") == "advertise":
                channels = [c["id"] for c in json.loads(frame)["channels"]
                            if self.topics is None or c["topic"] in self.topics]
        await ws.send(json.dumps({"op": "subscribe",
                                  "subscriptions": [{"id": i, "channelId": c} for i, c in enumerate(channels)]}))

    async def _main(self) -> None:
        try:
            deadline = time.monotonic() + 300
            if self.role == "churner":
                while not self._stop.is_set():
                    ws = await self._open(deadline)
                    await self._subscribe_all(ws)
                    await ws.close()
                    self.connections += 1
                return
            kw = {"max_queue": 1} if self.role == "staller" else {}
            ws = await self._open(deadline, **kw)
            self.connections = 1
            await self._subscribe_all(ws)
            while not self._stop.is_set():
                if self.role == "staller":
                    await asyncio.sleep(0.2)
                    continue
                try:
                    frame = await asyncio.wait_for(ws.recv(), 0.5)
                except asyncio.TimeoutError:
                    continue
                self.messages += 1
                self.bytes += len(frame)
            ws.transport.abort()
        except Exception as exc:  # reported with the run's figures, never hidden
            self.error = repr(exc)


def viewer_process() -> None:
    """Entry of a viewer's process (Viewer.start): argv = url, role, topics as JSON."""
    url, role, topics = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
    Viewer(url, role, None if topics is None else tuple(topics)).run_here()


def bridge_health(port: int) -> dict:
    with connect(port, ROBOT) as transport:
        for _key, payload in transport.query(f"antnav/{ROBOT}/status/foxglove", timeout_s=1.0):
            try:
                return dict(Health.decode(payload).extra)
            except MessageError:
                pass
    return {}


VIEWERS = {"layout": LAYOUT_CHANNELS, "all": None, "none": ()}  # --viewer: what the viewer subscribes to


def one_run(scenario_name: str, watched: bool, stress: bool, seed: int, folder: str, index: int,
            viewer: str = "layout") -> dict:
    from antnav.foxglove.service import profile_entry

    scenario = load_scenario(scenario_name)
    ws_port = free_port()

    def edit(profile: dict) -> None:
        if watched:
            profile["services"]["foxglove"] = profile_entry(ws_port)
            profile["services"]["sim"]["params"]["wait_for"].append("foxglove")  # the whole run is watched

    record = os.path.join(folder, f"run{index}-{'watched' if watched else 'plain'}.mcap")
    viewers: list[Viewer] = []
    extra: dict = {}
    with Stack(scenario, "improved_aco", False, seed, record, ROBOT, edit_profile=edit) as stack:
        if watched:
            url = f"ws://127.0.0.1:{ws_port}"
            topics = VIEWERS[viewer]
            viewers = ([Viewer(url, topics=topics).start()] if topics != () else []) + (
                [Viewer(url, "staller").start(), Viewer(url, "churner").start()] if stress else [])
        with connect(stack.port, ROBOT) as transport:
            watch = RunWatch(transport, ROBOT, None)
            finished = watch.finished.wait(max(180.0, 4.0 * scenario.time_limit_s))
        if watched:
            extra = bridge_health(stack.port)
        for v in viewers:
            v.stop()
    s = run_summary(record, ROBOT)
    out = {"watched": watched, "finished": bool(finished), "reached": s["reached"], "cycles": s["cycles"],
           "p50_ms": s["scan_to_cmd_ms_p50"], "p99_ms": s["scan_to_cmd_ms_p99"], "run_wall_s": s["run_wall_s"],
           "latencies_ms": latencies_ms(read_run(record, ROBOT)).tolist()}
    if watched:
        out["viewers"] = {v.role: {"messages": v.messages, "bytes": v.bytes, "connections": v.connections,
                                   "error": v.error} for v in viewers}
        out["bridge"] = {k: extra.get(k) for k in ("cpu_s", "sent", "unwatched", "decimated", "inbox_dropped",
                                                   "client_outbox_full", "clients_seen")}
    return out


def run(scenario: str = "default", pairs: int = 2, stress: bool = False, seed: int = 0, say=None,
        viewer: str = "layout") -> dict:
    runs = []
    with tempfile.TemporaryDirectory(prefix="antnav-bench-foxglove-") as folder:
        for i in range(pairs):
            # alternate the order, so that a machine that grows busier favours neither kind
            for watched in ((False, True) if i % 2 == 0 else (True, False)):
                r = one_run(scenario, watched, stress, seed, folder, len(runs), viewer)
                runs.append(r)
                if say:
                    say(render_run(len(runs), r))
    figures = {}
    for kind, watched in (("without", False), ("with", True)):
        of_kind = [r for r in runs if r["watched"] == watched]
        pooled = [x for r in of_kind for x in r["latencies_ms"]]
        p50s = [r["p50_ms"] for r in of_kind if r["p50_ms"] is not None]
        figures[f"p50_ms_{kind}"] = statistics.median(pooled) if pooled else None  # every cycle of that kind
        figures[f"median_run_p50_ms_{kind}"] = statistics.median(p50s) if p50s else None
    for r in runs:
        r.pop("latencies_ms")
    a, b = figures["p50_ms_without"], figures["p50_ms_with"]
    ratio = b / a if a and b else None
    return {"scenario": scenario, "pairs": pairs, "stress": stress, "viewer": viewer, "runs": runs,
            **figures, "ratio": ratio,
            "target": RATIO_TARGET, "met": ratio is not None and ratio <= RATIO_TARGET}


def render_run(n: int, r: dict) -> str:
    kind = "with the bridge and a viewer" if r["watched"] else "without the bridge          "
    line = (f"run {n}  {kind}: scan->cmd p50 {r['p50_ms']:.2f} ms, p99 {r['p99_ms']:.2f} ms, "
            f"{r['cycles']} cycles, reached {'yes' if r['reached'] else 'no'}")
    if r["watched"]:
        cpu = r["bridge"].get("cpu_s")
        if cpu is not None and r["run_wall_s"]:
            line += f"; bridge CPU {cpu:.1f} s (start-up included) over a {r['run_wall_s']:.1f} s run"
        v = r["viewers"].get("reader")
        if v is not None:
            line += f"; viewer got {v['messages']} messages ({v['bytes'] / 1e6:.1f} MB)"
        for role in ("staller", "churner"):
            if role in r["viewers"]:
                line += f", {role} {r['viewers'][role]['connections']} connection(s)"
        line += f"; bridge {r['bridge']}"
        errors = [f"{role}: {x['error']}" for role, x in r["viewers"].items() if x["error"]]
        if errors:
            line += f"; viewer errors {errors}"
    return line


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="antnav bench foxglove", description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="default")
    parser.add_argument("--pairs", type=int, default=2, help="runs of each kind (default 2)")
    parser.add_argument("--stress", action="store_true", help="add a client that never reads and one that churns")
    parser.add_argument("--viewer", default="layout", choices=sorted(VIEWERS),
                        help="what the viewer subscribes to: the shipped layout's channels (default), every "
                             "channel, or no viewer at all (the bridge alone)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    try:
        import websockets  # noqa: F401
        load_scenario(args.scenario)
    except ImportError:
        print("antnav bench foxglove: the viewer needs the websockets package (pip install 'antnav[test]')",
              file=sys.stderr)
        return 2
    except ScenarioError as exc:
        print(f"antnav bench foxglove: {exc}", file=sys.stderr)
        return 2
    if args.pairs < 1:
        print("antnav bench foxglove: --pairs must be >= 1", file=sys.stderr)
        return 2
    say = None if args.json else (lambda text: print(text, flush=True))
    if say:
        watching = {"layout": "the layout: " + " ".join(LAYOUT_CHANNELS), "all": "every channel",
                    "none": "nothing (no viewer)"}[args.viewer]
        say(f"antnav bench foxglove: scenario {args.scenario}, real time, {args.pairs} run(s) of each kind; the "
            f"viewer watches {watching}" + (", with a stalled and a churning client" if args.stress else ""))
    result = run(args.scenario, args.pairs, args.stress, args.seed, say, args.viewer)
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    fmt = lambda v: "-" if v is None else f"{v:.2f}"  # noqa: E731
    print(f"scan->cmd p50 over every cycle: without the bridge {fmt(result['p50_ms_without'])} ms, "
          f"with it {fmt(result['p50_ms_with'])} ms; ratio {fmt(result['ratio'])} "
          f"(target <= {RATIO_TARGET:.2f}: {'met' if result['met'] else 'not met'}); median of the runs' p50: "
          f"{fmt(result['median_run_p50_ms_without'])} ms and {fmt(result['median_run_p50_ms_with'])} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
