"""The typed error of the perception modules.

Every malformed input to perception (a ranges array that is not 1-D, angle arrays of the
wrong length, a non-finite pose, a bad scan or parameter value) raises ``PerceptionError``.
It subclasses ``ValueError`` so that callers that only know the standard library still
catch it; a service counts it and drops the scan instead of crashing.
"""
from __future__ import annotations

import functools

from antnav.services.common.expansion import ExpansionError
from antnav.services.common.readings import ReadingError


class PerceptionError(ValueError):
    """A scan, pose or parameter that perception cannot use."""


def raising_perception_error(fn):
    """``fn`` (a routine shared from ``services/common/``) with its typed error raised as
    ``PerceptionError``, so that a perception caller catches one error type only."""

    @functools.wraps(fn)
    def wrapped(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except (ExpansionError, ReadingError) as exc:
            raise PerceptionError(str(exc)) from None

    return wrapped


class GridTooLarge(PerceptionError):
    """The grid a scan would give is larger than ``max_grid_cells`` allows (a large explicit
    ``max_range`` with a fine resolution): the scan is refused and counted, never published."""
