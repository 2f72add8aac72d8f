"""Turn a service's parameter mapping (from its profile block and --param flags) into frozen dataclasses.

Unknown keys are an error that names them, so a typo in a profile is caught at start-up and not
silently ignored (STYLE.md 6).
"""
from __future__ import annotations

import dataclasses
from typing import Any, Mapping

from .config import ConfigError


def build_params(cls, values: Mapping[str, Any] | None, where: str):
    """`cls(**values)` with unknown keys and the dataclass's own validation reported as ConfigError."""
    values = dict(values or {})
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - names)
    if unknown:
        raise ConfigError(f"{where}: unknown parameter(s) {', '.join(unknown)}; known: {', '.join(sorted(names))}")
    try:
        return cls(**values)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: {exc}") from None


def split_params(values: Mapping[str, Any], blocks: tuple[str, ...], where: str) -> tuple[dict, dict[str, dict]]:
    """Separate the named sub-blocks (e.g. "follower") from the service's own scalar parameters."""
    own, subs = {}, {b: {} for b in blocks}
    for key, value in dict(values or {}).items():
        if key in blocks:
            if not isinstance(value, Mapping):
                raise ConfigError(f"{where}.{key}: must be a mapping")
            subs[key] = dict(value)
        else:
            own[key] = value
    return own, subs
