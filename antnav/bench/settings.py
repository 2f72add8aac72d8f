"""``--set STAGE.PARAM=VALUE``: one parameter override, applied the same way in every mode.

A setting names a stage and one of its parameters; the value is read as YAML (``3``, ``0.5``,
``1e-3``, ``true``, ``euclidean``, ``[1, 2]``). Where it lands:

==================  ==========================================  ================================
stage               stack and distributed modes                 gridworld mode
==================  ==========================================  ================================
``subgoal``         the subgoal service's block                 ``SubgoalParams``
``planner``         the running planner's ``planner_params``,   the planner's parameters, same
                    for every planner that has ``PARAM``        rule
``<planner name>``  that planner's ``planner_params`` only      that planner's parameters only
``perception``,     that service's block (the scenario's        (not in the grid world)
``follower``,       ``stack`` overrides)
``motor``
``robot``,          the scenario's ``robot`` / ``lidar`` fields (not in the grid world)
``lidar``
``scenario``        a top-level scenario field (``time_limit_s``) (not in the grid world)
``episode``         (not in the continuous world)               ``EpisodeParams`` (lidar_radius,
                                                                expansion_cells, max_steps, ...)
==================  ==========================================  ================================

Parameter names are not listed here: a stage's own parameter dataclass decides, so a parameter
added to a stage is reachable without a change to this module. A ``planner.PARAM`` that none of
the chosen planners has is an error.
"""
from __future__ import annotations

import copy
import dataclasses
import re
from dataclasses import dataclass
from typing import Any, Iterable, Sequence

import yaml

from antnav.services.planner import registry

SERVICE_STAGES = ("perception", "mapper", "subgoal", "follower", "motor")  # blocks of a scenario's `stack`
SCENARIO_STAGES = ("robot", "lidar")  # the scenario's own parameter mappings
TOP_STAGE = "scenario"  # a top-level scenario field
EPISODE_STAGE = "episode"  # the grid-world runner's EpisodeParams
PLANNER_STAGE = "planner"
CONTINUOUS_MODES = ("stack", "distributed")
MODES = ("gridworld",) + CONTINUOUS_MODES


class SettingsError(ValueError):
    """A ``--set`` / ``--compare`` value that cannot be parsed or does not apply."""


@dataclass(frozen=True)
class Setting:
    stage: str
    param: str
    value: Any
    text: str  # as the user wrote it (for labels and replay commands)

    @property
    def key(self) -> str:
        return f"{self.stage}.{self.param}"


@dataclass(frozen=True)
class Variant:
    """One setting of the runs: a label and the overrides it adds to the common ``--set`` ones."""

    label: str
    settings: tuple[Setting, ...] = ()

    def as_dict(self) -> dict[str, Any]:
        return {s.key: s.value for s in self.settings}


DEFAULT_VARIANT = Variant("default")


def parse_setting(text: str) -> Setting:
    key, sep, raw = text.partition("=")
    stage, dot, param = key.strip().partition(".")
    if not sep or not dot or not stage or not param or "." in param:
        raise SettingsError(f"{text!r}: expected STAGE.PARAM=VALUE (e.g. subgoal.alpha=2)")
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except yaml.YAMLError as exc:
        raise SettingsError(f"{text!r}: the value is not valid YAML ({exc.__class__.__name__})") from None
    if isinstance(value, str):
        try:  # YAML 1.1 reads 1e-3 as a string
            value = float(value)
        except ValueError:
            pass
    return Setting(stage, param, value, text.strip())


def parse_settings(text: str) -> tuple[Setting, ...]:
    """One or more settings joined by commas (commas inside [] or {} belong to the value)."""
    parts, depth, start = [], 0, 0
    for i, ch in enumerate(text):
        depth += ch in "[{"
        depth -= ch in "]}"
        if ch == "," and depth == 0:
            parts.append(text[start:i])
            start = i + 1
    parts.append(text[start:])
    return tuple(parse_setting(p) for p in parts if p.strip())


