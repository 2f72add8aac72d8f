"""The local grid: size, snapping, FREE / OCCUPIED / UNKNOWN per reading rule, hidden cells, gaps."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from antnav.services.common.grid import EXPANDED, FREE, OCCUPIED, UNKNOWN
from antnav.services.perception import PerceptionError, PerceptionParams, build_grid
from antnav.services.perception.local_grid import grid_frame, grid_size

# No expansion, so that the raw cell states can be checked.
RAW = PerceptionParams(resolution=1.0, robot_radius=0.0, safety_distance=0.0, gap_fill_cells=0.0)


def full_turn(n_beams):
    return -math.pi, 2.0 * math.pi / n_beams


def cell_distances(grid, x, y):
    """Nearest and farthest distance from (x, y) to each cell's square."""
    n = grid.shape[0]
    rows, cols = np.mgrid[0:n, 0:n]
    cx, cy = grid.cell_center(rows, cols)
    h = grid.resolution / 2.0
    dx = np.abs(cx - x)
    dy = np.abs(cy - y)
    near = np.hypot(np.maximum(dx - h, 0.0), np.maximum(dy - h, 0.0))
    far = np.hypot(dx + h, dy + h)
    return near, far


@pytest.mark.parametrize(
    "radius, resolution, explicit, expected",
    [
        (1.2, 0.1, None, 15),  # side 1.697 m: 16 cells fit, the largest odd is 15
        (1.25, 0.1, None, 17),  # side 1.768 m
        (6.0, 1.5, None, 5),  # the paper's simulation: a radius of four 1.5 m cells
        (0.7 / math.sqrt(2.0), 0.1, None, 7),  # exactly seven cells fit, despite rounding
        (0.1, 0.1, None, 3),  # at least 3
        (1.2, 0.1, 9, 9),  # explicit
    ],
)
def test_grid_size(radius, resolution, explicit, expected):
    assert grid_size(radius, resolution, explicit) == expected


@pytest.mark.parametrize("explicit", [8, 1, 0, -3, True, 9.0])
def test_grid_size_rejects_bad_explicit_size(explicit):
    with pytest.raises(PerceptionError):
        grid_size(1.0, 0.1, explicit)


def test_grid_is_snapped_to_the_lattice():
    origin_x, origin_y, centre = grid_frame(0.33, -0.2, 0.1, 17)
    assert centre == 8
    assert origin_x == pytest.approx((3 - 8) * 0.1)
    assert origin_y == pytest.approx((-2 - 8) * 0.1)
    a0, da = full_turn(720)
    res = build_grid(np.full(720, np.inf, np.float32), a0, da, 0.05, 1.25, (0.33, -0.2, 0.4),
                     PerceptionParams(resolution=0.1))
    g = res.grid
    assert g.shape == (17, 17) and (g.robot_row, g.robot_col) == (8, 8)
    assert (g.origin_x, g.origin_y) == pytest.approx((origin_x, origin_y))
    assert g.cell_of(0.33, -0.2) == (8, 8)


@pytest.mark.parametrize("gap_fill", [0.0, 2.0])
def test_no_return_beams_free_everything_out_to_the_radius(gap_fill):
    # 720 dense beams, all +inf: every cell wholly inside R is free, even without the gap pass.
    a0, da = full_turn(720)
    pose = (0.33, -0.2, 0.4)
    params = PerceptionParams(resolution=0.1, gap_fill_cells=gap_fill)
    res = build_grid(np.full(720, np.inf, np.float32), a0, da, 0.05, 1.25, pose, params)
    near, far = cell_distances(res.grid, pose[0], pose[1])
    cells = res.grid.cells
    assert np.all(cells[far <= 1.25] == FREE)
    assert np.all(cells[near > 1.25] == UNKNOWN)
    assert not np.any((cells == OCCUPIED) | (cells == EXPANDED))
    assert res.points.shape == (0, 2)
    assert (res.n_valid, res.n_no_return, res.n_invalid) == (0, 720, 0)


def test_readings_above_range_max_are_no_return():
    a0, da = full_turn(720)
    params = PerceptionParams(resolution=0.1)
    ref = build_grid(np.full(720, np.inf, np.float32), a0, da, 0.05, 1.25, (0.0, 0.0, 0.0), params)
    far = build_grid(np.full(720, 1.3, np.float32), a0, da, 0.05, 1.25, (0.0, 0.0, 0.0), params)
    np.testing.assert_array_equal(ref.grid.cells, far.grid.cells)
    assert far.points.shape == (0, 2) and far.n_no_return == 720


