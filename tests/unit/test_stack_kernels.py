"""The stack's per-cycle kernels give, bit for bit, what their array forms gave.

Each kernel replaced a few numpy calls on small arrays (docs/benchmarks.md, "Where the time of a
stack run goes"); the reference here is that array form, written out again, fed random inputs
with the edge values (NaN, infinities, zeros, ties) the stages meet.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from antnav.services.common.grid import EXPANDED, FREE, MOVES, OCCUPIED, UNKNOWN
from antnav.services.common.raytrace import nudge_returns
from antnav.services.common.readings import INVALID, NO_RETURN, VALID, classify
from antnav.services.perception.local_grid import _cell_coords, _states
from antnav.services.perception.pipeline import _split_beams
from antnav.services.perception.sectors import sector_stats, sector_ids
from antnav.services.planner.apf import APF, APFParams, obstacle_distance, potential_field
from antnav.services.sim.raycast import signed_distance
from antnav.services.sim.scenario import load_scenario
from antnav.services.sim.world import World, _motion, _too_near_f32, integrate_arc

RNG = np.random.default_rng(20)


def same_bits(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def ranges(n):
    d = RNG.uniform(-0.5, 4.0, n)
    pick = RNG.random(n)
    d[pick < 0.15] = np.inf
    d[(pick >= 0.15) & (pick < 0.2)] = np.nan
    d[(pick >= 0.2) & (pick < 0.22)] = 0.0
    d[(pick >= 0.22) & (pick < 0.23)] = -np.inf
    return d


@pytest.mark.parametrize("n", [0, 1, 7, 720])
def test_classify_is_the_masked_assignment(n):
    d = ranges(n)
    for rmin, rad in ((0.05, 3.0), (0.0, 1.25), (0.5, 0.6)):
        ref = np.full(d.shape, INVALID, dtype=np.int8)
        positive = d > 0.0
        ref[positive & (d > rad)] = NO_RETURN
        ref[positive & (d >= rmin) & (d <= rad)] = VALID
        assert same_bits(classify(d, rmin, rad), ref)


@pytest.mark.parametrize("n", [0, 1, 500])
def test_nudge_is_the_array_formula(n):
    ends = RNG.normal(0.0, 3.0, (n, 2))
    origin = (float(RNG.normal()), float(RNG.normal()))
    if n:
        ends[0] = origin  # a return at the sensor itself: no direction, no nudge
    is_return = RNG.random(n) < 0.7
    for nudge in (0.0, 0.01, 0.3):
        rel = ends - np.array(origin)
        dist = np.hypot(rel[:, 0], rel[:, 1])
        scale = np.where(is_return & (dist > 0), nudge / np.where(dist > 0, dist, 1.0), 0.0)
        assert same_bits(nudge_returns(ends, origin, is_return, nudge), ends + rel * scale[:, None])


def test_split_beams_is_the_masked_selection():
    for n in (0, 3, 720):
        d = ranges(n)
        a0, da, radius = -math.pi, 2 * math.pi / max(n, 1), 1.25
        codes = classify(d, 0.05, radius)
        valid, no_return, used = codes == VALID, codes == NO_RETURN, codes != INVALID
        theta = a0 + np.arange(n, dtype=np.float64) * da
        free_range = np.where(valid, d, np.where(no_return, radius, -1.0))
        got = _split_beams(d, codes, a0, da, radius)
        ref = (free_range, free_range[used], theta[used], valid[used], d[valid], theta[valid])
        assert all(same_bits(g, r) for g, r in zip(got, ref))


def test_sector_nearest_is_minimum_at():
    theta = RNG.uniform(-4.0, 4.0, 900)
    d = RNG.uniform(0.05, 3.0, 900)
    d[::97] = d[1::97][: d[::97].size]  # ties
    idx = sector_ids(theta, 16) - 1
    ref = np.full(16, np.inf)
    np.minimum.at(ref, idx, d)
    stats = sector_stats(d, theta, 16)
    assert same_bits(stats.nearest, ref)
    assert same_bits(stats.counts, np.bincount(idx, minlength=16).astype(np.int64))


def test_cell_states_and_coordinates_are_the_array_forms():
    n = 17
    crossed = (RNG.random((n, n)) < 0.4).astype(np.uint8)
    hit_rc = RNG.integers(-3, n + 3, (60, 2)).astype(np.int64)
    ref = np.full((n, n), UNKNOWN, dtype=np.int8)
    ref[crossed.view(np.bool_)] = FREE
    ref[n // 2, n // 2] = FREE
    inside = (hit_rc[:, 0] >= 0) & (hit_rc[:, 0] < n) & (hit_rc[:, 1] >= 0) & (hit_rc[:, 1] < n)
    ref[hit_rc[inside, 0], hit_rc[inside, 1]] = OCCUPIED
    assert same_bits(_states(crossed, hit_rc, n // 2), ref)
    ends = RNG.normal(0.0, 2.0, (300, 2))
    ue, ve = _cell_coords(ends, -0.85, 0.35, 0.1)
    assert same_bits(ue, (ends[:, 0] - -0.85) / 0.1 + 0.5) and same_bits(ve, (ends[:, 1] - 0.35) / 0.1 + 0.5)


def test_too_near_and_float32_is_the_array_form():
    r = np.array([0.01, np.inf, 0.5, np.nan, 0.0, 2.0, -1.0, 0.05])
    ref = np.where(np.isfinite(r) & (r < 0.05), np.nan, r).astype(np.float32)
    assert same_bits(_too_near_f32(r.copy(), 0.05), ref)


def _reference_motion(world, x0, y0, yaw0, v, omega, dt):
    """World.step's former sub-step and bisection loop, one Python gap() per probe."""
    g = world.static
    radius = world.robot.radius

    def gap(f):
        x, y, _ = integrate_arc(x0, y0, yaw0, v, omega, f * dt)
        return signed_distance(x, y, g.segments, g.seg_poly, g.n_polys, g.circles) - radius

    frac, blocked = 1.0, False
    gap0 = gap(0.0)
    if gap0 < 0.0:
        return (0.0 if gap(1.0) < gap0 else 1.0), True
    n_sub = max(1, math.ceil(abs(v) * dt / (0.5 * radius)))
    lo = 0.0
    for k in range(1, n_sub + 1):
        f = k / n_sub
        if gap(f) < 0.0:
            blocked, hi = True, f
            for _ in range(20):
                mid = 0.5 * (lo + hi)
                if gap(mid) < 0.0:
                    hi = mid
                else:
                    lo = mid
            frac = lo
            break
        lo = f
    return frac, blocked