def compare_variants(a: str, b: str) -> tuple[Variant, Variant]:
    """The two sides of ``--compare A B``; ``default`` stands for no extra override."""
    out = []
    for text in (a, b):
        settings = () if text.strip() == "default" else parse_settings(text)
        out.append(Variant(text.strip(), settings))
    if out[0].as_dict() == out[1].as_dict():
        raise SettingsError(f"--compare: {a!r} and {b!r} are the same setting")
    return out[0], out[1]


def _fields(cls) -> set[str]:
    return {f.name for f in dataclasses.fields(cls)}


def planner_fields(name: str) -> set[str]:
    return _fields(registry.planner_class(name).Params)


def planner_overrides(settings: Iterable[Setting], planner: str) -> dict[str, Any]:
    """The planner parameters ``settings`` give ``planner`` (``planner.X`` where it has X, ``NAME.X``)."""
    own = planner_fields(planner)
    out = {}
    for s in settings:
        if s.stage == planner or (s.stage == PLANNER_STAGE and s.param in own):
            out[s.param] = s.value
    return out


def stages_for(mode: str) -> tuple[str, ...]:
    if mode == "gridworld":
        return (EPISODE_STAGE, "subgoal", PLANNER_STAGE)
    return SERVICE_STAGES + SCENARIO_STAGES + (TOP_STAGE, PLANNER_STAGE)


def check(settings: Sequence[Setting], modes: Iterable[str], planners: Sequence[str]) -> None:
    """Refuse a setting whose stage the mode does not have, or a planner parameter no chosen planner has.

    Parameter names of the other stages are checked by the stages themselves when the runs are
    prepared (``run.check_settings``), so that this module needs no list of them.
    """
    known = set(registry.planner_names())
    for mode in set(modes):
        allowed = stages_for(mode)
        for s in settings:
            if s.stage in known:
                if s.param not in planner_fields(s.stage):
                    raise SettingsError(f"{s.text}: planner {s.stage!r} has no parameter {s.param!r} "
                                        f"(it has: {', '.join(sorted(planner_fields(s.stage)))})")
            elif s.stage not in allowed:
                raise SettingsError(f"{s.text}: no stage {s.stage!r} in {mode} mode (stages: "
                                    f"{', '.join(allowed)}, or a planner name: {', '.join(registry.planner_names())})")
    for s in settings:
        if s.stage == PLANNER_STAGE and not any(s.param in planner_fields(p) for p in planners):
            raise SettingsError(f"{s.text}: none of the planners {', '.join(planners)} has a parameter {s.param!r}")


def apply_to_scenario(data: dict, planner: str, settings: Iterable[Setting]) -> dict:
    """A copy of the scenario mapping ``data`` with ``settings`` applied for a run of ``planner``."""
    out = copy.deepcopy(dict(data))
    settings = list(settings)
    stack = out.setdefault("stack", {}) or {}
    out["stack"] = stack
    for s in settings:
        if s.stage in SERVICE_STAGES:
            stack[s.stage] = {**(stack.get(s.stage) or {}), s.param: s.value}
        elif s.stage in SCENARIO_STAGES:
            out[s.stage] = {**(out.get(s.stage) or {}), s.param: s.value}
        elif s.stage == TOP_STAGE:
            out[s.param] = s.value
    own = planner_overrides(settings, planner)
    if own:
        planners = dict(stack.get("planners") or {})
        planners[planner] = {**(planners.get(planner) or {}), **own}
        stack["planners"] = planners
    return out


def stage_values(settings: Iterable[Setting], stage: str) -> dict[str, Any]:
    """The parameters ``settings`` give one stage (gridworld: ``subgoal`` -> SubgoalParams, ``episode``)."""
    return {s.param: s.value for s in settings if s.stage == stage}


def label_of(settings: Iterable[Setting]) -> str:
    return ", ".join(s.text for s in settings) or "default"


def slug(text: str) -> str:
    """A file-name-safe form of a label."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "x"
