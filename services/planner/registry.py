"""Planners by name, so that a launch profile picks one with a string and a parameter block.

``make_planner(name, **params)`` builds the planner's frozen parameter dataclass
from ``params`` (unknown keys and invalid values raise) and returns the planner.
Modules are imported on first use, so asking for "astar" does not compile the
ACO kernels, and APF / BFO live in their own modules (``apf.py``, ``bfo.py``).
"""
from __future__ import annotations

import dataclasses
import importlib

from antnav.services.planner.base import Planner, PlannerError

DEFAULT_PLANNER = "improved_aco"

# name -> (module, planner class, params class)
_ENTRIES: dict[str, tuple[str, str, str]] = {
    "improved_aco": ("antnav.services.planner.aco", "ImprovedACO", "ACOParams"),
    "aco": ("antnav.services.planner.aco", "ConventionalACO", "ACOParams"),
    "astar": ("antnav.services.planner.astar", "AStar", "AStarParams"),
    "apf": ("antnav.services.planner.apf", "APF", "APFParams"),
    "bfo": ("antnav.services.planner.bfo", "BFO", "BFOParams"),
    "freespace": ("antnav.services.planner.freespace", "FreespacePlanner", "FreespaceParams"),
}

PLANNER_NAMES: tuple[str, ...] = tuple(_ENTRIES)


class UnknownPlannerError(PlannerError, KeyError):
    """No planner of that name, or a parameter the planner does not have."""

    def __str__(self) -> str:  # KeyError would print the message quoted
        return str(self.args[0]) if self.args else ""


def planner_classes(name: str) -> tuple[type, type]:
    """(planner class, params class) registered under ``name``."""
    try:
        module_name, cls_name, params_name = _ENTRIES[name]
    except KeyError:
        raise UnknownPlannerError(
            f"unknown planner {name!r}; known: {', '.join(PLANNER_NAMES)}"
        ) from None
    module = importlib.import_module(module_name)
    return getattr(module, cls_name), getattr(module, params_name)


def make_planner(name: str = DEFAULT_PLANNER, **params) -> Planner:
    """Build the planner ``name`` from keyword parameters of its params dataclass."""
    planner_cls, params_cls = planner_classes(name)
    known = {f.name for f in dataclasses.fields(params_cls)}
    unknown = sorted(set(params) - known)
    if unknown:
        raise UnknownPlannerError(
            f"planner {name!r} has no parameter(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}"
        )
    return planner_cls(params_cls(**params))
