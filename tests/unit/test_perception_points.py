"""Eq. 1 (scan + pose -> world points) in both angle conventions, and the reading rules."""
import math

import numpy as np
import pytest

from antnav.services.perception import PerceptionError
from antnav.services.perception.points import beam_angles, to_world
from antnav.services.perception.readings import INVALID, NO_RETURN, VALID, classify


@pytest.mark.parametrize(
    "pose, d, theta, convention, expected",
    [
        # Robot at the origin facing +x: a ccw beam at +90 deg points along +y.
        ((0.0, 0.0, 0.0), 2.0, math.pi / 2, "ccw", (0.0, 2.0)),
        # The same beam angle read clockwise (the paper's LiDAR) points along -y.
        ((0.0, 0.0, 0.0), 2.0, math.pi / 2, "cw", (0.0, -2.0)),
        # Facing +y (yaw 90 deg): the forward beam goes to +y from (1, 2).
        ((1.0, 2.0, math.pi / 2), 2.0, 0.0, "ccw", (1.0, 4.0)),
        # Facing +y, a ccw beam at +90 deg looks along -x.
        ((1.0, 2.0, math.pi / 2), 2.0, math.pi / 2, "ccw", (-1.0, 2.0)),
        # Facing +y, the paper's psi - theta with theta = 90 deg looks along +x.
        ((1.0, 2.0, math.pi / 2), 2.0, math.pi / 2, "cw", (3.0, 2.0)),
        # A 45 deg beam of length sqrt 2 ends one metre along each axis.
        ((0.0, 0.0, 0.0), math.sqrt(2.0), math.pi / 4, "ccw", (1.0, 1.0)),
        ((0.0, 0.0, 0.0), math.sqrt(2.0), math.pi / 4, "cw", (1.0, -1.0)),
        # Facing -45 deg from (-1, 0.5): a ccw beam at -45 deg points along -y.
        ((-1.0, 0.5, -math.pi / 4), 1.5, -math.pi / 4, "ccw", (-1.0, -1.0)),
        # ... and the cw reading of the same beam angle points along +x.
        ((-1.0, 0.5, -math.pi / 4), 1.5, -math.pi / 4, "cw", (0.5, 0.5)),
    ],
)
def test_eq1_hand_computed(pose, d, theta, convention, expected):
    p = to_world([d], [theta], pose, convention)
    assert p.shape == (1, 2) and p.dtype == np.float64
    assert p[0] == pytest.approx(expected, abs=1e-12)


def test_eq1_conventions_are_mirror_images():
    theta = np.linspace(-3.0, 3.0, 13)
    d = np.linspace(0.5, 2.0, 13)
    ccw = to_world(d, theta, (0.3, -0.7, 0.0), "ccw")
    cw = to_world(d, -theta, (0.3, -0.7, 0.0), "cw")
    np.testing.assert_allclose(ccw, cw, atol=1e-12)


def test_eq1_rejects_mismatched_lengths_and_bad_input():
    with pytest.raises(PerceptionError):
        to_world([1.0, 2.0], [0.0], (0.0, 0.0, 0.0))
    with pytest.raises(PerceptionError):
        to_world([1.0], [0.0], (0.0, float("nan"), 0.0))
    with pytest.raises(PerceptionError):
        to_world([1.0], [0.0], (0.0, 0.0))
    with pytest.raises(PerceptionError):
        to_world([1.0], [0.0], (0.0, 0.0, 0.0), "clockwise")


def test_beam_angles_layout():
    expected = [-math.pi, -math.pi / 2, 0.0, math.pi / 2]
    np.testing.assert_allclose(beam_angles(4, -math.pi, math.pi / 2), expected)
    with pytest.raises(PerceptionError):
        beam_angles(4, 0.0, 0.0)
    with pytest.raises(PerceptionError):
        beam_angles(4, float("inf"), 0.1)


def test_each_reading_rule():
    f32 = np.float32
    ranges = np.array(
        [np.nan, 0.0, 0.01, 0.05, 1.0, 8.0, 8.1, np.inf, -np.inf, -1.0, 1e30], dtype=f32
    )
    expected = [
        INVALID,  # NaN
        INVALID,  # zero
        INVALID,  # below range_min
        VALID,  # exactly range_min
        VALID,
        VALID,  # exactly range_max
        NO_RETURN,  # above range_max
        NO_RETURN,  # +inf
        INVALID,  # -inf
        INVALID,  # negative
        NO_RETURN,  # huge
    ]
    assert classify(ranges, 0.05, 8.0).tolist() == expected


def test_zero_is_invalid_even_with_range_min_zero():
    assert classify(np.array([0.0, 1e-6], dtype=np.float32), 0.0, 5.0).tolist() == [INVALID, VALID]


@pytest.mark.parametrize(
    "ranges, rmin, rmax",
    [
        (np.zeros((2, 3), dtype=np.float32), 0.1, 5.0),  # not 1-D
        (np.array(["1.0"]), 0.1, 5.0),  # not numeric
        (np.array([1.0 + 1j]), 0.1, 5.0),  # complex
        (np.array([1.0], dtype=np.float32), 0.1, 0.1),  # range_max not above range_min
        (np.array([1.0], dtype=np.float32), -0.1, 5.0),  # negative range_min
        (np.array([1.0], dtype=np.float32), 0.1, float("inf")),  # infinite range_max
    ],
)
def test_classify_rejects_malformed_input(ranges, rmin, rmax):
    with pytest.raises(PerceptionError):
        classify(ranges, rmin, rmax)
