"""The mapper's memory: cells along beams free, returns occupied, counted evidence that clears,
the rolling window, the map with its margin, the grid-world observations, bad input."""
from __future__ import annotations

import math

import numpy as np
import pytest

from antnav.services.common.grid import EXPANDED, FREE, OCCUPIED, UNKNOWN
from antnav.services.common.raytrace import nudge_returns, trace_beams
from antnav.services.common.readings import INVALID, VALID, classify
from antnav.services.mapper import MapperError, MapperParams, OccupancyMemory
from antnav.services.sim.raycast import cast_rays

BEAMS = 720
INC = 2 * math.pi / BEAMS
ANGLES = -math.pi + np.arange(BEAMS) * INC
ROOM = np.array([[-3, -3, 3, -3], [3, -3, 3, 3], [3, 3, -3, 3], [-3, 3, -3, -3]], dtype=float)
BOX = np.array([[1, -0.5, 1.5, -0.5], [1.5, -0.5, 1.5, 0.5], [1.5, 0.5, 1, 0.5], [1, 0.5, 1, -0.5]], dtype=float)


def scan_of(segments, x=0.0, y=0.0, yaw=0.0, range_max=8.0):
    r = cast_rays(x, y, ANGLES + yaw, segments, np.zeros((0, 3)), range_max).astype(np.float32)
    r[r >= range_max] = np.inf
    return r


def integrate(memory, ranges, pose=(0.0, 0.0, 0.0), range_max=8.0):
    return memory.integrate_scan(ranges, -math.pi, INC, 0.05, range_max, pose)


def state_at(memory, x, y):
    r, c = memory.cell_of(x, y)
    assert 0 <= r < memory.size and 0 <= c < memory.size, "outside the window"
    return int(memory.states()[r, c])


def test_one_scan_of_a_room_with_a_box():
    m = OccupancyMemory(MapperParams(size_cells=200))
    update = integrate(m, scan_of(np.vstack([ROOM, BOX])))
    assert update.hits > 100 and update.misses > 1000
    assert state_at(m, 0.0, 3.0) == OCCUPIED and state_at(m, -3.0, 1.0) == OCCUPIED  # walls
    assert state_at(m, 1.0, 0.2) == OCCUPIED  # the box's near face
    assert state_at(m, -2.0, -2.0) == FREE and state_at(m, 0.5, 0.0) == FREE and state_at(m, 0.0, 0.0) == FREE
    assert state_at(m, 1.25, 0.0) == UNKNOWN  # inside the box
    assert state_at(m, 2.5, 0.0) == UNKNOWN  # in its shadow
    assert state_at(m, 4.0, 0.0) == UNKNOWN  # beyond the wall
    r0, r1, c0, c1 = m.known_box()
    assert (r1 - r0, c1 - c0) == (61, 61)  # the walls at +-3 m, cells of 0.1 m


