"""Perception: a LiDAR scan and the robot pose to the paper's local grid (section 3.1).

The algorithm modules are pure (numpy and numba, no transport); ``service.py`` wires them to
Zenoh. Entry point: ``build_grid``; see docs/perception_and_subgoal.md for every rule.
"""
from antnav.services.perception.errors import PerceptionError
from antnav.services.perception.params import PerceptionParams
from antnav.services.perception.pipeline import PerceptionResult, build_grid, warmup
from antnav.services.perception.sectors import SectorStats

__all__ = [
    "PerceptionError",
    "PerceptionParams",
    "PerceptionResult",
    "SectorStats",
    "build_grid",
    "warmup",
]
