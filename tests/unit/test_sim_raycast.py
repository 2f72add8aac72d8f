"""Ray cast and signed distance against closed-form cases; Moving AI cells as merged boxes."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from antnav.services.sim.raycast import (
    cast_rays,
    geometry_from_grid,
    geometry_from_shapes,
    merge_blocked_cells,
    signed_distance,
)
from antnav.services.sim.scenario import Box, Circle, Polygon, Wall


def cast(shapes, angles, origin=(0.0, 0.0), range_max=100.0):
    g = geometry_from_shapes(shapes)
    return cast_rays(origin[0], origin[1], np.asarray(angles, float), g.segments, g.circles, range_max)


def test_wall_at_distance_d_gives_d_over_cos():
    d = 2.0
    angles = np.linspace(-1.2, 1.2, 41)
    r = cast([Polygon(((d, -50.0), (d + 0.1, -50.0), (d + 0.1, 50.0), (d, 50.0)))], angles)
    assert np.allclose(r, d / np.cos(angles), rtol=0, atol=1e-9)


def test_box_faces_and_rotated_corner():
    box = Box(center=(3.0, 0.0), size=(1.0, 1.0))
    # Beams hitting the near face x = 2.5 (|y| <= 0.5 there): r = 2.5 / cos(a).
    a = np.linspace(-0.19, 0.19, 9)
    assert np.allclose(cast([box], a), 2.5 / np.cos(a), atol=1e-9)
    # A beam straight up misses; a beam backwards misses.
    assert np.all(np.isinf(cast([box], [math.pi / 2, math.pi])))
    # Rotated by 45 degrees the nearest corner is at x = 3 - sqrt(2)/2.
    rot = Box(center=(3.0, 0.0), size=(1.0, 1.0), yaw=math.pi / 4)
    assert cast([rot], [0.0])[0] == pytest.approx(3.0 - math.sqrt(0.5), abs=1e-9)


def test_wall_shape_is_a_thick_segment():
    wall = Wall(start=(1.0, -2.0), end=(1.0, 2.0), thickness=0.2)
    assert cast([wall], [0.0])[0] == pytest.approx(0.9, abs=1e-12)


def test_circle_closed_form():
    c, rad = np.array([4.0, 1.0]), 0.5
    # Towards the centre: |c| - r.
    a0 = math.atan2(c[1], c[0])
    assert cast([Circle((4.0, 1.0), rad)], [a0])[0] == pytest.approx(math.hypot(4, 1) - rad, abs=1e-12)
    # Any beam: t = b - sqrt(b^2 - (|c|^2 - r^2)), b = c . d, when the discriminant is >= 0.
    angles = a0 + np.linspace(-0.2, 0.2, 21)
    d = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    b = d @ c
    disc = b * b - (c @ c - rad * rad)
    expected = np.where(disc >= 0, b - np.sqrt(np.maximum(disc, 0)), np.inf)
    assert np.any(np.isinf(expected)) and np.any(np.isfinite(expected))
    assert np.allclose(cast([Circle((4.0, 1.0), rad)], angles), expected, atol=1e-9)


def test_out_of_range_is_inf_and_nearest_hit_wins():
    shapes = [Circle((5.0, 0.0), 0.5), Circle((2.0, 0.0), 0.5)]
    assert cast(shapes, [0.0], range_max=1.4)[0] == math.inf
    assert cast(shapes, [0.0], range_max=1.5)[0] == pytest.approx(1.5)
    assert cast(shapes, [0.0], range_max=10.0)[0] == pytest.approx(1.5)


def test_origin_offset():
    r = cast([Box(center=(0.0, 0.0), size=(1.0, 1.0))], [0.0, math.pi / 2], origin=(-3.0, 0.0))
    assert r[0] == pytest.approx(2.5) and math.isinf(r[1])


def test_signed_distance_sign_and_value():
    g = geometry_from_shapes([Box(center=(0.0, 0.0), size=(2.0, 2.0)), Circle((5.0, 0.0), 1.0)])
    sd = lambda x, y: signed_distance(x, y, g.segments, g.seg_poly, g.n_polys, g.circles)  # noqa: E731
    assert sd(0.0, 0.0) == pytest.approx(-1.0)
    assert sd(0.5, 0.0) == pytest.approx(-0.5)
    assert sd(2.0, 0.0) == pytest.approx(1.0)
    assert sd(-3.0, -3.0) == pytest.approx(math.hypot(2.0, 2.0))
    assert sd(5.0, 0.5) == pytest.approx(-0.5)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.lists(st.booleans(), min_size=7, max_size=7), min_size=1, max_size=7))
def test_merged_rectangles_cover_blocked_cells_exactly_once(rows):
    blocked = np.array(rows, dtype=bool)
    cover = np.zeros(blocked.shape, int)
    for r0, r1, c0, c1 in merge_blocked_cells(blocked):
        cover[r0:r1 + 1, c0:c1 + 1] += 1
    assert np.array_equal(cover, blocked.astype(int))


def test_grid_geometry_places_cells_on_multiples_of_cell_size():
    # World rows: the blocked cell at world row 2, col 3 spans x in [2.5, 3.5] with s = 1.
    blocked = np.zeros((5, 5), bool)
    blocked[2, 3] = True
    g = geometry_from_grid(blocked, 1.0)
    r = cast_rays(0.0, 2.0, np.array([0.0, math.pi, -math.pi / 2]), g.segments, g.circles, 50.0)
    assert r[0] == pytest.approx(2.5)  # the blocked cell
    assert r[1] == pytest.approx(0.5)  # the border ring beyond col 0 (its edge at x = -0.5)
    assert r[2] == pytest.approx(2.5)  # the border below world row 0 (edge at y = -0.5)
    sd = signed_distance(3.0, 2.0, g.segments, g.seg_poly, g.n_polys, g.circles)
    assert sd == pytest.approx(-0.5)
    # Without the border, beams leave the map.
    g2 = geometry_from_grid(blocked, 1.0, border=False)
    assert math.isinf(cast_rays(0.0, 2.0, np.array([math.pi]), g2.segments, g2.circles, 50.0)[0])
