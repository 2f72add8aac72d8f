"""`antnav status [--robot R] [--watch [S]]`: the services alive on the network and their health.

One row per service: robot, service, host (robot or laptop, from the launcher that runs it), pid,
state, uptime, restarts (counted by its launcher), input rates (messages per second over the last
seconds), errors (decode / stale / handler) and the last warning or error it logged. Below the
table: what each launcher faces the network with (TLS, or PLAINTEXT when launched with --insecure),
the services a launcher runs that are not alive, topics sent but never received (a publication the
robot's access control denies shows here: the planner sent cmd_vel, the motor received none), and
how long the answer took. `--watch` refreshes every S seconds (default 1). The queries run
concurrently and end at `--timeout` (default 1 s), so the answer never takes longer.
"""
from __future__ import annotations

import argparse
import json
import sys
import threading
import time

from antnav.messages import Health, MessageError
from antnav.services.runtime.config import ConfigError

from .client import add_client_args, open_client
from .network import LinkError

LAUNCHER_PREFIX = "launch-"
MIN_UPTIME_S = 3.0  # a receiver younger than this may simply not have been sent anything yet
MIN_SENT = 5


def collect(transport, robot: str | None, timeout_s: float = 1.0, launchers: list | None = None) -> list[dict]:
    """One row per alive service: robot, service, and its Health (None if the status query got no answer).
    The launchers' own reports go to `launchers` when a list is given."""
    scope = robot or "*"
    alive: list[str] = []
    replies: list[tuple[str, bytes]] = []
    t = threading.Thread(target=lambda: alive.extend(transport.alive(f"antnav/{scope}/alive/*", timeout_s=timeout_s)))
    t.start()
    replies = transport.query(f"antnav/{scope}/status/*", timeout_s=timeout_s)
    t.join()
    rows = []
    for key in alive:
        parts = key.split("/")
        rows.append({"robot": parts[1], "service": parts[3], "health": None})
    by_key = {(r["robot"], r["service"]): r for r in rows}
    for _key, payload in replies:
        try:
            h = Health.decode(payload)
        except MessageError:
            continue
        if h.service.startswith(LAUNCHER_PREFIX):
            if launchers is not None:
                launchers.append(h)
            continue
        row = by_key.get((h.robot, h.service))
        if row is not None:
            row["health"] = h
    return sorted(rows, key=lambda r: (r["robot"], r["service"]))


def delivery_problems(healths: list[Health], senders: set[str] | None = None) -> list[str]:
    """Topics that services sent and a subscriber of theirs never received (one line each, starting
    with "<topic> to <receiver>:"): what a publication denied by the robot's access control, or lost
    on the way, looks like."""
    out = []
    for rx in healths:
        if rx.uptime_s < MIN_UPTIME_S or rx.service.startswith(LAUNCHER_PREFIX):
            continue
        for topic, got in sorted(rx.msgs_in.items()):
            if got:
                continue
            tx = [h for h in healths if h.robot == rx.robot and h.msgs_out.get(topic, 0) >= MIN_SENT
                  and h.service != rx.service and (senders is None or h.service in senders)]
            if tx:
                sent = ", ".join(f"{h.service} sent {h.msgs_out[topic]}" for h in tx)
                out.append(f"{topic} to {rx.service}: {sent}, {rx.service} on robot {rx.robot} received none: the "
                           f"robot's access control does not let the sending host publish {topic} "
                           f"(access.operators / access.planners in the profile), or the link drops it")
    return out


def _rates(h: Health) -> str:
    rates = {k[6:]: v for k, v in h.extra.items() if k.startswith("in_hz.")}
    if rates:
        return " ".join(f"{t}:{v:.1f}" for t, v in sorted(rates.items()))
    return " ".join(f"{t}:{n}" for t, n in sorted(h.msgs_in.items())) or "-"


