"""The typed error of the perception modules.

Every malformed input to perception (a ranges array that is not 1-D, angle arrays of the
wrong length, a non-finite pose, a bad scan or parameter value) raises ``PerceptionError``.
It subclasses ``ValueError`` so that callers that only know the standard library still
catch it; a service counts it and drops the scan instead of crashing.
"""
from __future__ import annotations


class PerceptionError(ValueError):
    """A scan, pose or parameter that perception cannot use."""


class GridTooLarge(PerceptionError):
    """The grid a scan would give is larger than ``max_grid_cells`` allows (a large explicit
    ``max_range`` with a fine resolution): the scan is refused and counted, never published."""
