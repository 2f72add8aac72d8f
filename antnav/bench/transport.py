"""`antnav bench transport [--json] [--count N]`: what the antnav layer costs over raw Zenoh.

Measured in one run, every party a process of its own on this machine (one clock), Zenoh
peers on 127.0.0.1 with explicit endpoints and multicast scouting off:

1. antnav one hop: a sender publishes 720-beam `Scan`s with `Service.publish` (stamp taken
   just before the message is built and encoded), a receiver `Service` subscribes and decodes
   them; latency = receive time in the handler - stamp. p50 / p99 / mean / max.
2. raw Zenoh one hop: the same payload size put as bytes with zenoh-python, the stamp in the
   first 8 bytes, read back in the subscriber callback once it has the payload's bytes (the antnav
   receiver, too, has them before it decodes); no antnav code on either side.
3. the ratio of the two.
4. the recorder: a recorder process and a sender stepping the offered rate (default 1000,
   2000, 4000, 8000, 16000 scans/s, two seconds each, one topic per step); the file is read back
   and what was written per step is counted against what was sent. A step is sustained when
   nothing was lost and the sender reached 90 % of the offered rate; the result is the highest
   offered rate of a sustained step (with the rate the sender actually achieved in it).

The child processes run this module again with a `--role` flag.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import time
from typing import Any, Sequence

import numpy as np

from antnav.messages import Scan
from antnav.messages.keys import alive_key, topic_key
from antnav.services.runtime import Service
from antnav.services.runtime.service import tune_interpreter
from antnav.services.runtime.config import add_common_args, config_from_args

from .targets import exit_code

BEAMS = 720
WARMUP = 20  # first samples of a latency run left out: connection set-up, first-use costs
TARGET_RATIO = 1.5
TARGET_RECORDER_HZ = 2000.0


def _scan(seq: int, stamp: int, ranges: np.ndarray) -> Scan:
    return Scan(stamp=stamp, seq=seq, angle_min=-np.pi, angle_increment=2 * np.pi / BEAMS, range_min=0.05,
                range_max=12.0, ranges=ranges, scan_time=0.1)


def scan_payload_size() -> int:
    return len(_scan(0, time.time_ns(), np.full(BEAMS, 3.0, np.float32)).encode())


def percentiles(values_ns: Sequence[int]) -> dict[str, float]:
    if not values_ns:
        return {"count": 0, "p50_ms": float("nan"), "p99_ms": float("nan"), "mean_ms": float("nan"),
                "max_ms": float("nan")}
    arr = np.asarray(values_ns, dtype=np.float64) / 1e6
    return {"count": int(arr.size), "p50_ms": float(np.percentile(arr, 50)), "p99_ms": float(np.percentile(arr, 99)),
            "mean_ms": float(arr.mean()), "max_ms": float(arr.max())}


def _paced(count: int, rate_hz: float):
    """Yield 0..count-1, each at its absolute deadline start + i / rate (no drift)."""
    period_ns = 1e9 / rate_hz
    start = time.monotonic_ns()
    for i in range(count):
        wait = start + int(i * period_ns) - time.monotonic_ns()
        if wait > 0:
            time.sleep(wait / 1e9)
        yield i


# ---------------------------------------------------------------------------------- antnav roles
class BenchSender(Service):
    """Publishes scans with Service.publish from the caller's thread (no loop needed)."""

    name = "bench_sender"


class BenchReceiver(Service):
    """Decodes scans and keeps receive time - stamp for each."""

    name = "bench_receiver"

    def __init__(self, config, transport, expected: int):
        super().__init__(config, transport)
        self.expected = expected
        self.latencies: list[int] = []

    def setup(self) -> None:
        self.subscribe("scan", Scan, self.on_scan, check_age=False)

    def on_scan(self, msg: Scan) -> None:
        self.latencies.append(self._wall() - msg.stamp)
        if len(self.latencies) >= self.expected:
            self.stop()


