"""Checks of a launch profile before anything starts (`antnav launch`, and `antnav sim` through
antnav.stack.check).

A profile that cannot run must fail at once, with one line naming what is wrong and exit code 2,
not start processes that die in setup and are restarted into the same failure. Checked here:
the robot name; the Zenoh router and listen endpoints (their form, and that the router's port,
where the launcher listens, is free); every service's name (a registered service, or an
importable `module:Class`), its extra arguments (parsed as the service would), and its
parameters, built with the service's own parameter code (so a misspelt key or a bad value is
named as the service would name it), with the sanity limits of docs/stack.md (the motor's
deadline, a perception grid's size) and, for the simulator, the scenario (loaded, its start and
goal placed). No process is started and no file is written.
"""
from __future__ import annotations

import argparse
import dataclasses
import errno
import importlib
import ipaddress
import os
import socket
from typing import Any, Callable

from antnav.messages.keys import check_name
from antnav.services.runtime.config import ConfigError, ServiceConfig, add_common_args, config_from_args

from .profile import Profile, ServiceEntry
from .registry import SERVICES

# Zenoh's endpoint protocols; those with a host:port address are checked further.
IP_PROTOCOLS = ("tcp", "udp", "tls", "quic", "ws")
OTHER_PROTOCOLS = ("unixsock-stream", "unixpipe", "serial", "vsock")
MAX_GRID_SIDE = 1001  # cells per side of a perception grid (a 1001 x 1001 grid is 1 MB per scan)


def check_endpoint(text: Any, where: str, must_be_free: bool = False) -> None:
    """PROTO/HOST:PORT with a known protocol and a port in 0..65535; with must_be_free, nobody
    listens on it yet (the launcher's router is about to)."""
    if not isinstance(text, str) or "/" not in text:
        raise ConfigError(f"{where}: {text!r} is not a Zenoh endpoint (PROTO/ADDRESS, e.g. tcp/127.0.0.1:7447)")
    proto, _, address = text.partition("/")
    address = address.split("#", 1)[0]  # endpoint options after '#'
    if proto in OTHER_PROTOCOLS:
        return
    if proto not in IP_PROTOCOLS:
        raise ConfigError(f"{where}: {text!r}: unknown protocol {proto!r} (one of {', '.join(IP_PROTOCOLS)})")
    host, sep, port_text = address.rpartition(":")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    if not sep or not host or not port_text.isdigit() or not 0 <= int(port_text) <= 65535:
        raise ConfigError(f"{where}: {text!r}: expected HOST:PORT with a port in 0..65535")
    try:
        ipaddress.ip_address(host)
    except ValueError:
        if not all(part and len(part) < 64 and part.replace("-", "").isalnum() for part in host.split(".")):
            raise ConfigError(f"{where}: {text!r}: {host!r} is neither an IP address nor a host name") from None
    port = int(port_text)
    if must_be_free and port and proto in ("tcp", "tls", "ws"):
        check_port_free(host, port, where)


