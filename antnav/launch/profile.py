"""Launch profiles (deploy/*.yaml): which services, on which host, with which parameters.

```yaml
robot: demo                      # robot name: the second part of every key expression
zenoh:
  router: tcp/127.0.0.1:7447     # the launcher runs a Zenoh router here; services connect to it
  listen: tcp/127.0.0.1:0        # each service also listens (port 0 = any), so peers link directly
  multicast: false               # multicast scouting (off for loopback and tests)
  config: null                   # optional Zenoh JSON5 file given to every service
restart: {enabled: true, backoff_s: 0.5, max_backoff_s: 8.0, max_restarts: 20, stable_s: 10.0}
services:
  perception:
    host: laptop                 # robot | laptop
    params: {resolution: 0.1}    # read by the service from services.<name>.params
    args: []                     # extra command-line flags
    restart: true                # per-service override
    class: null                  # optional 'module:Class' instead of the registry entry
```
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

import yaml

from antnav.services.runtime.config import ConfigError, load_profile

HOSTS = ("robot", "laptop")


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
class Profile:
    path: str
    robot: str
    router: str
    listen: str | None
    multicast: bool
    zenoh_config: str | None
    restart: RestartPolicy
    services: tuple[ServiceEntry, ...]

    def for_host(self, host: str) -> tuple[ServiceEntry, ...]:
        if host == "all":
            return self.services
        return tuple(s for s in self.services if s.host == host)


def _get(block: dict, key: str, kind, default, where: str):
    value = block.get(key, default)
    if value is None:
        return default
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if not isinstance(value, kind) or (kind is not bool and isinstance(value, bool)):
        raise ConfigError(f"{where}.{key}: expected {kind.__name__}, got {value!r}")
    return value


def parse_profile(path: str) -> Profile:
    data = load_profile(path)
    robot = str(data.get("robot", "antnav"))
    zen = data.get("zenoh") or {}
    if not isinstance(zen, dict):
        raise ConfigError("zenoh: must be a mapping")
    router = _get(zen, "router", str, "tcp/127.0.0.1:7447", "zenoh")
    listen = _get(zen, "listen", str, "tcp/127.0.0.1:0", "zenoh")
    multicast = _get(zen, "multicast", bool, False, "zenoh")
    zconf = zen.get("config")
    if zconf is not None:
        zconf = os.path.join(os.path.dirname(os.path.abspath(path)), str(zconf))
        if not os.path.isfile(zconf):
            raise ConfigError(f"zenoh.config: no such file {zconf!r}")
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
    return Profile(path=os.path.abspath(path), robot=robot, router=router, listen=listen, multicast=multicast,
                   zenoh_config=zconf, restart=policy, services=tuple(entries))


def dump_profile(data: dict[str, Any], path: str) -> None:
    with open(path, "w", encoding="utf-8") as fh:
        yaml.safe_dump(data, fh, sort_keys=False)