def render(rows: list[dict], launchers: list[Health] | None = None, elapsed_s: float | None = None) -> str:
    launchers = launchers or []
    where = {}  # (robot, service) -> the launcher reporting it
    for lh in launchers:
        for key in lh.extra:
            if key.startswith("state."):
                where[(lh.robot, key[6:])] = lh
    lines = []
    if not rows:
        lines.append("no antnav service is alive on this network (or none this host may see)")
    else:
        table = [("robot", "service", "host", "pid", "state", "up (s)", "restarts", "in (msg/s)", "err d/s/h",
                  "last error")]
        for r in rows:
            h = r["health"]
            lh = where.get((r["robot"], r["service"]))
            host = str(lh.extra.get(f"host.{r['service']}", lh.extra.get("host", "?"))) if lh else "-"
            restarts = str(lh.extra.get(f"restarts.{r['service']}", "")) if lh else ""
            if h is None:
                table.append((r["robot"], r["service"], host, "?", "no answer", "", restarts, "", "", ""))
                continue
            err = str(h.extra.get("last_error", ""))
            if err:
                err = f"{err[:70]} ({h.extra.get('last_error_age_s', '?')} s ago)"
            table.append((r["robot"], r["service"], host, str(h.pid), h.state, f"{h.uptime_s:.0f}", restarts,
                          _rates(h), f"{h.decode_errors}/{h.stale_drops}/{h.extra.get('handler_errors', 0)}", err))
        widths = [max(len(row[i]) for row in table) for i in range(len(table[0]))]
        lines += ["  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip() for row in table]
    alive = {(r["robot"], r["service"]) for r in rows}
    for lh in sorted(launchers, key=lambda h: (h.robot, h.service)):
        link = lh.extra.get("link", "")
        flag = "WARNING: " if lh.extra.get("insecure") else ""
        lines.append(f"{flag}robot {lh.robot}, {lh.service} on {lh.extra.get('hostname', '?')}: {link}")
        for key, state in sorted(lh.extra.items()):
            if key.startswith("state.") and (lh.robot, key[6:]) not in alive:
                code = lh.extra.get(f"exit.{key[6:]}")
                lines.append(f"  {key[6:]}: not alive ({state}{'' if code is None else f', last exit {code}'})")
    healths = [r["health"] for r in rows if r["health"] is not None]
    lines += [f"problem: {p}" for p in delivery_problems(healths)]
    if elapsed_s is not None:
        lines.append(f"answered in {elapsed_s * 1e3:.0f} ms")
    return "\n".join(lines)


def as_json(rows: list[dict], launchers: list[Health], elapsed_s: float) -> str:
    out = []
    for r in rows:
        h = r["health"]
        out.append({"robot": r["robot"], "service": r["service"],
                    "health": None if h is None else {k: getattr(h, k) for k in (
                        "pid", "state", "uptime_s", "msgs_in", "msgs_out", "decode_errors", "stale_drops",
                        "last_proc_ms", "max_proc_ms", "extra")}})
    return json.dumps({"services": out, "launchers": [{"robot": h.robot, "name": h.service, **h.extra}
                                                      for h in launchers],
                       "problems": delivery_problems([r["health"] for r in rows if r["health"] is not None]),
                       "elapsed_s": elapsed_s}, indent=2)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="antnav status", description=__doc__.split("\n\n")[0])
    add_client_args(parser)
    parser.add_argument("--all-robots", action="store_true", help="list every robot's services")
    parser.add_argument("--timeout", type=float, default=1.0, help="seconds the queries may take (default 1)")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--watch", nargs="?", type=float, const=1.0, default=None, metavar="S",
                        help="refresh every S seconds (default 1) until Ctrl-C")
    args = parser.parse_args(argv)
    try:
        transport, profile, _endpoint = open_client(args, "status")
    except ConfigError as exc:  # a bad argument or file: exit code 2, as for every command
        print(f"antnav status: {exc}", file=sys.stderr)
        return 2
    except LinkError as exc:
        print(f"antnav status: {exc}", file=sys.stderr)
        return 1
    robot = None if args.all_robots else (args.robot or (profile.robot if profile else None))
    tty = sys.stdout.isatty()
    try:
        with transport:
            while True:
                t0 = time.monotonic()
                launchers: list[Health] = []
                rows = collect(transport, robot, args.timeout, launchers)
                elapsed = time.monotonic() - t0
                if args.json:
                    print(as_json(rows, launchers, elapsed), flush=True)
                else:
                    clear = "\x1b[H\x1b[2J" if tty and args.watch else ""
                    print(clear + render(rows, launchers, elapsed), flush=True)
                if args.watch is None:
                    return 0
                time.sleep(max(0.0, args.watch - (time.monotonic() - t0)))
                if not tty:
                    print(flush=True)
    except KeyboardInterrupt:
        return 0


if __name__ == "__main__":
    sys.exit(main())
