"""`antnav bench codec [--json] [--samples N] [--flush-mb MB]`: what one message costs the antnav layer.

For a 720-beam `Scan`, in this process, two ways:

- warm: the best of 5 repeats of 2000 back-to-back calls (the cost of the code itself);
- flushed: the median of N single calls, each after writing `--flush-mb` of memory (default 64)
  so that the caches hold nothing of the call. A sensor stream leaves the CPU idle between
  messages (5 ms at 200 Hz), and on a shared machine the caches are mostly cold again by then;
  this is the cost a hop pays.

What is timed: building the message (its checks included); `encode()` and `decode()` (msgspec's
msgpack encoder and decoder, every field checked, messages/codec.py); build + encode +
`Service.publish` onto a transport that keeps the payload; and a service's whole receive path on a running
service (the subscription callback to the start of the handler, decode included; handled at once
when the service is idle, as it nearly always is here). For scale,
the raw equivalents of `antnav bench transport`: the raw sender's `struct.pack` + payload, and
the raw receiver's stamp read.
"""
from __future__ import annotations

import argparse
import json
import struct
import sys
import threading
import time
import timeit
from typing import Callable, Sequence

import numpy as np

from antnav.messages import Scan
from antnav.services.runtime import Service, ServiceConfig

from .targets import exit_code

BEAMS = 720
# Budgets of the two paths a hop pays, cold caches (`--check`): 100 us each is 2 % of the 5 ms
# between the messages of a 200 Hz stream, well above the measured 30 us (docs/recording.md).
TARGETS_US = {"build_encode_publish": 100.0, "receive_to_handler": 100.0}


class _KeepTransport:
    """The transport surface a Service uses, keeping the last payload and the subscription callback."""

    def __init__(self):
        self.last = b""
        self.callback: Callable | None = None

    def publish(self, key, payload):
        self.last = payload

    def subscribe(self, key, callback, with_key=True):
        self.callback = callback

    def queryable(self, key, handler):
        return None

    def liveliness_token(self, key):
        return None


class _Receiver(Service):
    name = "bench_codec_receiver"

    def setup(self):
        self.subscribe("scan", Scan, self.on_scan, check_age=False)

    handled = 0
    handled_ns = 0

    def on_scan(self, msg):
        self.handled_ns = time.perf_counter_ns()
        self.handled += 1


def _scan(ranges: np.ndarray) -> Scan:
    return Scan(stamp=time.time_ns(), seq=1, angle_min=-np.pi, angle_increment=2 * np.pi / BEAMS, range_min=0.05,
                range_max=12.0, ranges=ranges, scan_time=0.1)


def warm_us(fn: Callable[[], object], number: int = 2000) -> float:
    return min(timeit.repeat(fn, number=number, repeat=5)) / number * 1e6


def flushed_us(fn: Callable[[], object], samples: int, flush: np.ndarray,
               end_ns: Callable[[], int] | None = None) -> float:
    """Median time of single calls of `fn`, each after touching every cache line of `flush`.
    end_ns: where the call's time ends (default: when fn returns)."""
    times = []
    for _ in range(samples):
        flush[::8] += 1.0
        t0 = time.perf_counter_ns()
        fn()
        times.append((end_ns() if end_ns else time.perf_counter_ns()) - t0)
    return float(np.median(times)) / 1e3


def run_bench(samples: int, flush_mb: float) -> dict:
    flush = np.zeros(int(flush_mb * 1024 * 1024) // 8)
    ranges = np.full(BEAMS, 3.0, np.float32)
    sender = Service(ServiceConfig(service="bench_codec_sender", robot="bench"), _KeepTransport())
    msg = _scan(ranges)
    payload = msg.encode()
    pad = bytes(len(payload) - 8)

    def send():
        sender.publish("scan", _scan(ranges))

    rx_transport = _KeepTransport()
    receiver = _Receiver(ServiceConfig(service=_Receiver.name, robot="bench"), rx_transport)
    loop = threading.Thread(target=receiver.run, daemon=True)
    loop.start()
    if not receiver.running.wait(5.0):
        raise RuntimeError("the receiving service did not start")
    try:
        def receive():
            before = receiver.handled
            rx_transport.callback(payload)
            deadline = time.monotonic() + 1.0
            while receiver.handled == before and time.monotonic() < deadline:
                time.sleep(0)  # the loop thread had the service (a timer): the message went to its queue
            if receiver.handled == before:
                raise RuntimeError("the receiving service did not handle the message")

        rows = {
            "build": (warm_us(lambda: _scan(ranges)), flushed_us(lambda: _scan(ranges), samples, flush)),
            "encode": (warm_us(msg.encode), flushed_us(msg.encode, samples, flush)),
            "build_encode_publish": (warm_us(send), flushed_us(send, samples, flush)),
            "decode": (warm_us(lambda: Scan.decode(payload)), flushed_us(lambda: Scan.decode(payload), samples, flush)),
            "receive_to_handler": (warm_us(receive),
                                   flushed_us(receive, samples, flush, end_ns=lambda: receiver.handled_ns)),
            "raw_send": (warm_us(lambda: struct.pack("<q", time.time_ns()) + pad),
                         flushed_us(lambda: struct.pack("<q", time.time_ns()) + pad, samples, flush)),
            "raw_receive": (warm_us(lambda: struct.unpack_from("<q", payload)[0]),
                            flushed_us(lambda: struct.unpack_from("<q", payload)[0], samples, flush)),
        }
    finally:
        receiver.stop()
        loop.join(5.0)
    return {"scan_bytes": len(payload), "samples": samples, "flush_mb": flush_mb,
            "us": {name: {"warm": w, "flushed": f} for name, (w, f) in rows.items()}}


LABELS = {
    "build": "build the Scan",
    "encode": "encode()",
    "build_encode_publish": "build + encode + Service.publish",
    "decode": "decode() (every field checked)",
    "receive_to_handler": "subscription callback -> handler (decode included)",
    "raw_send": "raw: struct.pack + payload",
    "raw_receive": "raw: read the stamp",
}


def format_text(r: dict) -> str:
    lines = [f"720-beam Scan ({r['scan_bytes']} bytes); warm: back to back; flushed: median of {r['samples']} "
             f"calls after writing {r['flush_mb']:g} MB", f"  {'':52s} {'warm':>9s} {'flushed':>9s}"]
    for name, row in r["us"].items():
        lines.append(f"  {LABELS[name]:52s} {row['warm']:7.2f} us {row['flushed']:7.1f} us")
    return "\n".join(lines)


def verdicts(result: dict, targets_us: dict[str, float] = TARGETS_US) -> dict[str, bool]:
    """The flushed (cold-cache) cost of each targeted path of ``result`` against its budget."""
    out = {}
    for name, limit in targets_us.items():
        value = result["us"][name]["flushed"]
        out[f"{LABELS[name]}, flushed: {value:.1f} us <= {limit:g} us"] = value <= limit
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="antnav bench codec", description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--samples", type=int, default=100, help="flushed calls per figure (default 100)")
    parser.add_argument("--flush-mb", type=float, default=64.0, help="memory written before each flushed call")
    parser.add_argument("--check", action="store_true", help="exit 1 when a target is missed")
    args = parser.parse_args(argv)
    if args.samples < 1 or not args.flush_mb > 0:
        parser.error("--samples and --flush-mb must be positive")
    result = run_bench(args.samples, args.flush_mb)
    print(json.dumps(result, sort_keys=True) if args.json else format_text(result))
    return exit_code(verdicts(result), "antnav bench codec") if args.check else 0


if __name__ == "__main__":
    sys.exit(main())
