"""How each LiDAR reading is interpreted, with perception's typed error.

The rules live in ``antnav.services.common.readings`` (the mapper reads scans the same way);
here they raise ``PerceptionError`` like every other perception module.
"""
from __future__ import annotations

from antnav.services.common import readings as _common
from antnav.services.perception.errors import raising_perception_error

VALID = _common.VALID
NO_RETURN = _common.NO_RETURN
INVALID = _common.INVALID

check_scan_limits = raising_perception_error(_common.check_scan_limits)
as_ranges = raising_perception_error(_common.as_ranges)
classify = raising_perception_error(_common.classify)