def _wait_alive(transport, key: str, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if transport.alive(key, timeout_s=0.5):
            return True
        time.sleep(0.05)
    return False


def role_antnav_send(args, config) -> dict:
    from antnav.services.runtime.transport import ZenohTransport

    ranges = np.full(BEAMS, 3.0, np.float32)
    with ZenohTransport(config) as transport:
        svc = BenchSender(config, transport)
        if args.wait_for and not _wait_alive(transport, alive_key(config.robot, args.wait_for), args.timeout):
            return {"error": f"{args.wait_for} not alive"}
        time.sleep(0.2)  # let the subscriber's declaration settle after the token is seen
        steps = [float(s) for s in args.steps.split(",")] if args.steps else [args.rate]
        out = []
        for k, rate in enumerate(steps):
            topic = args.topic if not args.steps else f"{args.topic}/s{int(rate)}"
            count = args.count if not args.steps else max(1, int(rate * args.step_seconds))
            t0 = time.perf_counter()
            for i in _paced(count, rate):
                svc.publish(topic, _scan(i, time.time_ns(), ranges))
            elapsed = time.perf_counter() - t0
            out.append({"topic": topic_key(config.robot, topic), "offered_hz": rate, "sent": count,
                        "elapsed_s": elapsed, "achieved_hz": (count - 1) / elapsed if elapsed > 0 else 0.0})
            if k + 1 < len(steps):
                time.sleep(args.pause)  # let the recorder empty its queue between steps
        return {"steps": out}


def role_antnav_recv(args, config) -> dict:
    from antnav.services.runtime.transport import ZenohTransport

    with ZenohTransport(config) as transport:
        svc = BenchReceiver(config, transport, expected=args.count)
        svc.run(duration_s=args.timeout)
        return {"received": len(svc.latencies), "latencies_ns": svc.latencies, "decode_errors": svc.decode_errors}


# ---------------------------------------------------------------------------------- raw zenoh roles
def _raw_config(args):
    import zenoh

    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps("peer"))
    if args.connect:
        conf.insert_json5("connect/endpoints", json.dumps(list(args.connect)))
    if args.listen:
        conf.insert_json5("listen/endpoints", json.dumps(list(args.listen)))
    conf.insert_json5("scouting/multicast/enabled", "false")
    # the same transport as the antnav side (antnav.services.runtime.transport.zenoh_config), so that the
    # ratio measures the antnav layer and not a different Zenoh set-up
    conf.insert_json5("transport/shared_memory/enabled", "false")
    return conf


def role_raw_send(args, _config) -> dict:
    import zenoh

    size = scan_payload_size()
    pad = bytes(size - 8)
    key = f"bench_raw/{args.robot}/scan"
    with zenoh.open(_raw_config(args)) as session:
        pub = session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
        deadline = time.monotonic() + args.timeout
        while not pub.matching_status.matching and time.monotonic() < deadline:
            time.sleep(0.02)
        time.sleep(0.2)
        t0 = time.perf_counter()
        for _i in _paced(args.count, args.rate):
            pub.put(struct.pack("<q", time.time_ns()) + pad)
        elapsed = time.perf_counter() - t0
        pub.undeclare()
    return {"steps": [{"sent": args.count, "elapsed_s": elapsed, "payload_bytes": size}]}


def role_raw_recv(args, _config) -> dict:
    import threading

    import zenoh

    latencies: list[int] = []
    done = threading.Event()

    def on_sample(sample):
        payload = sample.payload.to_bytes()  # received = the bytes in hand, as on the antnav side
        now = time.time_ns()
        latencies.append(now - struct.unpack_from("<q", payload)[0])
        if len(latencies) >= args.count:
            done.set()

    key = f"bench_raw/{args.robot}/scan"
    with zenoh.open(_raw_config(args)) as session:
        sub = session.declare_subscriber(key, on_sample)
        done.wait(args.timeout)
        sub.undeclare()
    return {"received": len(latencies), "latencies_ns": list(latencies)}


