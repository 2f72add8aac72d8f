"""Planners by name: the plug-in point of the planner stage.

A planner is any class that answers the protocol of ``antnav.services.planner.base.Planner``
(a ``name``, its frozen parameter dataclass as ``Params``, ``plan(cells, start, goal, rng)``
and optionally ``warmup()``), registered under the entry-point group ``antnav.planners``:

    [project.entry-points."antnav.planners"]
    my_planner = "my_package.module:MyPlanner"

antnav registers its own planners the same way (pyproject.toml), so a planner from another
installed package is found by ``antnav sim --planner my_planner``, the benches, the planner
service and stage replay exactly as the built-in ones are. Modules are imported on first use,
so asking for "astar" does not compile the ACO kernels.
"""
from __future__ import annotations

import dataclasses
from functools import lru_cache
from importlib.metadata import entry_points

from antnav.services.planner.base import Planner, PlannerError

ENTRY_POINT_GROUP = "antnav.planners"
DEFAULT_PLANNER = "improved_aco"


class UnknownPlannerError(PlannerError, KeyError):
    """No planner of that name, one that does not load, or a parameter the planner does not have."""

    def __str__(self) -> str:  # KeyError would print the message quoted
        return str(self.args[0]) if self.args else ""


@lru_cache(maxsize=1)
def _entry_points() -> dict:
    found: dict = {}
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        found.setdefault(ep.name, ep)  # the first installed distribution of a name wins
    return found


def planner_names() -> tuple[str, ...]:
    """Every registered planner, the default first, then by name."""
    names = sorted(_entry_points())
    if DEFAULT_PLANNER in names:
        names.remove(DEFAULT_PLANNER)
        names.insert(0, DEFAULT_PLANNER)
    return tuple(names)


def planner_class(name: str) -> type:
    """The planner class registered under ``name``, checked against the protocol."""
    ep = _entry_points().get(name)
    if ep is None:
        raise UnknownPlannerError(f"unknown planner {name!r}; known: {', '.join(planner_names())}")
    try:
        cls = ep.load()
    except Exception as exc:  # a broken plug-in must name itself, not take the service down unexplained
        raise UnknownPlannerError(f"planner {name!r} ({ep.value}) does not load: {exc!r}") from None
    params = getattr(cls, "Params", None)
    if not (dataclasses.is_dataclass(params) and callable(getattr(cls, "plan", None))):
        raise UnknownPlannerError(
            f"planner {name!r} ({ep.value}) does not answer the planner protocol: it needs a Params "
            "dataclass and a plan(cells, start, goal, rng) method")
    return cls


def make_planner(name: str = DEFAULT_PLANNER, **params) -> Planner:
    """Build the planner ``name`` from keyword parameters of its ``Params`` dataclass."""
    cls = planner_class(name)
    known = {f.name for f in dataclasses.fields(cls.Params)}
    unknown = sorted(set(params) - known)
    if unknown:
        raise UnknownPlannerError(
            f"planner {name!r} has no parameter(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}"
        )
    return cls(cls.Params(**params))