def test_motion_kernel_is_the_python_loop():
    world = World(load_scenario("maze"))
    g = world.static
    contacts = 0
    for _ in range(400):
        x0, y0 = RNG.uniform(0.0, 6.0, 2)
        yaw0 = RNG.uniform(-math.pi, math.pi)
        v, omega, dt = RNG.uniform(-2.0, 2.0), RNG.choice([0.0, 1e-10, RNG.uniform(-3, 3)]), 0.01 * RNG.integers(1, 30)
        ref = _reference_motion(world, x0, y0, yaw0, v, omega, dt)
        got = _motion(x0, y0, yaw0, v, omega, dt, world.robot.radius, 0.5, 20, g.segments, g.seg_poly, g.n_polys,
                      g.circles)
        assert got == ref
        contacts += ref[1]
    assert contacts > 20  # the contact branches ran


def test_apf_descent_and_distance_match_the_array_and_loop_forms():
    for _ in range(200):
        n = int(RNG.choice([9, 17]))
        cells = RNG.choice(np.array([FREE, OCCUPIED, EXPANDED, UNKNOWN], np.int8), size=(n, n), p=[0.7, 0.1, 0.15, 0.05])
        start, goal = tuple(int(v) for v in RNG.integers(0, n, 2)), tuple(int(v) for v in RNG.integers(0, n, 2))
        cells[start] = cells[goal] = FREE
        obstacle = (cells == OCCUPIED) | (cells == EXPANDED)
        r, c = np.arange(n), np.arange(n)
        column = np.where(obstacle[None], ((r[:, None] - r[None]) ** 2)[:, :, None], 4 * n * n).min(axis=1)
        d2 = (column[:, None, :] + ((c[:, None] - c[None]) ** 2)[None]).min(axis=-1)
        assert same_bits(obstacle_distance(cells), np.sqrt(d2.astype(float)))
        # the former descent: greedy over MOVES, first of equals, the goal entered at once
        params = APFParams()
        field = potential_field(cells, goal, params)
        mask = cells == FREE
        mask[start] = True
        path, here, seen = [start], start, {start}
        while here != goal and len(path) <= params.max_steps:
            best, best_u = None, math.inf
            for dr, dc in MOVES:
                rr, cc = here[0] + int(dr), here[1] + int(dc)
                if not (0 <= rr < n and 0 <= cc < n) or not mask[rr, cc] or (rr, cc) in seen:
                    continue
                if dr and dc and not (mask[here[0] + dr, here[1]] and mask[here[0], here[1] + dc]):
                    continue
                if (rr, cc) == goal:
                    best, best_u = (rr, cc), -math.inf
                    break
                if field[rr, cc] < best_u:
                    best, best_u = (rr, cc), float(field[rr, cc])
            if best is None or best_u >= field[here]:
                break
            path.append(best)
            seen.add(best)
            here = best
        result = APF(params).plan(cells, start, goal, None)
        got = result.cells if result.ok else result.info["partial"]
        assert same_bits(got, np.array(path, dtype=np.int64))
        assert result.ok == (here == goal)


def test_moving_geometry_is_the_concatenated_shapes():
    """World.geometry_at builds the movers' arrays directly (and keeps the last time's): the same
    bits as the static geometry concatenated with geometry_from_shapes of the movers."""
    from antnav.services.sim.raycast import geometry_from_shapes

    scn = load_scenario("moving")
    assert {m.shape for m in scn.moving_obstacles} == {"circle", "box"}
    world = World(scn, seed=0)
    for t in np.concatenate([RNG.uniform(0.0, 400.0, 300), [0.0, 0.0, 17.25, 17.25]]):
        g = world.geometry_at(float(t))
        ref = world.static.concat(geometry_from_shapes(world.moving_shapes(float(t))))
        assert g.n_polys == ref.n_polys
        for a, b in ((g.segments, ref.segments), (g.seg_poly, ref.seg_poly), (g.circles, ref.circles)):
            assert same_bits(a, b)
    world.time_s = 3.5
    assert same_bits(world.geometry_at().segments, world.geometry_at(3.5).segments)
