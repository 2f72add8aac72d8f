"""Launch profiles (deploy/*.yaml): which services, on which host, with which parameters, over which network.

```yaml
robot: bot1                      # robot name: the second part of every key expression
zenoh:
  router: tcp/127.0.0.1:7447     # the launcher's router, on loopback: this host's services and tools connect here
  network: tls/0.0.0.0:7448      # robot host: the router's one endpoint facing the network (TLS, mutual
                                 #   authentication, access control); absent: the robot is reached on loopback only
  robot_endpoint: tls/bot1.local:7448   # laptop host: where the laptop's router reaches the robot's `network`
  connect: []                    # robot host: other robots' routers to link to (a fleet)
  tls:                           # certificates (antnav certs init DIR --robot bot1 --laptop laptop)
    dir: /etc/antnav/tls         #   DIR/ca.pem, DIR/<name>.pem, DIR/<name>-key.pem
    robot: bot1                  #   the robot's certificate name (default: the robot name)
    laptop: laptop               #   the certificate name the laptop uses (default: laptop)
  multicast: false               # multicast scouting (only with --insecure)
  config: null                   # optional Zenoh JSON5 file, the base of the launcher's router configuration
access:                          # enforced at the robot's router (certificate names)
  operators: [laptop]            #   may send goal and cmd_vel (default: tls.laptop)
  planners: [laptop]             #   may send cmd_vel (default: tls.laptop when a planning stage runs on the laptop)
  viewers: []                    #   may watch everything of this robot, send nothing
restart: {enabled: true, backoff_s: 0.5, max_backoff_s: 8.0, max_restarts: 20, stable_s: 10.0}
services:
  perception:
    host: laptop                 # robot | laptop
    params: {resolution: 0.1}    # read by the service from services.<name>.params
    args: []                     # extra command-line flags
    restart: true                # per-service override
    class: null                  # optional 'module:Class' instead of the registry entry
```

A profile is a file, or the name of one shipped with antnav (`antnav launch robot` reads the
installed `deploy/robot.yaml`). `--set KEY=VALUE` overrides any value before it is read, by its
dotted path (`--set services.lidar.params.port=/dev/ttyUSB1`, `--set robot=bot2`); VALUE is YAML.
"""
from __future__ import annotations

import copy
import os
from dataclasses import dataclass, field
from typing import Any, Sequence

import yaml

from antnav.services.runtime.config import ConfigError, load_profile, parse_param

HOSTS = ("robot", "laptop")
PLANNING = ("perception", "subgoal", "planner")  # the stages whose host sends cmd_vel to the motor
DEFAULT_TLS_DIR = "/etc/antnav/tls"
DEFAULT_LAPTOP = "laptop"
LOOPBACK = ("127.0.0.1", "localhost", "::1", "[::1]")
# Paths a profile holds: relative to the profile's folder in the file, to the current folder in --set.
PATH_KEYS = ("zenoh.tls.dir", "zenoh.config")


@dataclass(frozen=True)
class RestartPolicy:
    enabled: bool = True
    backoff_s: float = 0.5
    max_backoff_s: float = 8.0
    max_restarts: int = 20
    stable_s: float = 10.0

    def __post_init__(self):
        if self.backoff_s <= 0 or self.max_backoff_s < self.backoff_s:
            raise ConfigError("restart: need 0 < backoff_s <= max_backoff_s")
        if self.max_restarts < 0:
            raise ConfigError("restart.max_restarts: must be >= 0")


@dataclass(frozen=True)
class ServiceEntry:
    name: str
    host: str = "laptop"
    params: dict = field(default_factory=dict)
    args: tuple[str, ...] = ()
    restart: bool = True
    cls: str | None = None


@dataclass(frozen=True)
class TlsNames:
    """Where the certificates are and which names the hosts use (the files of `antnav certs init`)."""

    dir: str
    robot: str
    laptop: str

    def name(self, host: str) -> str:
        return self.robot if host == "robot" else self.laptop

    @property
    def ca(self) -> str:
        return os.path.join(self.dir, "ca.pem")

    def cert(self, name: str) -> str:
        return os.path.join(self.dir, f"{name}.pem")

    def key(self, name: str) -> str:
        return os.path.join(self.dir, f"{name}-key.pem")


@dataclass(frozen=True)
class Access:
    """Who may do what at the robot's router, by certificate name."""

    operators: tuple[str, ...] = ()
    planners: tuple[str, ...] = ()
    viewers: tuple[str, ...] = ()

    @property
    def commanders(self) -> tuple[str, ...]:
        """The hosts allowed to send goal and cmd_vel (operators and planners)."""
        return tuple(dict.fromkeys(self.operators + self.planners))