def test_no_return_beams_free_out_to_the_radius_and_invalid_beams_carry_nothing():
    m = OccupancyMemory(MapperParams(size_cells=200, max_range=2.0))
    ranges = np.full(BEAMS, np.inf, dtype=np.float32)
    ranges[BEAMS // 2:] = np.nan  # the half-turn facing +y says nothing
    integrate(m, ranges)
    assert state_at(m, 0.0, -1.9) == FREE and state_at(m, 0.0, -2.3) == UNKNOWN
    assert state_at(m, 0.0, 1.0) == UNKNOWN
    assert not (m.states() == OCCUPIED).any()


def test_evidence_is_counted_so_a_cell_seen_free_again_becomes_free():
    p = MapperParams(size_cells=100, hit=2, miss=1, evidence_limit=6)
    m = OccupancyMemory(p)
    wall = scan_of(np.array([[1.0, -2.0, 1.0, 2.0]]))
    empty = np.full(BEAMS, np.inf, dtype=np.float32)
    for _ in range(5):  # the obstacle stands there for a while: evidence clamps at +6
        integrate(m, wall)
    r, c = m.cell_of(1.0, 0.0)
    assert m.evidence[r, c] == 6 and state_at(m, 1.0, 0.0) == OCCUPIED
    for k in range(6):  # then it is gone: every scan sees through the cell
        integrate(m, empty)
        assert m.evidence[r, c] == 5 - k
    assert state_at(m, 1.0, 0.0) == UNKNOWN  # as often seen free as occupied, by weight
    integrate(m, empty)
    assert state_at(m, 1.0, 0.0) == FREE


def test_a_cell_passed_and_hit_in_one_scan_counts_as_hit():
    m = OccupancyMemory(MapperParams(size_cells=100))
    ranges = np.full(BEAMS, np.inf, dtype=np.float32)
    i = BEAMS // 2  # the beam along +x
    ranges[i] = 1.0  # hits (1.0, 0): its cell is occupied ...
    ranges[i + 1] = 2.0  # ... although the next beam passes through that cell on its way to 2 m
    integrate(m, ranges)
    assert state_at(m, 1.0, 0.0) == OCCUPIED


def test_the_window_follows_the_robot_and_forgets_what_falls_off():
    p = MapperParams(size_cells=60, recentre_margin_cells=10)  # a 6 m window
    m = OccupancyMemory(p, (0.0, 0.0))
    integrate(m, scan_of(np.array([[1.0, -2.0, 1.0, 2.0]]), range_max=2.5), range_max=2.5)
    assert state_at(m, 1.0, 0.0) == OCCUPIED and state_at(m, -1.0, 0.0) == FREE
    base = (m.row_base, m.col_base)
    assert not m.follow(1.5, 0.0)  # still inside the margin: the window stays
    assert m.follow(2.5, 0.0) and m.recentres == 1  # 5 cells from the edge: recentred on the robot
    assert (m.row_base, m.col_base) == (base[0], base[1] + 25)  # now x from -0.5 m to 5.4 m
    assert state_at(m, 1.0, 0.0) == OCCUPIED  # the same world cell keeps its evidence
    assert m.cell_of(-1.0, 0.0)[1] < 0  # fell off the window's west edge
    assert m.origin_x == pytest.approx((m.col_base) * 0.1)
    m.follow(20.0, 0.0)  # far away: everything falls off
    assert m.known_box() is None and not m.evidence.any()


def test_a_jump_of_more_than_a_window_forgets_everything():
    p = MapperParams(size_cells=60, recentre_margin_cells=10)  # a 6 m window
    m = OccupancyMemory(p)
    integrate(m, scan_of(ROOM, range_max=4.0), range_max=4.0)
    later = scan_of(ROOM, 2.0, 0.0, range_max=4.0)
    integrate(m, later, (9.0, 0.0, 0.0), range_max=4.0)  # 1.5 windows east (a window of 60 moves 90)
    fresh = OccupancyMemory(p, (9.0, 0.0))
    integrate(fresh, later, (9.0, 0.0, 0.0), range_max=4.0)
    assert (m.row_base, m.col_base) == (fresh.row_base, fresh.col_base) == (-30, 60)
    assert np.array_equal(m.evidence, fresh.evidence) and m.known_box() == fresh.known_box()


def test_codes_add_the_robot_margin_over_free_and_unknown_cells():
    m = OccupancyMemory(MapperParams(size_cells=100, robot_radius=0.2, safety_distance=0.1))
    integrate(m, scan_of(np.array([[1.0, -2.0, 1.0, 2.0]]), range_max=3.0), range_max=3.0)
    codes = m.codes()
    assert m.margin_cells == 3
    r, c = m.cell_of(1.0, 0.0)
    assert codes[r, c] == OCCUPIED
    assert codes[r, c - 3] == EXPANDED and codes[r, c - 4] == FREE  # in front, seen free
    assert codes[r, c + 3] == EXPANDED and codes[r, c + 4] == UNKNOWN  # behind, never seen
    assert (m.states()[codes == EXPANDED] != OCCUPIED).all()


def test_grid_world_observations_use_the_lattice():
    m = OccupancyMemory(MapperParams(resolution=1.0, size_cells=20), (5.0, 5.0))
    m.observe([[5, 5], [5, 6]], [[5, 7]], (5.0, 5.0))
    assert state_at(m, 6.0, 5.0) == FREE and state_at(m, 7.0, 5.0) == OCCUPIED
    m.observe([[5, 7]], [], (5.0, 5.0))
    assert m.evidence[m.cell_of(7.0, 5.0)] == 1  # +2 then -1: still occupied by weight
    m.observe([[100, 100]], [[-50, 3]], (5.0, 5.0))  # outside the window: ignored
    assert m.scans == 3


def test_same_scans_same_memory():
    scans = [scan_of(np.vstack([ROOM, BOX]), x, 0.3 * x, 0.2 * x) for x in np.linspace(-1.5, 0.5, 6)]
    a, b = OccupancyMemory(MapperParams(size_cells=120)), OccupancyMemory(MapperParams(size_cells=120))
    for k, r in enumerate(scans):
        x = np.linspace(-1.5, 0.5, 6)[k]
        integrate(a, r, (x, 0.3 * x, 0.2 * x))
        integrate(b, r, (x, 0.3 * x, 0.2 * x))
    assert np.array_equal(a.evidence, b.evidence) and np.array_equal(a.codes(), b.codes())


def _reference_scan(memory, ranges, a0, da, rmin, rmax, pose):
    """One scan into ``memory`` the long way: perception's shared pieces as numpy calls and the
    evidence rule cell by cell (what ``integrate_scan`` computes in one compiled kernel)."""
    p, res, n = memory.params, memory.resolution, memory.size
    x, y, yaw = pose
    memory.follow(x, y)
    d = np.asarray(ranges, dtype=np.float64)
    radius = rmax if p.max_range is None else min(rmax, p.max_range)
    codes = classify(d, rmin, radius)
    used = codes != INVALID
    length = np.where(codes == VALID, d, radius)[used]
    bearing = (yaw + (a0 + np.arange(d.size, dtype=np.float64) * da))[used]
    ends = np.stack([x + length * np.cos(bearing), y + length * np.sin(bearing)], axis=1)
    is_return = np.ascontiguousarray((codes == VALID)[used])
    ends = nudge_returns(ends, (x, y), is_return, p.return_nudge_cells * res)
    crossed = np.zeros((n, n), dtype=np.uint8)
    hit_rc = np.empty((ends.shape[0], 2), dtype=np.int64)
    touched = np.empty(n * n, dtype=np.int64)
    ue = np.ascontiguousarray((ends[:, 0] - memory.origin_x) / res + 0.5)
    ve = np.ascontiguousarray((ends[:, 1] - memory.origin_y) / res + 0.5)
    n_hits, _ = trace_beams((x - memory.origin_x) / res + 0.5, (y - memory.origin_y) / res + 0.5, ue, ve,
                            is_return, n, crossed, hit_rc, touched)
    hit = np.zeros((n, n), dtype=bool)
    for r, c in hit_rc[:n_hits]:
        if 0 <= r < n and 0 <= c < n:
            hit[r, c] = True
    missed = (crossed == 1) & ~hit
    ev = memory.evidence.astype(np.int64)
    ev[hit] = np.minimum(ev[hit] + p.hit, p.evidence_limit)
    ev[missed] = np.maximum(ev[missed] - p.miss, -p.evidence_limit)
    memory.evidence[:] = ev
    changed = np.argwhere(hit | missed)
    if changed.size:
        b = memory._box
        b[:] = (min(b[0], changed[:, 0].min()), max(b[1], changed[:, 0].max() + 1),
                min(b[2], changed[:, 1].min()), max(b[3], changed[:, 1].max() + 1))
    return int(hit.sum()), int(missed.sum())


@pytest.mark.parametrize("params", [MapperParams(size_cells=120, recentre_margin_cells=40), MapperParams(
    resolution=0.05, size_cells=90, max_range=2.5, return_nudge_cells=0.3, recentre_margin_cells=20)])
def test_the_compiled_scan_is_the_shared_pieces_bit_for_bit(params):
    rng = np.random.default_rng(3)
    fast, slow = OccupancyMemory(params), OccupancyMemory(params)
    for _ in range(40):
        pose = (float(rng.uniform(-2.5, 2.5)), float(rng.uniform(-2.5, 2.5)), float(rng.uniform(-4, 4)))
        ranges = scan_of(np.vstack([ROOM, BOX]), *pose)
        k = rng.integers(0, BEAMS, 40)  # odd readings: NaN, -inf, zero, below range_min, negative
        ranges[k[:8]], ranges[k[8:16]], ranges[k[16:24]], ranges[k[24:32]], ranges[k[32:]] = \
            np.nan, -np.inf, 0.0, 0.01, -1.0
        a0, da = (-math.pi, INC) if rng.random() < 0.5 else (1.0, -INC)  # clockwise scans too
        u = fast.integrate_scan(ranges, a0, da, 0.05, 8.0, pose)
        assert (u.hits, u.misses) == _reference_scan(slow, ranges, a0, da, 0.05, 8.0, pose)
        assert np.array_equal(fast.evidence, slow.evidence) and fast.known_box() == slow.known_box()
        assert (fast.row_base, fast.col_base) == (slow.row_base, slow.col_base)
    assert fast.recentres > 0 and (fast.evidence > 0).any() and (fast.evidence < 0).any()


@pytest.mark.parametrize("kwargs", [
    {"resolution": 0.0}, {"size_cells": 4}, {"hit": 0}, {"miss": 20}, {"evidence_limit": 200},
    {"expansion_metric": "manhattan"}, {"max_range": -1.0}, {"return_nudge_cells": 0.5},
    {"recentre_margin_cells": 200}, {"robot_radius": math.nan},
])
def test_params_are_validated(kwargs):
    with pytest.raises(MapperError):
        MapperParams(**kwargs)


def test_bad_scans_raise_mapper_error():
    m = OccupancyMemory(MapperParams(size_cells=50))
    ranges = np.ones(BEAMS, dtype=np.float32)
    with pytest.raises(MapperError):
        m.integrate_scan(ranges.reshape(2, -1), -math.pi, INC, 0.05, 8.0, (0.0, 0.0, 0.0))
    with pytest.raises(MapperError):
        m.integrate_scan(ranges, -math.pi, INC, 9.0, 8.0, (0.0, 0.0, 0.0))
    with pytest.raises(MapperError):
        m.integrate_scan(ranges, -math.pi, 0.0, 0.05, 8.0, (0.0, 0.0, 0.0))
    with pytest.raises(MapperError):
        m.integrate_scan(ranges, -math.pi, INC, 0.05, 8.0, (math.nan, 0.0, 0.0))
    with pytest.raises(MapperError):
        m.integrate_scan(ranges, -math.pi, INC, 0.05, 8.0, (1e15, 0.0, 0.0))
    assert m.scans == 0 and not m.evidence.any()