@pytest.mark.parametrize("value", [np.nan, 0.0, 0.01, -1.0, -np.inf])
def test_invalid_readings_reveal_nothing(value):
    # range_min 0.05: 0.01 is below it. Only the robot's own cell is free.
    a0, da = full_turn(720)
    res = build_grid(np.full(720, value, np.float32), a0, da, 0.05, 1.25, (0.0, 0.0, 0.0),
                     PerceptionParams(resolution=0.1))
    cells = res.grid.cells
    assert cells[8, 8] == FREE
    cells_rest = cells.copy()
    cells_rest[8, 8] = UNKNOWN
    assert np.all(cells_rest == UNKNOWN)
    assert res.points.shape == (0, 2)
    assert (res.n_valid, res.n_no_return, res.n_invalid) == (0, 0, 720)
    assert res.sectors.counts.sum() == 0


def test_empty_scan_gives_an_unknown_grid_with_a_free_robot_cell():
    res = build_grid(np.zeros(0, np.float32), -math.pi, 0.01, 0.05, 1.25, (0.0, 0.0, 0.0),
                     PerceptionParams(resolution=0.1))
    cells = res.grid.cells
    assert cells.shape == (17, 17)
    assert cells[8, 8] == FREE and np.count_nonzero(cells == UNKNOWN) == 17 * 17 - 1
    assert (res.n_valid, res.n_no_return, res.n_invalid) == (0, 0, 0)


def test_invalid_half_of_the_scan_stays_unknown():
    # Beams looking forward (|theta| < 90 deg) are NaN, the rest see nothing out to R.
    n = 720
    a0, da = full_turn(n)
    theta = a0 + np.arange(n) * da
    ranges = np.where(np.abs(theta) < math.pi / 2, np.nan, np.inf).astype(np.float32)
    res = build_grid(ranges, a0, da, 0.05, 5.0, (0.0, 0.0, 0.0), RAW)
    cells = res.grid.cells  # 7 x 7, robot at (3, 3), col grows forward
    assert cells.shape == (7, 7)
    assert np.all(cells[:, 5:] == UNKNOWN)  # well in front of the robot: nothing seen
    assert np.all(cells[1:6, :3] == FREE)  # behind the robot: free


def test_cells_behind_an_obstacle_stay_unknown():
    # A wall segment 2.3 m ahead covering +-15 deg; resolution 1 m, radius 5 m: a 7 x 7 grid.
    n = 720
    a0, da = full_turn(n)
    theta = a0 + np.arange(n) * da
    ranges = np.full(n, np.inf, np.float32)
    ranges[np.abs(theta) <= math.radians(15)] = 2.3
    for gap_fill in (0.0, 2.0):
        params = PerceptionParams(resolution=1.0, robot_radius=0.0, safety_distance=0.0,
                                  gap_fill_cells=gap_fill)
        res = build_grid(ranges, a0, da, 0.05, 5.0, (0.0, 0.0, 0.0), params)
        cells = res.grid.cells
        c = 3
        # Returns at x in [2.22, 2.3], y in [-0.6, 0.6]: three cells in column c + 2.
        assert cells[c - 1 : c + 2, c + 2].tolist() == [OCCUPIED] * 3
        assert cells[c, c + 1] == FREE  # in front of the wall
        assert cells[c, c + 3] == UNKNOWN  # in its shadow
        assert np.count_nonzero(cells == OCCUPIED) == 3


def test_robot_cell_is_free_unless_a_return_lies_in_it():
    ranges = np.full(8, np.nan, np.float32)
    a0, da = full_turn(8)
    res = build_grid(ranges, a0, da, 0.05, 5.0, (0.0, 0.0, 0.0), RAW)
    assert res.grid.cells[3, 3] == FREE
    ranges[0] = 0.2  # a return 0.2 m away lies in the robot's 1 m cell
    res = build_grid(ranges, a0, da, 0.05, 5.0, (0.0, 0.0, 0.0), RAW)
    assert res.grid.cells[3, 3] == OCCUPIED