@dataclass(frozen=True)
class Profile:
    path: str  # the profile as given (a file); the launcher hands the services the effective copy
    robot: str
    router: str
    listen: str
    multicast: bool
    zenoh_config: str | None
    restart: RestartPolicy
    services: tuple[ServiceEntry, ...]
    network: str | None = None
    robot_endpoint: str | None = None
    connect: tuple[str, ...] = ()
    tls: TlsNames | None = None
    access: Access = Access()
    data: dict = field(default_factory=dict, compare=False, repr=False)  # the content after --set

    def for_host(self, host: str) -> tuple[ServiceEntry, ...]:
        if host == "all":
            return self.services
        return tuple(s for s in self.services if s.host == host)

    def entry(self, name: str) -> ServiceEntry | None:
        return next((s for s in self.services if s.name == name), None)


# --------------------------------------------------------------------------- finding a profile
def shipped_dir() -> str:
    """The folder of the profiles installed with antnav (the repository's deploy/)."""
    import antnav.deploy

    return os.path.dirname(os.path.abspath(antnav.deploy.__file__))


def shipped_profiles() -> list[str]:
    return sorted(f[:-5] for f in os.listdir(shipped_dir()) if f.endswith(".yaml"))


def resolve_profile(ref: str) -> str:
    """A profile file: `ref` itself when it is a file, else the shipped profile of that name."""
    if os.path.isfile(ref):
        return ref
    name = ref[:-5] if ref.endswith(".yaml") else ref
    if os.sep not in name and "/" not in name:
        candidate = os.path.join(shipped_dir(), f"{name}.yaml")
        if os.path.isfile(candidate):
            return candidate
    raise ConfigError(f"no profile {ref!r}: give a YAML file, or the name of a shipped one "
                      f"({', '.join(shipped_profiles())})")


# --------------------------------------------------------------------------- overrides
def apply_overrides(data: dict, sets: Sequence[str]) -> dict:
    """A copy of `data` with each `KEY.PATH=VALUE` of `sets` applied (VALUE parsed as YAML)."""
    out = copy.deepcopy(data)
    for text in sets:
        path, value = parse_param(text)
        parts = path.split(".")
        if any(not p for p in parts):
            raise ConfigError(f"--set {text!r}: expected a dotted path such as services.lidar.params.port")
        node = out
        for i, part in enumerate(parts[:-1]):
            child = node.get(part)
            if child is None:
                child = node[part] = {}
            if not isinstance(child, dict):
                raise ConfigError(f"--set {text!r}: {'.'.join(parts[:i + 1])} is not a mapping")
            node = child
        if path in PATH_KEYS and isinstance(value, str):
            value = os.path.abspath(os.path.expanduser(value))
        node[parts[-1]] = value
    return out


# --------------------------------------------------------------------------- parsing
def _get(block: dict, key: str, kind, default, where: str):
    value = block.get(key, default)
    if value is None:
        return default
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if not isinstance(value, kind) or (kind is not bool and isinstance(value, bool)):
        raise ConfigError(f"{where}.{key}: expected {kind.__name__}, got {value!r}")
    return value


def _names(block: dict, key: str, where: str) -> tuple[str, ...] | None:
    value = block.get(key)
    if value is None:
        return None
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
        raise ConfigError(f"{where}.{key}: expected a list of certificate names, got {value!r}")
    return tuple(value)


def endpoint_parts(ep: str, where: str) -> tuple[str, str, int]:
    """(protocol, host, port) of a Zenoh endpoint such as tls/192.168.1.20:7448."""
    proto, sep, rest = ep.partition("/")
    host, colon, port = rest.rpartition(":")
    if not sep or not colon or not host or not port.isdigit() or proto not in ("tcp", "tls"):
        raise ConfigError(f"{where}: {ep!r} is not an endpoint like tcp/127.0.0.1:7447 or tls/HOST:7448")
    return proto, host, int(port)


def is_loopback(ep: str, where: str = "endpoint") -> bool:
    return endpoint_parts(ep, where)[1] in LOOPBACK


def _loopback(zen: dict, key: str, default: str) -> str:
    ep = _get(zen, key, str, default, "zenoh")
    if not is_loopback(ep, f"zenoh.{key}"):
        raise ConfigError(f"zenoh.{key}: {ep!r} faces the network; this host's router and services stay on "
                          "loopback (e.g. tcp/127.0.0.1:7447), and zenoh.network names the robot's one "
                          "network-facing endpoint")
    return ep


