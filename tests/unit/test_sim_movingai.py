"""Moving AI map and scen readers, against the benchmark files in /work/shared/data/movingai."""
from __future__ import annotations

import heapq
import math
from pathlib import Path

import numpy as np
import pytest

from antnav.services.sim.movingai import (
    MapFormatError,
    cell_to_world,
    read_map,
    read_scen,
    world_to_cell,
)

DATA = Path("/work/shared/data/movingai")
MAPS = {"arena": (49, 49), "empty-16-16": (16, 16), "room-32-32-4": (32, 32)}
SCENS = {
    "arena": "arena.map.scen",
    "empty-16-16": "empty-16-16-random-1.scen",
    "room-32-32-4": "room-32-32-4-random-1.scen",
}

pytestmark = pytest.mark.skipif(not DATA.is_dir(), reason="Moving AI data folder not present")


def octile_dijkstra(passable: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> float:
    """Shortest 8-connected length on passable[row, col], no corner cutting; start/goal are (x, y)."""
    h, w = passable.shape
    sx, sy = start
    dist = {(sx, sy): 0.0}
    heap = [(0.0, sx, sy)]
    while heap:
        d, x, y = heapq.heappop(heap)
        if (x, y) == goal:
            return d
        if d > dist[(x, y)]:
            continue
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                if dx == 0 and dy == 0:
                    continue
                nx, ny = x + dx, y + dy
                if not (0 <= nx < w and 0 <= ny < h) or not passable[ny, nx]:
                    continue
                if dx and dy and not (passable[y, nx] and passable[ny, x]):
                    continue
                nd = d + (math.sqrt(2.0) if dx and dy else 1.0)
                if nd < dist.get((nx, ny), math.inf):
                    dist[(nx, ny)] = nd
                    heapq.heappush(heap, (nd, nx, ny))
    return math.inf


@pytest.mark.parametrize("name", sorted(MAPS))
def test_read_map_dimensions_and_terrain(name):
    m = read_map(DATA / f"{name}.map")
    assert (m.width, m.height) == MAPS[name]
    assert m.passable.shape == (m.height, m.width)
    # Cross-check against a direct character count of the file.
    rows = (DATA / f"{name}.map").read_text().splitlines()[4:]
    expected = sum(ch in ".GS" for row in rows for ch in row)
    assert int(m.passable.sum()) == expected
    assert m.name == name


def test_known_cells():
    empty = read_map(DATA / "empty-16-16.map")
    assert empty.passable.all()
    arena = read_map(DATA / "arena.map")
    # The first file row of arena.map is a wall of trees; row 1 starts "TTT...".
    assert not arena.passable[0].any()
    assert list(arena.passable[1, :4]) == [False, False, False, True]
    room = read_map(DATA / "room-32-32-4.map")
    assert list(room.passable[0, :5]) == [False, False, False, True, False]


def test_crlf_is_tolerated(tmp_path):
    src = (DATA / "room-32-32-4.map").read_bytes().replace(b"\r\n", b"\n")
    crlf = tmp_path / "room.map"
    crlf.write_bytes(src.replace(b"\n", b"\r\n"))
    a = read_map(DATA / "room-32-32-4.map")
    b = read_map(crlf)
    assert np.array_equal(a.passable, b.passable)
    scen = (DATA / "room-32-32-4-random-1.scen").read_bytes().replace(b"\n", b"\r\n")
    (tmp_path / "room.scen").write_bytes(scen)
    assert read_scen(tmp_path / "room.scen") == read_scen(DATA / "room-32-32-4-random-1.scen")


def test_scen_columns():
    entries = read_scen(DATA / "room-32-32-4-random-1.scen")
    # Second line of the file: 5 room-32-32-4.map 32 32 21 14 9 0 23.65685425
    e = entries[0]
    assert (e.bucket, e.map, e.width, e.height) == (5, "room-32-32-4.map", 32, 32)
    assert (e.start_x, e.start_y, e.goal_x, e.goal_y) == (21, 14, 9, 0)
    assert e.optimal_length == pytest.approx(23.65685425)
    assert len(entries) == 341
    arena = read_scen(DATA / "arena.map.scen")
    assert arena[0].map == "maps/dao/arena.map" and arena[0].optimal_length == 1.0


@pytest.mark.parametrize("name", sorted(MAPS))
def test_scen_optimal_length_matches_dijkstra(name):
    m = read_map(DATA / f"{name}.map")
    entries = read_scen(DATA / SCENS[name])
    # A few entries spread over the file, including the longest bucket.
    picks = [entries[0], entries[len(entries) // 2], entries[-1]]
    for e in picks:
        assert m.passable[e.start_y, e.start_x] and m.passable[e.goal_y, e.goal_x]
        d = octile_dijkstra(m.passable, (e.start_x, e.start_y), (e.goal_x, e.goal_y))
        assert d == pytest.approx(e.optimal_length, abs=1e-4), e


def test_cell_to_world_flips_rows():
    # File row 0 is the top: with H = 10 and s = 0.5 it sits at world y = 9 * 0.5.
    assert cell_to_world(0, 0, 0.5, 10) == (0.0, 4.5)
    assert cell_to_world(3, 9, 0.5, 10) == (1.5, 0.0)
    m = read_map(DATA / "room-32-32-4.map")
    x, y = m.cell_to_world(np.array([1, 2]), np.array([0, 31]), 1.5)
    assert np.allclose(x, [1.5, 3.0]) and np.allclose(y, [31 * 1.5, 0.0])
    assert world_to_cell(1.5, 0.1, 1.5, 32) == (1, 31)
    # world_passable()[world_row] is the file row H-1-world_row.
    assert np.array_equal(m.world_passable()[0], m.passable[31])


@pytest.mark.parametrize(
    "text, line, words",
    [
        ("type octile\nheight 2\nwidth 2\nmap\n..\n", 5, "expected 2 grid rows"),
        ("type octile\nheight 2\nwidth 2\nmap\n..\n.x\n", 6, "unknown terrain 'x'"),
        ("type octile\nheight 2\nwidth 3\nmap\n...\n..\n", 6, "has 2 characters"),
        ("type octile\nheight two\nwidth 2\nmap\n..\n..\n", 2, "must be an integer"),
        ("type octile\nheight 2\nwidth 2\ngrid\n..\n..\n", 4, "expected 'map'"),
    ],
)
def test_bad_map_names_line_and_problem(tmp_path, text, line, words):
    p = tmp_path / "bad.map"
    p.write_text(text)
    with pytest.raises(MapFormatError) as exc:
        read_map(p)
    assert exc.value.line == line
    assert words in str(exc.value) and f"bad.map:{line}" in str(exc.value)


def test_bad_scen_names_line(tmp_path):
    p = tmp_path / "bad.scen"
    p.write_text("version 1\n0\tm.map\t4\t4\t0\t0\t3\t3\t4.24\n0\tm.map\t4\t4\t0\t9\t3\t3\t4.24\n")
    with pytest.raises(MapFormatError, match=r"bad.scen:3: start y 9 outside"):
        read_scen(p)
