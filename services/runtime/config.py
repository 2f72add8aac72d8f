"""Service configuration: the same flags for every service, parsed once into a frozen, validated config.

Every service accepts:
  --robot NAME          robot name, the second part of every key expression (default "antnav")
  --mode peer|client|router   Zenoh session mode (default peer)
  --connect EP          Zenoh endpoint to connect to (repeatable), e.g. tcp/127.0.0.1:7447
  --listen EP           Zenoh endpoint to listen on (repeatable)
  --config FILE         a Zenoh JSON5 configuration file (applied first; the flags above override it)
  --profile FILE        a launch profile (YAML); the service reads its parameters from
                        services.<name>.params in it
  --param KEY=VALUE     override one parameter (repeatable; VALUE parsed as YAML)
  --max-age S           refuse inputs older than S seconds (default 1.0; 0 disables)
  --clock wall|stamps   "wall": now is the wall clock; "stamps": now is the newest input stamp seen
                        (for lockstep simulation and replay, where stamps are not wall time)
  --multicast on|off    Zenoh multicast scouting (default: off when --connect or --listen is given)
  --seed N              seed of the service's random generator (default 0)
"""
from __future__ import annotations

import argparse
import os
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import yaml

from antnav.messages.keys import check_name


class ConfigError(ValueError):
    """A flag, profile or parameter that cannot be used; the message names it."""


MODES = ("peer", "client", "router")
CLOCKS = ("wall", "stamps")


@dataclass(frozen=True)
class ServiceConfig:
    service: str
    robot: str = "antnav"
    mode: str = "peer"
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    zenoh_config: str | None = None
    profile: str | None = None
    params: Mapping[str, Any] = field(default_factory=dict)
    max_age_s: float = 1.0
    clock: str = "wall"
    multicast: bool | None = None
    seed: int = 0
    log_period_s: float = 5.0

    def __post_init__(self):
        try:
            check_name(self.service, "service")
            check_name(self.robot, "robot")
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
        if self.mode not in MODES:
            raise ConfigError(f"--mode: {self.mode!r} is not one of {', '.join(MODES)}")
        if self.clock not in CLOCKS:
            raise ConfigError(f"--clock: {self.clock!r} is not one of {', '.join(CLOCKS)}")
        if not (self.max_age_s >= 0):
            raise ConfigError(f"--max-age: must be >= 0, got {self.max_age_s}")
        for ep in self.connect + self.listen:
            if "/" not in ep:
                raise ConfigError(f"endpoint {ep!r}: expected PROTO/ADDRESS, e.g. tcp/127.0.0.1:7447")
        if self.zenoh_config is not None and not os.path.isfile(self.zenoh_config):
            raise ConfigError(f"--config: no such file {self.zenoh_config!r}")
        object.__setattr__(self, "params", dict(self.params))

    @property
    def multicast_enabled(self) -> bool:
        if self.multicast is not None:
            return self.multicast
        return not (self.connect or self.listen)

    def param(self, key: str, default: Any = None) -> Any:
        return self.params.get(key, default)


def add_common_args(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The flags every service takes (STYLE.md 7)."""
    g = parser.add_argument_group("antnav service")
    g.add_argument("--robot", default=os.environ.get("ANTNAV_ROBOT", "antnav"))
    g.add_argument("--mode", default="peer", choices=MODES)
    g.add_argument("--connect", action="append", default=[], metavar="ENDPOINT")
    g.add_argument("--listen", action="append", default=[], metavar="ENDPOINT")
    g.add_argument("--config", dest="zenoh_config", default=None, metavar="ZENOH_JSON5")
    g.add_argument("--profile", default=None, metavar="PROFILE_YAML")
    g.add_argument("--param", action="append", default=[], metavar="KEY=VALUE")
    g.add_argument("--max-age", type=float, default=None, metavar="S")
    g.add_argument("--clock", default="wall", choices=CLOCKS)
    g.add_argument("--multicast", default=None, choices=("on", "off"))
    g.add_argument("--seed", type=int, default=None)
    return parser


def load_profile(path: str) -> dict:
    try:
        with open(path, "r", encoding="utf-8") as fh:
            data = yaml.safe_load(fh) or {}
    except OSError as exc:
        raise ConfigError(f"--profile: cannot read {path!r}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"--profile: {path!r} is not valid YAML: {exc}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"--profile: {path!r} must hold a mapping at the top")
    return data


def parse_param(text: str) -> tuple[str, Any]:
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise ConfigError(f"--param {text!r}: expected KEY=VALUE")
    try:
        return key.strip(), yaml.safe_load(value)
    except yaml.YAMLError:
        return key.strip(), value


def config_from_args(service: str, args: argparse.Namespace) -> ServiceConfig:
    """Build the frozen config of `service` from parsed flags and its profile."""
    params: dict[str, Any] = {}
    robot, max_age, seed = args.robot, args.max_age, args.seed
    if args.profile:
        profile = load_profile(args.profile)
        entry = (profile.get("services") or {}).get(service) or {}
        if not isinstance(entry, dict):
            raise ConfigError(f"profile services.{service}: must be a mapping")
        block = entry.get("params") or {}
        if not isinstance(block, dict):
            raise ConfigError(f"profile services.{service}.params: must be a mapping")
        params.update(block)
        if "robot" in profile and args.robot == "antnav":
            robot = str(profile["robot"])
    for text in args.param:
        key, value = parse_param(text)
        params[key] = value
    multicast = None if args.multicast is None else args.multicast == "on"
    return ServiceConfig(
        service=service,
        robot=robot,
        mode=args.mode,
        connect=tuple(args.connect),
        listen=tuple(args.listen),
        zenoh_config=args.zenoh_config,
        profile=args.profile,
        params=params,
        max_age_s=1.0 if max_age is None else max_age,
        clock=args.clock,
        multicast=multicast,
        seed=0 if seed is None else seed,
    )


def parse_service_args(service: str, argv: Sequence[str] | None, description: str = "",
                       extra=None) -> tuple[ServiceConfig, argparse.Namespace]:
    parser = argparse.ArgumentParser(prog=f"antnav-{service}", description=description)
    add_common_args(parser)
    if extra is not None:
        extra(parser)
    args = parser.parse_args(argv)
    try:
        return config_from_args(service, args), args
    except ConfigError as exc:
        parser.error(str(exc))
        raise  # unreachable: parser.error exits
