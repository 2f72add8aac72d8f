"""`antnav status [--robot R]`: the services alive on the network (liveliness tokens) and their health."""
from __future__ import annotations

import argparse
import json
import sys

from antnav.messages import Health, MessageError
from antnav.services.runtime.config import add_common_args, config_from_args
from antnav.services.runtime.transport import ZenohTransport

DEFAULT_ROUTER = "tcp/127.0.0.1:7447"


def collect(transport, robot: str | None, timeout_s: float = 1.0) -> list[dict]:
    """One row per alive service: robot, service, and its Health (None if the status query got no answer)."""
    pattern = f"antnav/{robot or '*'}/alive/*"
    rows = []
    for key in transport.alive(pattern, timeout_s=timeout_s):
        parts = key.split("/")
        rows.append({"robot": parts[1], "service": parts[3], "health": None})
    by_key = {(r["robot"], r["service"]): r for r in rows}
    for key, payload in transport.query(f"antnav/{robot or '*'}/status/*", timeout_s=timeout_s):
        try:
            h = Health.decode(payload)
        except MessageError:
            continue
        row = by_key.get((h.robot, h.service))
        if row is not None:
            row["health"] = h
    return sorted(rows, key=lambda r: (r["robot"], r["service"]))


def render(rows: list[dict]) -> str:
    if not rows:
        return "no antnav service is alive on this network"
    table = [("robot", "service", "pid", "state", "up (s)", "in", "out", "decode err", "stale", "last ms")]
    for r in rows:
        h = r["health"]
        if h is None:
            table.append((r["robot"], r["service"], "?", "no answer", "", "", "", "", "", ""))
            continue
        table.append((r["robot"], r["service"], str(h.pid), h.state, f"{h.uptime_s:.0f}",
                      " ".join(f"{k}:{v}" for k, v in sorted(h.msgs_in.items())),
                      " ".join(f"{k}:{v}" for k, v in sorted(h.msgs_out.items())),
                      str(h.decode_errors), str(h.stale_drops), f"{h.last_proc_ms:.2f}"))
    widths = [max(len(row[i]) for row in table) for i in range(len(table[0]))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(row, widths)) for row in table)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="antnav status", description=__doc__)
    add_common_args(parser)
    parser.add_argument("--all-robots", action="store_true", help="list every robot's services")
    parser.add_argument("--timeout", type=float, default=1.0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    if not args.connect and not args.listen:
        args.connect = [DEFAULT_ROUTER]  # the launcher's router on this machine
    if "--mode" not in (argv or sys.argv):
        # A one-shot tool: client mode makes open() wait for the router, so the first query sees the network.
        args.mode = "client"
    cfg = config_from_args("status", args)
    robot = None if args.all_robots or args.robot == "antnav" and "--robot" not in (argv or []) else cfg.robot
    with ZenohTransport(cfg) as transport:
        rows = collect(transport, robot, args.timeout)
    if args.json:
        out = []
        for r in rows:
            h = r["health"]
            out.append({"robot": r["robot"], "service": r["service"],
                        "health": None if h is None else {k: getattr(h, k) for k in (
                            "pid", "state", "uptime_s", "msgs_in", "msgs_out", "decode_errors", "stale_drops",
                            "last_proc_ms", "max_proc_ms", "extra")}})
        print(json.dumps(out, indent=2))
    else:
        print(render(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