def test_gap_pass_fills_cells_between_sparse_beams_but_not_shadows():
    # 36 beams (10 deg apart), radius 20 cells: at 10 cells the beams are 1.75 cells apart.
    n = 36
    a0, da = full_turn(n)
    ranges = np.full(n, np.inf, np.float32)
    ranges[n // 2] = 5.0  # the beam at theta = 0 hits 5 m ahead
    pose = (0.0, 0.0, 0.0)
    sparse = build_grid(ranges, a0, da, 0.05, 20.0, pose, RAW)
    filled = build_grid(ranges, a0, da, 0.05, 20.0, pose,
                        PerceptionParams(resolution=1.0, robot_radius=0.0, safety_distance=0.0))
    c = sparse.grid.shape[0] // 2
    near, far = cell_distances(sparse.grid, 0.0, 0.0)
    rows, cols = np.mgrid[0 : 2 * c + 1, 0 : 2 * c + 1]
    rho = np.hypot(rows - c, cols - c)
    # Cells off the blocked beam's wedge, whose gap between beams is at most two cells.
    wedge = (cols > c) & (np.abs(rows - c) <= (cols - c) * math.tan(math.radians(10)) + 1)
    fillable = (rho * math.radians(10) <= 2.0) & (rho + math.sqrt(0.5) <= 20.0) & ~wedge
    assert np.any(sparse.grid.cells[fillable] == UNKNOWN)  # the traversal alone leaves holes
    assert np.all(filled.grid.cells[fillable] == FREE)
    # Behind the 5 m return, on its beam, both versions keep the cells unknown.
    for res in (sparse, filled):
        assert res.grid.cells[c, c + 5] == OCCUPIED
        assert np.all(res.grid.cells[c, c + 6 : c + 12] == UNKNOWN)
    # The gap pass only ever adds FREE cells where the traversal left UNKNOWN.
    changed = sparse.grid.cells != filled.grid.cells
    assert np.all(sparse.grid.cells[changed] == UNKNOWN)
    assert np.all(filled.grid.cells[changed] == FREE)


def test_clockwise_scan_of_the_same_world_gives_the_same_grid():
    n = 720
    a0, da = full_turn(n)
    theta = a0 + np.arange(n) * da
    ranges = np.full(n, np.inf, np.float32)
    ranges[(theta > 0.3) & (theta < 0.9)] = 0.83
    ranges[(theta > -2.0) & (theta < -1.6)] = np.nan
    pose = (1.234, -0.567, 0.3)
    ccw = build_grid(ranges, a0, da, 0.05, 1.25, pose, PerceptionParams(resolution=0.1))
    # The same beams listed clockwise: reversed order, angle_min' = -(last ccw angle).
    cw_min = -(a0 + (n - 1) * da)
    cw = build_grid(ranges[::-1].copy(), cw_min, da, 0.05, 1.25, pose,
                    PerceptionParams(resolution=0.1, angle_convention="cw"))
    np.testing.assert_array_equal(ccw.grid.cells, cw.grid.cells)
    np.testing.assert_allclose(ccw.points, cw.points[::-1], atol=1e-9)


def test_max_range_override_shrinks_the_scan_circle():
    n = 720
    a0, da = full_turn(n)
    ranges = np.full(n, 3.0, np.float32)
    ranges[0] = 1.0
    res = build_grid(ranges, a0, da, 0.05, 8.0, (0.0, 0.0, 0.0),
                     PerceptionParams(resolution=0.1, max_range=1.2))
    assert res.radius == pytest.approx(1.2)
    assert res.grid.shape == (15, 15)
    # Returns beyond the radius are outside the scanned area: no return, no point.
    assert (res.n_valid, res.n_no_return) == (1, n - 1)
    assert res.points.shape == (1, 2)


def test_same_input_same_grid():
    rng = np.random.default_rng(3)
    ranges = rng.uniform(0.0, 2.0, 720).astype(np.float32)
    a0, da = full_turn(720)
    a = build_grid(ranges, a0, da, 0.05, 1.25, (0.1, 0.2, 0.3), PerceptionParams())
    b = build_grid(ranges, a0, da, 0.05, 1.25, (0.1, 0.2, 0.3), PerceptionParams())
    np.testing.assert_array_equal(a.grid.cells, b.grid.cells)
    np.testing.assert_array_equal(a.points, b.points)


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(ranges=np.zeros((2, 2), np.float32)),
        dict(ranges=np.array(["a"])),
        dict(angle_increment=0.0),
        dict(angle_min=float("nan")),
        dict(range_min=2.0, range_max=1.0),
        dict(range_min=float("nan")),
        dict(pose=(0.0, float("inf"), 0.0)),
        dict(pose=(0.0, 0.0)),
        dict(params="default"),
        dict(params=PerceptionParams(max_range=0.01)),  # radius not above range_min
        dict(angle_increment=1e308),  # the last beam angle overflows
        dict(pose=(1e300, 0.0, 0.0)),  # beyond any lattice index
    ],
)
def test_build_grid_rejects_malformed_input(kwargs):
    call = dict(ranges=np.ones(8, np.float32), angle_min=-math.pi, angle_increment=math.pi / 4,
                range_min=0.05, range_max=2.0, pose=(0.0, 0.0, 0.0), params=PerceptionParams())
    call.update(kwargs)
    with pytest.raises(PerceptionError):
        build_grid(**call)


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(resolution=0.0),
        dict(resolution=float("nan")),
        dict(n_sectors=0),
        dict(n_sectors=2.5),
        dict(robot_radius=-0.1),
        dict(safety_distance=float("inf")),
        dict(angle_convention="left"),
        dict(grid_cells=10),
        dict(grid_cells=1),
        dict(expansion_metric="manhattan"),
        dict(max_range=-1.0),
        dict(gap_fill_cells=-1.0),
    ],
)
def test_params_are_validated(kwargs):
    with pytest.raises(PerceptionError):
        PerceptionParams(**kwargs)


