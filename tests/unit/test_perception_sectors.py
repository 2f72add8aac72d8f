"""The paper's sector clustering: ids 1..N_m counter-clockwise from the heading, half-open."""
import math

import numpy as np
import pytest

from antnav.services.perception import PerceptionError, PerceptionParams, build_grid
from antnav.services.perception.sectors import sector_ids, sector_stats

PI = math.pi


@pytest.mark.parametrize(
    "theta, expected",
    [
        (0.0, 1),  # the heading opens sector 1
        (PI / 4, 1),
        (PI / 2, 2),  # a boundary belongs to the sector that starts there
        (PI / 2 - 1e-6, 1),
        (PI, 3),
        (-PI, 3),  # the same direction as +pi
        (-PI / 2, 4),  # 3 pi / 2 up to rounding, snapped onto the boundary
        (3 * PI / 2, 4),
        (-1e-6, 4),  # just clockwise of the heading: the last sector
        (2 * PI, 1),
        (-2 * PI, 1),
        (7 * PI / 4, 4),
    ],
)
def test_sector_ids_four_sectors(theta, expected):
    assert sector_ids([theta], 4).tolist() == [expected]


def test_sector_boundaries_eight_sectors():
    thetas = [k * PI / 4 for k in range(8)]
    assert sector_ids(thetas, 8).tolist() == [1, 2, 3, 4, 5, 6, 7, 8]
    # Half a sector inside each one.
    assert sector_ids([t + PI / 8 for t in thetas], 8).tolist() == [1, 2, 3, 4, 5, 6, 7, 8]


def test_clockwise_angles_map_to_the_same_physical_sectors():
    # A clockwise +90 deg beam points to the robot's right, i.e. ccw bearing -90 deg: sector 4 of 4.
    assert sector_ids([PI / 2], 4, "cw").tolist() == [4]
    assert sector_ids([-PI / 4], 4, "cw").tolist() == [1]


def test_sector_stats_hand_computed():
    stats = sector_stats([1.0, 0.5, 3.0, 2.0], [0.1, 0.2, 2.0, -0.5], 4)
    assert stats.counts.tolist() == [2, 1, 0, 1]
    assert stats.nearest[0] == 0.5
    assert stats.nearest[1] == 3.0
    assert math.isinf(stats.nearest[2])
    assert stats.nearest[3] == 2.0
    assert stats.collision_free.tolist() == [False, False, True, False]
    assert stats.ids().tolist() == [1, 2, 3, 4]
    assert stats.width == pytest.approx(PI / 2)


def test_sector_stats_of_nothing_is_all_collision_free():
    stats = sector_stats([], [], 6)
    assert stats.counts.tolist() == [0] * 6
    assert np.all(np.isinf(stats.nearest))
    assert stats.collision_free.all()


def test_sector_input_errors():
    with pytest.raises(PerceptionError):
        sector_stats([1.0], [0.0, 1.0], 4)
    with pytest.raises(PerceptionError):
        sector_ids([0.0], 0)
    with pytest.raises(PerceptionError):
        sector_ids([float("nan")], 4)


def test_build_grid_counts_only_valid_returns_per_sector():
    # Four beams at 0, 90, 180, 270 deg: a return, a NaN, a no-return and a return.
    ranges = np.array([1.0, np.nan, np.inf, 0.7], dtype=np.float32)
    res = build_grid(ranges, 0.0, PI / 2, 0.05, 2.0, (5.0, 5.0, 1.0), PerceptionParams(n_sectors=4))
    # Sectors are robot-frame, so the yaw of 1 rad does not move them.
    assert res.sectors.counts.tolist() == [1, 0, 0, 1]
    assert res.sectors.nearest[0] == pytest.approx(1.0)
    assert res.sectors.nearest[3] == pytest.approx(0.7)
    assert (res.n_valid, res.n_no_return, res.n_invalid) == (2, 1, 1)
