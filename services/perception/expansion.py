"""Obstacle expansion of the local grid (section 3.1), with perception's typed error.

The routine lives in ``antnav.services.common.expansion`` because the mapper and the grid-world
runner expand the same way; here it raises ``PerceptionError`` like every other perception
module.
"""
from __future__ import annotations

from antnav.services.common import expansion as _common
from antnav.services.perception.errors import raising_perception_error

EXPANSION_METRICS = _common.EXPANSION_METRICS

radius_cells = raising_perception_error(_common.radius_cells)
disc_offsets = raising_perception_error(_common.disc_offsets)
expand_obstacles = raising_perception_error(_common.expand_obstacles)