float32_readings = st.one_of(
    st.floats(width=32),  # anything, NaN and infinities included
    st.floats(min_value=0.0, max_value=3.0, width=32),  # mostly real returns
)


@settings(max_examples=150, deadline=None)
@given(
    ranges=arrays(np.float32, st.integers(0, 400), elements=float32_readings),
    x=st.floats(-50.0, 50.0),
    y=st.floats(-50.0, 50.0),
    yaw=st.floats(-10.0, 10.0),
    resolution=st.sampled_from([0.05, 0.1, 0.25]),
    range_max=st.floats(0.5, 2.5),
    convention=st.sampled_from(["ccw", "cw"]),
    angle_min=st.floats(-4.0, 4.0),
    field_of_view=st.floats(-7.0, 7.0).filter(lambda v: abs(v) > 1e-3),  # partial, full, reversed
)
def test_any_float32_scan_is_safe(ranges, x, y, yaw, resolution, range_max, convention, angle_min,
                                  field_of_view):
    n = max(len(ranges), 1)
    params = PerceptionParams(resolution=resolution, angle_convention=convention)
    res = build_grid(ranges, angle_min, field_of_view / n, 0.05, range_max, (x, y, yaw), params)
    cells = res.grid.cells
    assert cells.dtype == np.int8 and set(np.unique(cells).tolist()) <= {FREE, OCCUPIED, EXPANDED, UNKNOWN}
    assert cells[res.grid.robot_row, res.grid.robot_col] != UNKNOWN
    # Only real returns become points, all within [range_min, R] of the robot.
    d = ranges.astype(np.float64)
    assert res.points.shape == (int(np.count_nonzero((d >= 0.05) & (d <= range_max))), 2)
    dist = np.hypot(res.points[:, 0] - x, res.points[:, 1] - y)
    assert np.all((dist >= 0.05 - 1e-9) & (dist <= range_max + 1e-9))
    # No phantom obstacle: every OCCUPIED cell contains one of those returns (each return may be
    # nudged by return_nudge_cells along its beam, so allow that much slack).
    occ_r, occ_c = np.nonzero(cells == OCCUPIED)
    cx, cy = res.grid.cell_center(occ_r, occ_c)
    half = resolution / 2 + params.return_nudge_cells * resolution + 1e-9
    for px, py in zip(cx, cy):
        assert np.any((np.abs(res.points[:, 0] - px) <= half) & (np.abs(res.points[:, 1] - py) <= half))


def test_a_long_range_sensor_gets_a_grid_of_bounded_size():
    # a 50 m laser (CARMEN logs): the range follows the grid size, not the device's maximum
    angle_min, inc = full_turn(360)
    ranges = np.full(360, 30.0, np.float32)
    params = PerceptionParams(resolution=0.1)
    res = build_grid(ranges, angle_min, inc, 0.0, 50.0, (0.0, 0.0, 0.0), params)
    assert res.grid.shape == (params.max_grid_cells, params.max_grid_cells) == (101, 101)
    # a short-range sensor keeps its own radius (the grid is smaller than the limit)
    short = build_grid(ranges, angle_min, inc, 0.0, 1.2, (0.0, 0.0, 0.0), params)
    assert short.grid.shape == (15, 15)


def test_a_grid_over_the_stated_size_is_refused_and_counted():
    from antnav.services.perception.errors import GridTooLarge
    from antnav.services.perception.service import stage_from_params
    from antnav.messages import Odometry, Scan

    angle_min, inc = full_turn(360)
    ranges = np.full(360, 30.0, np.float32)
    with pytest.raises(GridTooLarge, match="exceeds max_grid_cells 101"):
        build_grid(ranges, angle_min, inc, 0.0, 50.0, (0.0, 0.0, 0.0), PerceptionParams(max_range=50.0))
    stage = stage_from_params({"max_range": 50.0, "pairing": "wait"})
    stage.on_odom(Odometry(stamp=10, source_stamp=10, x=0.0, y=0.0, yaw=0.0), 10)
    scan = Scan(stamp=5, seq=0, angle_min=angle_min, angle_increment=inc, range_min=0.0, range_max=50.0, ranges=ranges)
    assert stage.on_scan(scan, 10) == []
    assert stage.health()["refused_grid_too_large"] == 1 and stage.health()["bad_scans"] == 1