ROLES = {"antnav-send": role_antnav_send, "antnav-recv": role_antnav_recv,
         "raw-send": role_raw_send, "raw-recv": role_raw_recv}


# ---------------------------------------------------------------------------------- orchestration
def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _program(args: list[str]) -> subprocess.Popen:
    """A new Python program (never a fork of this process: DESIGN.md, zenoh and fork)."""
    return subprocess.Popen([sys.executable] + args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _child(role: str, extra: list[str]) -> subprocess.Popen:
    return _program(["-m", "antnav.bench.transport", "--role", role] + extra)


def _result(proc: subprocess.Popen, timeout_s: float, what: str) -> dict:
    try:
        out, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        raise RuntimeError(f"{what} did not finish in {timeout_s:.0f} s; stderr: {err[-2000:]}") from None
    for line in reversed(out.strip().splitlines()):
        if line.startswith("{"):
            return json.loads(line)
    raise RuntimeError(f"{what} printed no result (exit {proc.returncode}); stderr: {err[-2000:]}")


def _kill(*procs: subprocess.Popen) -> None:
    for p in procs:
        if p is not None and p.poll() is None:
            p.kill()
            p.wait(timeout=5)


def one_hop(kind: str, count: int, rate: float, robot: str) -> list[int]:
    """Latencies (ns) of `count` scans at `rate` between a sender and a receiver process."""
    port = free_port()
    net = ["--robot", robot, "--multicast", "off"]
    common = ["--count", str(count + WARMUP), "--rate", str(rate), "--timeout", str(10 + 2 * count / rate)]
    recv = send = None
    try:
        recv = _child(f"{kind}-recv", common + net + ["--listen", f"tcp/127.0.0.1:{port}"])
        wait_for = ["--wait-for", BenchReceiver.name] if kind == "antnav" else []
        send = _child(f"{kind}-send", common + net + ["--connect", f"tcp/127.0.0.1:{port}"] + wait_for)
        limit = 30 + 2 * count / rate
        sent = _result(send, limit, f"{kind} sender")
        got = _result(recv, limit, f"{kind} receiver")
    finally:
        _kill(send, recv)
    if "error" in sent:
        raise RuntimeError(f"{kind} sender: {sent['error']}")
    if got["received"] < count + WARMUP:
        raise RuntimeError(f"{kind} receiver got {got['received']} of {count + WARMUP} scans")
    return got["latencies_ns"][WARMUP:]


def interleaved_hops(count: int, rate: float, rounds: int) -> tuple[dict, dict]:
    """antnav and raw one-hop runs taken in alternation, `rounds` each, samples pooled: on a shared
    machine the load drifts, and alternating keeps the drift out of the ratio."""
    per = max(1, count // rounds)
    pooled: dict[str, list[int]] = {"antnav": [], "raw": []}
    for k in range(rounds):
        for kind in ("antnav", "raw"):
            pooled[kind] += one_hop(kind, per, rate, f"bench_{kind[0]}{k}")
    out = []
    for kind in ("antnav", "raw"):
        row = percentiles(pooled[kind])
        row.update(rounds=rounds, warmup_per_round=WARMUP)
        out.append(row)
    return out[0], out[1]


def recorder_steps(steps: Sequence[float], step_seconds: float, robot: str, workdir: str) -> dict:
    """Offer each rate for `step_seconds` to a recorder process; count what it wrote per step."""
    from antnav.tools.info import describe

    port = free_port()
    path = os.path.join(workdir, "bench_recorder.mcap")
    net = ["--robot", robot, "--multicast", "off"]
    rec = send = None
    total = sum(step_seconds for _ in steps) + 0.5 * len(steps)
    try:
        rec = _program(["-m", "antnav.services.recorder.service", path, "--queue", "20000"]
                       + net + ["--listen", f"tcp/127.0.0.1:{port}"])
        send = _child("antnav-send", net + ["--connect", f"tcp/127.0.0.1:{port}", "--wait-for", "recorder",
                                            "--steps", ",".join(str(s) for s in steps),
                                            "--step-seconds", str(step_seconds), "--topic", "bench",
                                            "--timeout", "15"])
        sent = _result(send, 30 + 3 * total, "recorder sender")
        time.sleep(1.0)  # the recorder writes what is still queued
        rec.send_signal(signal.SIGTERM)
        out, err = rec.communicate(timeout=60)
    finally:
        _kill(send, rec)
    if "error" in sent:
        raise RuntimeError(f"recorder sender: {sent['error']}; recorder stderr: {err[-2000:]}")
    m = re.search(r"received (\d+), written (\d+), dropped (\d+)", out)
    received, written_total, dropped = (int(x) for x in m.groups()) if m else (-1, -1, -1)
    counts = {c["topic"]: c["count"] for c in describe(path)["channels"]}
    rows = []
    best = best_achieved = 0.0
    for step in sent["steps"]:
        written = counts.get(step["topic"], 0)
        ok = written == step["sent"] and step["achieved_hz"] >= 0.9 * step["offered_hz"]
        rows.append({"offered_hz": step["offered_hz"], "achieved_hz": step["achieved_hz"], "sent": step["sent"],
                     "written": written, "lost": step["sent"] - written, "sustained": ok})
        if ok and step["offered_hz"] > best:
            best, best_achieved = step["offered_hz"], step["achieved_hz"]
    return {"steps": rows, "received": received, "written": written_total, "dropped": dropped,
            "file_bytes": os.path.getsize(path), "max_sustained_hz": best, "max_sustained_achieved_hz": best_achieved}


def run_bench(count: int, rate: float, steps: Sequence[float], step_seconds: float, workdir: str,
              rounds: int = 3) -> dict:
    antnav, raw = interleaved_hops(count, rate, rounds)
    rec = recorder_steps(steps, step_seconds, "bench_rec", workdir) if steps else None
    out: dict[str, Any] = {
        "scan_bytes": scan_payload_size(), "beams": BEAMS, "rate_hz": rate, "count": antnav["count"],
        "antnav": antnav, "raw": raw,
        "ratio_p50": antnav["p50_ms"] / raw["p50_ms"] if raw["p50_ms"] > 0 else float("nan"),
        "ratio_p99": antnav["p99_ms"] / raw["p99_ms"] if raw["p99_ms"] > 0 else float("nan"),
        "recorder": rec,
    }
    met = list(verdicts(out["ratio_p50"], rec["max_sustained_hz"] if rec is not None else None).values())
    out["targets"] = {"ratio_p50_max": TARGET_RATIO, "recorder_min_hz": TARGET_RECORDER_HZ,
                      "ratio_p50_met": met[0], "recorder_met": met[1]}
    return out


def verdicts(ratio_p50: float, recorder_hz: float | None, max_ratio: float = TARGET_RATIO,
             min_recorder_hz: float = TARGET_RECORDER_HZ) -> dict[str, bool | None]:
    """The hop's p50 ratio and the recorder's sustained rate (None: not measured) against the targets."""
    return {
        f"antnav / raw one-hop p50 {ratio_p50:.2f}x <= {max_ratio}x": bool(ratio_p50 <= max_ratio),
        f"recorder sustained {recorder_hz or 0:.0f} >= {min_recorder_hz:.0f} scans/s":
            None if recorder_hz is None else bool(recorder_hz >= min_recorder_hz),
    }


def format_text(r: dict) -> str:
    a, w = r["antnav"], r["raw"]
    lines = [f"one hop, {r['beams']}-beam Scan ({r['scan_bytes']} bytes) at {r['rate_hz']:g} Hz, {r['count']} samples "
             f"each, {a['rounds']} alternating rounds:",
             f"  antnav (Service.publish -> Service decode): p50 {a['p50_ms']:.3f} ms  p99 {a['p99_ms']:.3f} ms  "
             f"mean {a['mean_ms']:.3f} ms  max {a['max_ms']:.3f} ms",
             f"  raw zenoh (put bytes -> callback):         p50 {w['p50_ms']:.3f} ms  p99 {w['p99_ms']:.3f} ms  "
             f"mean {w['mean_ms']:.3f} ms  max {w['max_ms']:.3f} ms",
             f"  ratio antnav / raw: p50 {r['ratio_p50']:.2f}x  p99 {r['ratio_p99']:.2f}x  "
             f"(target p50 <= {TARGET_RATIO}x: {'met' if r['targets']['ratio_p50_met'] else 'MISSED'})"]
    rec = r["recorder"]
    if rec is not None:
        lines.append("recorder (own process), offered rate steps:")
        for s in rec["steps"]:
            lines.append(f"  offered {s['offered_hz']:7.0f}/s  achieved {s['achieved_hz']:8.1f}/s  sent {s['sent']:6d}  "
                         f"written {s['written']:6d}  lost {s['lost']:5d}  {'sustained' if s['sustained'] else '-'}")
        lines.append(f"  recorder counts: received {rec['received']}, written {rec['written']}, dropped {rec['dropped']}")
        lines.append(f"  highest sustained rate with zero loss: {rec['max_sustained_hz']:.0f} scans/s offered, "
                     f"{rec['max_sustained_achieved_hz']:.0f} achieved "
                     f"(target >= {TARGET_RECORDER_HZ:.0f}: {'met' if r['targets']['recorder_met'] else 'MISSED'})")
    return "\n".join(lines)


def _role_main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="antnav bench transport --role")
    parser.add_argument("--role", choices=sorted(ROLES), required=True)
    parser.add_argument("--count", type=int, default=100)
    parser.add_argument("--rate", type=float, default=200.0)
    parser.add_argument("--timeout", type=float, default=30.0)
    parser.add_argument("--wait-for", default="")
    parser.add_argument("--steps", default="")
    parser.add_argument("--step-seconds", type=float, default=2.0)
    parser.add_argument("--pause", type=float, default=0.5)
    parser.add_argument("--topic", default="scan")
    add_common_args(parser)
    args = parser.parse_args(argv)
    config = config_from_args(args.role.replace("-", "_"), args)
    tune_interpreter()  # as every service process does (Service.cli)
    result = ROLES[args.role](args, config)
    print(json.dumps(result), flush=True)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--role" in argv:
        return _role_main(argv)
    parser = argparse.ArgumentParser(prog="antnav bench transport", description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--count", type=int, default=1000, help="latency samples per one-hop run (default 1000)")
    parser.add_argument("--rate", type=float, default=200.0, help="scans/s of the latency runs (default 200)")
    parser.add_argument("--steps", default="1000,2000,4000,8000,16000", help="recorder offered rates, scans/s")
    parser.add_argument("--step-seconds", type=float, default=2.0, help="seconds per recorder step (default 2)")
    parser.add_argument("--rounds", type=int, default=10, help="alternating antnav / raw latency rounds (default 10)")
    parser.add_argument("--check", action="store_true", help="exit 1 when a target is missed")
    args = parser.parse_args(argv)
    if args.count < 1 or args.rounds < 1 or not (args.rate > 0) or not (args.step_seconds > 0):
        parser.error("--count, --rounds, --rate and --step-seconds must be positive")
    try:
        steps = [float(s) for s in args.steps.split(",") if s.strip()]
    except ValueError:
        parser.error(f"--steps: expected comma-separated rates, got {args.steps!r}")
    with tempfile.TemporaryDirectory(prefix="antnav-bench-") as workdir:
        result = run_bench(args.count, args.rate, steps, args.step_seconds, workdir, rounds=args.rounds)
    if args.json:
        print(json.dumps(result, sort_keys=True))
    else:
        print(format_text(result))
    if not args.check:
        return 0
    rec = result["recorder"]
    return exit_code(verdicts(result["ratio_p50"], rec["max_sustained_hz"] if rec else None), "antnav bench transport")


if __name__ == "__main__":
    sys.exit(main())