def profile_from_data(data: dict, path: str) -> Profile:
    robot = str(data.get("robot", "antnav"))
    zen = data.get("zenoh") or {}
    if not isinstance(zen, dict):
        raise ConfigError("zenoh: must be a mapping")
    router = _loopback(zen, "router", "tcp/127.0.0.1:7447")
    listen = _loopback(zen, "listen", "tcp/127.0.0.1:0")
    multicast = _get(zen, "multicast", bool, False, "zenoh")
    network = _get(zen, "network", str, None, "zenoh")
    robot_endpoint = _get(zen, "robot_endpoint", str, None, "zenoh")
    connect = _names(zen, "connect", "zenoh") or ()
    for key, ep in [("network", network), ("robot_endpoint", robot_endpoint)] + [("connect", c) for c in connect]:
        if ep is not None:
            endpoint_parts(ep, f"zenoh.{key}")
    base = os.path.dirname(os.path.abspath(path))
    zconf = zen.get("config")
    if zconf is not None:
        zconf = os.path.join(base, str(zconf))
        if not os.path.isfile(zconf):
            raise ConfigError(f"zenoh.config: no such file {zconf!r}")
    t = zen.get("tls") or {}
    if not isinstance(t, dict):
        raise ConfigError("zenoh.tls: must be a mapping (dir, robot, laptop)")
    tls = TlsNames(dir=os.path.join(base, os.path.expanduser(_get(t, "dir", str, DEFAULT_TLS_DIR, "zenoh.tls"))),
                   robot=_get(t, "robot", str, robot, "zenoh.tls"),
                   laptop=_get(t, "laptop", str, DEFAULT_LAPTOP, "zenoh.tls"))
    r = data.get("restart") or {}
    if not isinstance(r, dict):
        raise ConfigError("restart: must be a mapping")
    policy = RestartPolicy(
        enabled=_get(r, "enabled", bool, True, "restart"),
        backoff_s=_get(r, "backoff_s", float, 0.5, "restart"),
        max_backoff_s=_get(r, "max_backoff_s", float, 8.0, "restart"),
        max_restarts=_get(r, "max_restarts", int, 20, "restart"),
        stable_s=_get(r, "stable_s", float, 10.0, "restart"),
    )
    raw = data.get("services")
    if not isinstance(raw, dict) or not raw:
        raise ConfigError("services: a profile needs a non-empty mapping of services")
    entries = []
    for name, block in raw.items():
        block = block or {}
        where = f"services.{name}"
        if not isinstance(block, dict):
            raise ConfigError(f"{where}: must be a mapping")
        host = _get(block, "host", str, "laptop", where)
        if host not in HOSTS:
            raise ConfigError(f"{where}.host: {host!r} is not one of {', '.join(HOSTS)}")
        args = block.get("args") or []
        if not isinstance(args, list):
            raise ConfigError(f"{where}.args: must be a list")
        entries.append(ServiceEntry(
            name=str(name), host=host, params=dict(_get(block, "params", dict, {}, where)),
            args=tuple(str(a) for a in args), restart=_get(block, "restart", bool, True, where),
            cls=block.get("class"),
        ))
    a = data.get("access") or {}
    if not isinstance(a, dict):
        raise ConfigError("access: must be a mapping (operators, planners, viewers)")
    unknown = set(a) - {"operators", "planners", "viewers"}
    if unknown:
        raise ConfigError(f"access: unknown key(s) {', '.join(sorted(unknown))}; known: operators, planners, viewers")
    plans_on_laptop = any(e.host == "laptop" and e.name in PLANNING for e in entries)
    operators = _names(a, "operators", "access")
    planners = _names(a, "planners", "access")
    access = Access(operators=(tls.laptop,) if operators is None else operators,
                    planners=((tls.laptop,) if plans_on_laptop else ()) if planners is None else planners,
                    viewers=_names(a, "viewers", "access") or ())
    return Profile(path=os.path.abspath(path), robot=robot, router=router, listen=listen, multicast=multicast,
                   zenoh_config=zconf, restart=policy, services=tuple(entries), network=network,
                   robot_endpoint=robot_endpoint, connect=tuple(connect), tls=tls, access=access, data=data)


def parse_profile(ref: str, overrides: Sequence[str] = ()) -> Profile:
    """The profile `ref` (a file or a shipped name) with the `--set` overrides applied, validated."""
    path = resolve_profile(ref)
    return profile_from_data(apply_overrides(load_profile(path), overrides), path)


def dump_profile(data: dict[str, Any], path: str) -> None:
    with open(path, "w", encoding="utf-8") as fh:
        yaml.safe_dump(data, fh, sort_keys=False)
