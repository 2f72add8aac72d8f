"""The `antnav` command: one entry point, one sub-command per job.

Sub-commands are imported lazily so `antnav status` does not pay for numba or matplotlib.
"""
from __future__ import annotations

import importlib
import os
import sys

# sub-command -> (module, function, one-line help)
COMMANDS: dict[str, tuple[str, str, str]] = {
    "sim": ("antnav.stack.sim", "main", "run the whole stack in simulation (the default first run)"),
    "launch": ("antnav.launch.launcher", "main", "start the services of a profile as separate processes"),
    "status": ("antnav.launch.status", "main", "list the services alive on the network, with their health"),
    "goal": ("antnav.launch.goal", "main", "give a running robot a goal (--wait: follow it), or --cancel it"),
    "drive": ("antnav.launch.drive", "main", "drive the robot by hand for a moment (tries the motors)"),
    "certs": ("antnav.launch.certs", "main", "make a private CA and a certificate per host (TLS set-up)"),
    "run": ("antnav.launch.registry", "run_main", "run one service by name in this process"),
    "record": ("antnav.services.recorder.service", "main", "record antnav/<robot>/** to MCAP"),
    "info": ("antnav.tools.info", "main", "summarise an MCAP recording"),
    "recover": ("antnav.tools.recover", "main", "salvage a recording whose writer was killed"),
    "replay": ("antnav.tools.replay", "main", "republish a recording, or re-run one stage against it"),
    "clip": ("antnav.tools.clip", "main", "cut a time window out of a recording (for golden clips)"),
    "plot": ("antnav.tools.plot", "main", "draw the map, trajectory and distance-to-goal of a recording"),
    "import": ("antnav.importers.cli", "main", "convert a laser log (CARMEN) to MCAP"),
    "paper": ("antnav.gridworld.paper", "main", "the paper's Tables 2 and 3 and its claims, beside ours (a bench run preset)"),
    "foxglove": ("antnav.foxglove.service", "main", "serve the robot live to the Foxglove viewer (WebSocket)"),
    "export": ("antnav.foxglove.export", "main", "convert a recording for a viewer: export foxglove IN OUT"),
    "bench": ("antnav.cli", "bench_main",
              "benchmarks: run (every planner on every map), report, cycle, transport, codec, sim, link, foxglove, map"),
}

BENCHES: dict[str, tuple[str, str]] = {
    "run": ("antnav.bench.run", "every planner on every map or scenario: results.json, report.md, figures"),
    "report": ("antnav.bench.report", "write report.md and the figures again from a run's results.json"),
    "cycle": ("antnav.bench.cycle", "one perception + sub-goal + improved-ACO cycle, p50/p99"),
    "transport": ("antnav.bench.transport", "one-hop Scan latency vs raw zenoh, recorder throughput"),
    "codec": ("antnav.bench.codec", "one Scan's build, encode, publish, decode and receive path, warm and cold"),
    "sim": ("antnav.bench.sim", "ray-cast time and lockstep world steps per second"),
    "link": ("antnav.bench.link", "robot and laptop in two network namespaces over TLS: start-up, status, cut link"),
    "foxglove": ("antnav.bench.foxglove", "scan-to-command p50 of a real-time sim with and without the live bridge"),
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
    if not argv or argv[0] in ("-h", "--help"):
        print("usage: antnav bench {" + ",".join(BENCHES) + "} [ARGS...]")
        for name, (_, help_) in BENCHES.items():
            print(f"  {name:10s} {help_}")
        return 0 if argv else 2
    if argv[0] not in BENCHES:
        print(f"antnav bench: unknown benchmark {argv[0]!r} (antnav bench --help lists them)", file=sys.stderr)
        return 2
    return _call(BENCHES[argv[0]][0], "main", argv[1:])


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help", "help", "--version"):
        return _guarded("antnav", lambda: _top_level(argv))
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"antnav: unknown command {name!r} (antnav --help lists the commands)", file=sys.stderr)
        return 2
    module, func, _ = COMMANDS[name]
    return _guarded(f"antnav {name}", lambda: _call(module, func, rest))


def _top_level(argv: list[str]) -> int:
    if argv and argv[0] == "--version":
        from importlib.metadata import version

        print(version("antnav"))
        return 0
    print(_usage())
    return 0 if argv else 2


def _guarded(label: str, run) -> int:
    """Run a command so that an error is one line on stderr and an exit code, never a traceback:
    a bad argument (argparse's message without its usage block) or bad input (a typed error of
    the tools: missing, unreadable or damaged file, a configuration that cannot be used) -> 2, a
    closed pipe (`antnav info F | head`) -> 141 as for SIGPIPE, anything else -> 1 (with
    ANTNAV_TRACEBACK=1 the traceback is shown)."""
    import argparse

    def one_line_error(parser, message):
        parser.exit(2, f"{parser.prog}: error: {message} (see {parser.prog} --help)\n")

    plain_error, argparse.ArgumentParser.error = argparse.ArgumentParser.error, one_line_error
    try:
        return run()
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        devnull = os.open(os.devnull, os.O_WRONLY)  # the interpreter's last flush must not fail again
        os.dup2(devnull, sys.stdout.fileno())
        print(f"{label}: output closed early (broken pipe)", file=sys.stderr)
        return 141
    except (OSError, ValueError, RuntimeError) as exc:  # the tools' typed errors all derive from these
        if os.environ.get("ANTNAV_TRACEBACK"):
            raise
        text = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        print(f"{label}: {text}", file=sys.stderr)
        return 2
    except Exception as exc:
        if os.environ.get("ANTNAV_TRACEBACK"):
            raise
        print(f"{label}: internal error: {type(exc).__name__}: {exc} (ANTNAV_TRACEBACK=1 shows where)",
              file=sys.stderr)
        return 1
    finally:
        argparse.ArgumentParser.error = plain_error


if __name__ == "__main__":
    sys.exit(main())
