"""The goal-distance field: exact 8-connected distances without corner cutting, the region it is
computed on, the goal off the map, the cache's recompute rule, the way down."""
from __future__ import annotations

import heapq
import math

import numpy as np
import pytest

from antnav.services.common.field import (
    SQRT2,
    FieldCache,
    FieldError,
    blocked_cells,
    field_on_map,
    goal_distance,
    octile,
    window_blocked,
)
from antnav.services.common.grid import EXPANDED, FREE, OCCUPIED, UNKNOWN
from antnav.services.sim.movingai import read_map


def dijkstra(passable: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """A plain heap Dijkstra with the same motion rule, the yardstick of the bucket kernel."""
    h, w = passable.shape
    dist = np.full((h, w), np.inf)
    heap = []
    for r, c in zip(*np.nonzero(np.isfinite(seeds))):
        if passable[r, c] and seeds[r, c] < dist[r, c]:
            dist[r, c] = seeds[r, c]
            heapq.heappush(heap, (seeds[r, c], r, c))
    while heap:
        d, r, c = heapq.heappop(heap)
        if d > dist[r, c]:
            continue
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                rr, cc = r + dr, c + dc
                if (dr, dc) == (0, 0) or not (0 <= rr < h and 0 <= cc < w) or not passable[rr, cc]:
                    continue
                if dr and dc and not (passable[r + dr, c] and passable[r, c + dc]):
                    continue
                nd = d + (SQRT2 if dr and dc else 1.0)
                if nd < dist[rr, cc]:
                    dist[rr, cc] = nd
                    heapq.heappush(heap, (nd, rr, cc))
    return dist


def test_matches_dijkstra_on_random_maps_with_several_sources():
    """Bit for bit: each cell's distance is the least ``dist[u] + cost`` over its neighbours, the
    same number whichever exact algorithm finds it (the kernel's bucket order or a heap's).
    Sources also sit just below a bucket's edge, where ``d + 1`` may round up onto the next."""
    rng = np.random.default_rng(7)
    for t in range(200):
        h, w = rng.integers(1, 40, 2)
        passable = rng.random((h, w)) > rng.uniform(0.0, 0.5)
        seeds = np.full((h, w), np.inf)
        for _ in range(rng.integers(1, 4)):
            k = float(rng.integers(0, 20))
            value = np.nextafter(k + 1.0, 0.0) if t % 2 else rng.choice([0.0, rng.uniform(0.0, 30.0)])
            seeds[rng.integers(h), rng.integers(w)] = value
        got, want = goal_distance(passable, seeds), dijkstra(passable, seeds)
        assert np.array_equal(got, want)


@pytest.mark.parametrize("name", ["maze-32-32-2", "room-32-32-4"])
def test_matches_dijkstra_on_maze_and_room_maps(shared_data, name):
    """The winding waves of a maze and of rooms joined by doors (the memory's hard cases), each
    cell of the Moving AI map 2 x 2 cells here, goals spread over the free cells and one off the
    map: bit for bit the heap Dijkstra's distances."""
    m = read_map(shared_data / "movingai" / f"{name}.map")
    blocked = np.kron(~m.passable, np.ones((2, 2), dtype=bool))
    free = np.argwhere(~blocked)
    rng = np.random.default_rng(5)
    for gr, gc in free[rng.choice(len(free), size=6, replace=False)]:
        seeds = np.full(blocked.shape, np.inf)
        seeds[gr, gc] = 0.0
        assert np.array_equal(goal_distance(~blocked, seeds), dijkstra(~blocked, seeds))
        f = field_on_map(blocked, 0.0, 0.0, 0.5, (gc * 0.5, gr * 0.5))
        assert f.box == (0, blocked.shape[0], 0, blocked.shape[1])
        assert np.array_equal(f.dist, dijkstra(~blocked, seeds) * 0.5)
    # goal off the map: the border cells start with their octile distance
    h, w = blocked.shape
    f = field_on_map(blocked, 0.0, 0.0, 1.0, (w + 30.0, h / 2))
    border = np.zeros((h, w), dtype=bool)
    border[0, :] = border[-1, :] = border[:, 0] = border[:, -1] = True
    rr, cc = np.nonzero(border)
    seeds = np.full((h, w), np.inf)
    seeds[rr, cc] = octile(round(h / 2) - rr, w + 30 - cc)
    assert np.array_equal(f.dist, dijkstra(~blocked, seeds))


def test_region_is_the_box_of_the_blocked_cells_goal_and_keep():
    rng = np.random.default_rng(11)
    for _ in range(200):
        h, w = rng.integers(5, 40, 2)
        blocked = rng.random((h, w)) < rng.choice([0.0, 0.003, 0.03, 0.3])
        rows, cols = np.nonzero(blocked)
        gr, gc = int(rng.integers(h)), int(rng.integers(w))
        f = field_on_map(blocked, 0.0, 0.0, 1.0, (float(gc), float(gr)))
        lo_r, hi_r = min([gr, *rows]), max([gr, *rows])
        lo_c, hi_c = min([gc, *cols]), max([gc, *cols])
        assert f.box == (max(0, lo_r - 2), min(h, hi_r + 3), max(0, lo_c - 2), min(w, hi_c + 3))


def test_no_corner_cutting_by_hand():
    # Two obstacles touch at a corner: the diagonal between them is closed, the way round is 2.
    passable = np.ones((2, 2), dtype=bool)
    passable[0, 1] = passable[1, 0] = False
    seeds = np.full((2, 2), np.inf)
    seeds[0, 0] = 0.0
    assert np.isinf(goal_distance(passable, seeds)[1, 1])
    open_map = np.ones((3, 3), dtype=bool)
    seeds = np.full((3, 3), np.inf)
    seeds[0, 0] = 0.0
    d = goal_distance(open_map, seeds)
    assert d[2, 2] == pytest.approx(2 * SQRT2) and d[0, 2] == 2.0 and d[2, 1] == pytest.approx(1 + SQRT2)
    np.testing.assert_allclose(d, octile(*np.indices((3, 3))))


def test_field_on_its_region_equals_the_field_on_the_whole_map():
    rng = np.random.default_rng(3)
    for _ in range(60):
        h, w = rng.integers(20, 60, 2)
        blocked = np.zeros((h, w), dtype=bool)
        for _ in range(rng.integers(0, 6)):  # a few blobs, so the region is smaller than the map
            r, c = rng.integers(0, h - 4), rng.integers(0, w - 4)
            blocked[r:r + rng.integers(1, 8), c:c + rng.integers(1, 8)] = True
        free = np.argwhere(~blocked)
        gr, gc = free[rng.integers(len(free))]
        rr, rc = free[rng.integers(len(free))]
        keep = (rr - 2, rr + 3, rc - 2, rc + 3)
        f = field_on_map(blocked, 0.0, 0.0, 0.5, (gc * 0.5, gr * 0.5), keep=keep)
        seeds = np.full((h, w), np.inf)
        seeds[gr, gc] = 0.0
        whole = goal_distance(~blocked, seeds) * 0.5
        r0, r1, c0, c1 = f.box
        assert r0 <= max(0, keep[0]) and c0 <= max(0, keep[2])
        np.testing.assert_allclose(f.dist, whole[r0:r1, c0:c1], rtol=0, atol=1e-9)
        assert f.goal_cell == (gr, gc) and not f.goal_blocked


def test_goal_off_the_map_is_approached_through_the_border():
    blocked = np.zeros((10, 10), dtype=bool)
    f = field_on_map(blocked, 0.0, 0.0, 1.0, (30.0, 5.0), keep=(0, 10, 0, 10))  # 20 cells east of the map
    assert f.goal_cell is None
    rows, cols = np.indices((10, 10))
    np.testing.assert_allclose(f.value(cols.ravel(), rows.ravel()).reshape(10, 10), octile(5 - rows, 30 - cols))


def test_blocked_goal_and_values_outside_the_region():
    blocked = np.zeros((8, 8), dtype=bool)
    blocked[4, 4] = True
    f = field_on_map(blocked, 0.0, 0.0, 1.0, (4.0, 4.0))
    assert f.goal_blocked and np.isinf(f.dist).all()
    g = field_on_map(np.zeros((40, 40), dtype=bool), 0.0, 0.0, 1.0, (1.0, 1.0), keep=(0, 3, 0, 3))
    assert g.box[1] < 40 and np.isinf(g.value([35.0], [35.0])[0])  # not computed that far


def test_blocked_cells_and_window():
    codes = np.array([[FREE, OCCUPIED], [EXPANDED, UNKNOWN]], dtype=np.int8)
    assert blocked_cells(codes).tolist() == [[False, True], [True, False]]
    win = window_blocked(codes, 3, 1, 6)
    assert win.shape == (6, 6) and win[3, 2] and win[4, 1] and win.sum() == 2
    with pytest.raises(FieldError):
        window_blocked(codes, 5, 0, 6)


def test_descent_turn_is_the_turn_onto_a_shortest_way():
    # Goal straight east of a wall: from the cell west of the wall the way down turns to the side.
    blocked = np.zeros((9, 9), dtype=bool)
    blocked[2:7, 5] = True
    f = field_on_map(blocked, 0.0, 0.0, 1.0, (8.0, 4.0))
    east = 0.0
    # (row 4, col 4), just west of the wall, heading east: the shortest ways start north or south
    assert f.descent_turn([4.0], [4.0], [east])[0] == pytest.approx(math.pi / 2)
    # (row 4, col 1): still far enough for a first move east to be on a shortest way
    assert f.descent_turn([1.0], [4.0], [east])[0] == pytest.approx(0.0)
    # (row 8, col 2): above the wall's end, east is on a shortest way: no turn
    assert f.descent_turn([2.0], [8.0], [east])[0] == pytest.approx(0.0)
    assert f.descent_turn([8.0], [4.0], [1.0])[0] == 0.0  # at the goal


def test_cache_recomputes_only_for_a_new_goal_or_a_change_near_the_robot():
    blocked = np.zeros((100, 100), dtype=bool)
    cache = FieldCache(near_cells=5)
    first = cache.field(blocked, 0.0, 0.0, 1.0, (90.0, 50.0), (10.0, 50.0))
    far = blocked.copy()
    far[50, 60] = True  # 50 cells from the robot
    assert cache.field(far, 0.0, 0.0, 1.0, (90.0, 50.0), (10.0, 50.0)) is first
    near = far.copy()
    near[52, 12] = True
    second = cache.field(near, 0.0, 0.0, 1.0, (90.0, 50.0), (10.0, 50.0))
    assert second is not first and np.isinf(second.value([60.0], [50.0])[0])  # the far change is in
    third = cache.field(near, 0.0, 0.0, 1.0, (90.0, 40.0), (10.0, 50.0))
    assert third is not second and cache.recomputes == 3
    assert cache.field(near, 1.0, 0.0, 1.0, (90.0, 40.0), (10.0, 50.0)) is not third  # the window moved


def test_bad_input_raises_field_error():
    with pytest.raises(FieldError):
        goal_distance(np.zeros((3, 3)), np.zeros((3, 3)))
    with pytest.raises(FieldError):
        goal_distance(np.ones((3, 3), dtype=bool), np.zeros((2, 3)))
    with pytest.raises(FieldError):
        goal_distance(np.ones((3, 3), dtype=bool), np.full((3, 3), -1.0))
    with pytest.raises(FieldError):
        field_on_map(np.zeros((3, 3), dtype=bool), 0.0, 0.0, 0.0, (1.0, 1.0))
    with pytest.raises(FieldError):
        field_on_map(np.zeros((3, 3), dtype=bool), 0.0, 0.0, 1.0, (math.nan, 1.0))
    with pytest.raises(FieldError):
        FieldCache(near_cells=-1)
