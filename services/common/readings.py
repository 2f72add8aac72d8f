"""How each LiDAR reading is interpreted (docs/conventions.md, "Ranges").

Shared by perception (the local grid) and the mapper (the memory), so that both read a scan the
same way.

Every beam falls in exactly one class:

* ``VALID``: a return at ``range_min <= d <= radius`` (``radius`` is the scan radius R of
  the paper, i.e. ``range_max`` unless a smaller override is configured). The beam is free
  up to ``d`` and there is an obstacle at ``d``.
* ``NO_RETURN``: ``+inf`` or ``d > radius``. Nothing was hit inside the scan circle: the beam
  is free out to ``radius`` and there is no obstacle. (With a radius override smaller than the
  sensor's ``range_max``, a return beyond the radius is outside the scanned area and counts
  here.)
* ``INVALID``: ``NaN``, ``-inf``, negative, zero, or ``0 < d < range_min``. The beam carries no
  information: it adds no obstacle and reveals no free cell.

This split is why neither perception nor the mapper can ever produce a phantom obstacle: only ``VALID`` beams
make obstacle points, and no float32 value (NaN, infinities, denormals, huge values) can
turn into one without lying in ``[range_min, radius]``.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


class ReadingError(ValueError):
    """Scan limits or a ranges array that cannot be read."""


VALID = 0
NO_RETURN = 1
INVALID = 2


def check_scan_limits(range_min: float, range_max: float) -> tuple[float, float]:
    """Validate the sensor limits of a scan; return them as floats.

    ``range_min`` may be 0 (a zero reading is still invalid: drivers report 0 for "no
    measurement"); ``range_max`` must be finite and larger than ``range_min``.
    """
    try:
        rmin, rmax = float(range_min), float(range_max)
    except (TypeError, ValueError):
        raise ReadingError(
            f"range_min and range_max must be numbers, got {range_min!r}, {range_max!r}"
        ) from None
    if not (math.isfinite(rmin) and math.isfinite(rmax)):
        raise ReadingError(f"range_min and range_max must be finite, got {rmin}, {rmax}")
    if rmin < 0.0:
        raise ReadingError(f"range_min must be >= 0, got {rmin}")
    if rmax <= rmin:
        raise ReadingError(f"range_max ({rmax}) must be larger than range_min ({rmin})")
    return rmin, rmax


def as_ranges(ranges) -> np.ndarray:
    """The ranges as a contiguous 1-D float64 array, or ``ReadingError``.

    float32 (the wire type) converts exactly; integer arrays are accepted as metres. Anything
    that is not a 1-D real array (strings, objects, complex, 2-D) is refused.
    """
    arr = np.asarray(ranges)
    if arr.ndim != 1:
        raise ReadingError(f"ranges must be a 1-D array, got shape {arr.shape}")
    if arr.dtype == np.bool_ or not (
        np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)
    ):
        raise ReadingError(f"ranges must be a real-valued array, got dtype {arr.dtype}")
    return np.ascontiguousarray(arr, dtype=np.float64)


def classify(ranges, range_min: float, radius: float) -> np.ndarray:
    """Per-beam class (``VALID``, ``NO_RETURN`` or ``INVALID``) as an int8 array.

    ``radius`` is the distance out to which the scan is used (``range_max`` or the configured
    override, whichever is smaller). The comparisons are written so that NaN fails every
    test and lands in ``INVALID``.
    """
    d = as_ranges(ranges)
    rmin, rad = check_scan_limits(range_min, radius)
    return _classify(d, rmin, rad, np.empty(d.shape, dtype=np.int8))


@njit(cache=True)
def _classify(d, rmin, rad, codes):
    for i in range(d.shape[0]):
        v = d[i]
        if v > 0.0 and v > rad:  # NaN, -inf, negatives and zero fail ``v > 0``; +inf is here
            codes[i] = NO_RETURN
        elif v > 0.0 and v >= rmin and v <= rad:
            codes[i] = VALID
        else:
            codes[i] = INVALID
    return codes
