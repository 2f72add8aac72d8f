"""The `antnav` command: one entry point, one sub-command per job.

Sub-commands are imported lazily so `antnav status` does not pay for numba or matplotlib.
"""
from __future__ import annotations

import importlib
import sys

# sub-command -> (module, function, one-line help)
COMMANDS: dict[str, tuple[str, str, str]] = {
    "sim": ("antnav.stack.sim", "main", "run the whole stack in simulation (the default first run)"),
    "launch": ("antnav.launch.launcher", "main", "start the services of a profile as separate processes"),
    "status": ("antnav.launch.status", "main", "list the services alive on the network, with their health"),
    "run": ("antnav.launch.registry", "run_main", "run one service by name in this process"),
    "record": ("antnav.services.recorder.service", "main", "record antnav/<robot>/** to MCAP"),
    "info": ("antnav.tools.info", "main", "summarise an MCAP recording"),
    "recover": ("antnav.tools.recover", "main", "salvage a recording whose writer was killed"),
    "replay": ("antnav.tools.replay", "main", "republish a recording, or re-run one stage against it"),
    "clip": ("antnav.tools.clip", "main", "cut a time window out of a recording (for golden clips)"),
    "plot": ("antnav.tools.plot", "main", "draw the map, trajectory and distance-to-goal of a recording"),
    "import": ("antnav.importers.cli", "main", "convert a laser log (CARMEN) to MCAP"),
    "paper": ("antnav.gridworld.paper", "main", "reproduce the paper's Tables 2 and 3 in the grid world"),
    "bench": ("antnav.cli", "bench_main", "benchmarks: cycle, transport, codec, sim, map"),
}

BENCHES: dict[str, tuple[str, str]] = {
    "cycle": ("antnav.bench.cycle", "one perception + sub-goal + improved-ACO cycle, p50/p99"),
    "transport": ("antnav.bench.transport", "one-hop Scan latency vs raw zenoh, recorder throughput"),
    "codec": ("antnav.bench.codec", "one Scan's build, encode, publish, decode and receive path, warm and cold"),
    "sim": ("antnav.bench.sim", "ray-cast time and lockstep world steps per second"),
    "map": ("antnav.bench.map", "memory update and goal-distance field p50/p99; --movingai: the reach table"),
}


def _usage() -> str:
    width = max(len(k) for k in COMMANDS)
    lines = ["usage: antnav COMMAND [ARGS...]", "", "commands:"]
    lines += [f"  {name.ljust(width)}  {help_}" for name, (_, _, help_) in COMMANDS.items()]
    lines += ["", "antnav COMMAND --help for the flags of each command."]
    return "\n".join(lines)


def _call(module: str, func: str, argv: list[str]) -> int:
    fn = getattr(importlib.import_module(module), func)
    code = fn(argv)
    return int(code or 0)


def bench_main(argv: list[str]) -> int:
    if not argv or argv[0] not in BENCHES:
        print("usage: antnav bench {" + ",".join(BENCHES) + "} [ARGS...]", file=sys.stderr)
        for name, (_, help_) in BENCHES.items():
            print(f"  {name:10s} {help_}", file=sys.stderr)
        return 2
    return _call(BENCHES[argv[0]][0], "main", argv[1:])


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(_usage())
        return 0 if argv else 2
    if argv[0] == "--version":
        from importlib.metadata import version

        print(version("antnav"))
        return 0
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"antnav: unknown command {name!r}\n\n{_usage()}", file=sys.stderr)
        return 2
    module, func, _ = COMMANDS[name]
    try:
        return _call(module, func, rest)
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
