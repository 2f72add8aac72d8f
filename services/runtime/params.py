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


def check_field_types(params) -> None:
    """Every field of a params dataclass holds a value of its default's kind: a number where the
    default is a number (finite; an integer where it is an integer), true/false where it is a
    bool, text where it is text. Call it first in __post_init__, so that `deadline_s=abc` is
    named as such and not met later as a failed comparison."""
    import math

    for f in dataclasses.fields(params):
        value, default = getattr(params, f.name), f.default
        if isinstance(default, bool):
            ok, kind = isinstance(value, bool), "true or false"
        elif isinstance(default, (int, float)):
            ok = (isinstance(value, (int, float)) and not isinstance(value, bool)
                  and (isinstance(default, float) or isinstance(value, int)) and math.isfinite(value))
            kind = "a finite number" if isinstance(default, float) else "an integer"
        elif isinstance(default, str):
            ok, kind = isinstance(value, str), "a string"
        else:
            continue
        if not ok:
            raise ValueError(f"{f.name} must be {kind}, got {value!r}")
