"""The typed error of the mapper modules."""
from __future__ import annotations


class MapperError(ValueError):
    """A scan, pose, observation or parameter the memory cannot use."""