def check_port_free(host: str, port: int, where: str) -> None:
    """Nobody listens on host:port (a bind succeeds; the socket is closed again at once)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # a port in TIME_WAIT is free
        try:
            sock.bind((host, port))
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise ConfigError(f"{where}: port {port} on {host} is in use") from None
            if exc.errno == errno.EADDRNOTAVAIL:
                raise ConfigError(f"{where}: {host} is not an address of this host") from None
            raise ConfigError(f"{where}: cannot listen on {host}:{port}: {exc.strerror}") from None


class _ArgsParser(argparse.ArgumentParser):
    def error(self, message):
        raise ConfigError(message)


def service_class(entry: ServiceEntry):
    """The Service subclass an entry names, imported; ConfigError for an unknown one."""
    target = entry.cls or SERVICES.get(entry.name)
    if target is None:
        raise ConfigError(f"services.{entry.name}: no such service (known: {', '.join(sorted(SERVICES))}; "
                          f"or give class: module:Class)")
    module, sep, name = str(target).partition(":")
    if not sep:
        raise ConfigError(f"services.{entry.name}.class: {target!r}: expected module:Class")
    try:
        cls = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"services.{entry.name}.class: cannot import {target!r}: {exc}") from None
    return cls


def service_config(profile: Profile, entry: ServiceEntry, cls) -> tuple[ServiceConfig, argparse.Namespace]:
    """The config the service would build from its command line (the launcher's flags, the
    entry's parameters, its extra arguments and their --param overrides), without starting it."""
    parser = _ArgsParser(prog=f"services.{entry.name}.args", add_help=False)
    add_common_args(parser)
    cls.add_arguments(parser)
    argv = ["--robot", profile.robot, "--mode", "peer", "--connect", profile.router, *entry.args]
    try:
        args = parser.parse_args(argv)
    except ConfigError as exc:
        raise ConfigError(f"services.{entry.name}.args: {exc}") from None
    args.profile = None  # the entry's parameters come from the parsed profile itself
    config = config_from_args(cls.name, args)
    params = {**dict(entry.params), **dict(config.params)}  # --param in args wins, as in the service
    return dataclasses.replace(config, params=params, profile=profile.path), args


# --------------------------------------------------------------------------- parameters per service
def _lidar(config: ServiceConfig, _args) -> None:
    from antnav.services.lidar.service import LidarServiceParams
    from antnav.services.runtime.params import build_params
    from antnav.services.sim.scenario import MAX_BEAMS

    p = build_params(LidarServiceParams, config.params, "lidar")
    if p.beams > MAX_BEAMS:
        raise ConfigError(f"lidar: beams {p.beams} is over the limit of {MAX_BEAMS}")


def _motor(config: ServiceConfig, _args) -> None:
    from antnav.services.motor.service import MotorParams
    from antnav.services.runtime.params import build_params

    build_params(MotorParams, config.params, "motor")


def _odometry(config: ServiceConfig, _args) -> None:
    from antnav.services.odometry.service import stage_from_params

    stage_from_params(config.params)


def _perception(config: ServiceConfig, _args) -> None:
    from antnav.services.perception.service import stage_from_params

    params = stage_from_params(config.params).params
    side = perception_grid_side(params, None)
    if side is not None and side > MAX_GRID_SIDE:
        raise ConfigError(f"perception: a grid of {side} x {side} cells is over the limit of {MAX_GRID_SIDE} per side "
                          f"(resolution {params.resolution} m)")


def perception_grid_side(params, range_max: float | None) -> int | None:
    """Cells per side of the perception grid these parameters give for a LiDAR of `range_max`
    (None when it depends on a range that is not known here)."""
    from antnav.services.perception.local_grid import grid_size

    radius = params.max_range if range_max is None else min(range_max, params.max_range or range_max)
    if params.grid_cells is None and radius is None:
        return None
    try:
        return grid_size(radius or 1.0, params.resolution, params.grid_cells)
    except ValueError as exc:
        raise ConfigError(f"perception: {exc}") from None


def _subgoal(config: ServiceConfig, _args) -> None:
    from antnav.services.subgoal.service import stage_from_params

    stage_from_params(config.params)


def _planner(config: ServiceConfig, _args) -> None:
    from antnav.services.planner.service import stage_from_params

    stage_from_params(config.params, config.seed)


def _sim(config: ServiceConfig, _args) -> None:
    from antnav.services.runtime.params import build_params
    from antnav.services.sim.scenario import ScenarioError, load_scenario
    from antnav.services.sim.service import SimParams
    from antnav.services.sim.world import check_placement

    p = build_params(SimParams, config.params, "sim")
    try:
        scenario = load_scenario(p.scenario)
        check_placement(scenario)
    except ScenarioError as exc:
        raise ConfigError(f"sim: scenario {p.scenario}: {exc}") from None


def _recorder(config: ServiceConfig, args) -> None:
    from antnav.services.recorder.service import RecorderParams, RecordingLock
    from antnav.services.runtime.mcapfile import parts_of

    p = RecorderParams.from_sources(config, args)
    folder = os.path.dirname(os.path.abspath(p.path))
    if os.path.exists(folder) and not (os.path.isdir(folder) and os.access(folder, os.W_OK)):
        raise ConfigError(f"recorder: cannot write into {folder!r}")
    if os.path.isdir(p.path):
        raise ConfigError(f"recorder: path {p.path!r} is a folder")
    if not p.overwrite and any(os.path.exists(part) for part in parts_of(p.path)):
        raise ConfigError(f"recorder: {p.path!r} exists; the recorder does not overwrite it (set overwrite: true, "
                          f"or pick another path)")
    holder = RecordingLock.holder(p.path)
    if holder is not None:
        raise ConfigError(f"recorder: {p.path!r} is being recorded by another recorder (pid {holder.get('pid', '?')} "
                          f"on {holder.get('host', '?')})")


CHECKS: dict[str, Callable[[ServiceConfig, argparse.Namespace], None]] = {
    "lidar": _lidar, "motor": _motor, "odometry": _odometry, "perception": _perception, "subgoal": _subgoal,
    "planner": _planner, "sim": _sim, "recorder": _recorder,
}


def check_service(profile: Profile, entry: ServiceEntry) -> None:
    """One service entry: its name, class, arguments and parameters; ConfigError (one line)."""
    where = f"services.{entry.name}"
    try:
        check_name(entry.name, "service")
        cls = service_class(entry)
        config, args = service_config(profile, entry, cls)
        check = CHECKS.get(cls.name) if entry.cls is None else None  # a class of its own checks itself
        if check is not None:
            check(config, args)
    except (TypeError, ValueError) as exc:  # ConfigError, a name's error, a parameter class's validation
        text = (str(exc).splitlines() or [type(exc).__name__])[0]
        if text.startswith(f"{entry.name}: "):
            text = text[len(entry.name) + 2:]
        raise ConfigError(text if text.startswith(where) else f"{where}: {text}") from None


def check_profile(profile: Profile, host: str = "all") -> None:
    """Everything a launch of `profile` on `host` needs, checked before anything starts;
    ConfigError (one line) at the first problem."""
    try:
        check_name(profile.robot, "robot")
    except ValueError as exc:
        raise ConfigError(f"robot: {exc}") from None
    check_endpoint(profile.router, "zenoh.router", must_be_free=True)
    if profile.listen:
        check_endpoint(profile.listen, "zenoh.listen")
    entries = profile.for_host(host)
    if not entries:
        raise ConfigError(f"no service of this profile runs on host {host!r}")
    for entry in entries:
        check_service(profile, entry)
