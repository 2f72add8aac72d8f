"""What the benchmark runs on: Moving AI rows (trivial ones skipped), their two forms, the pictures."""
from __future__ import annotations

import math

import pytest

from antnav.bench import cases
from antnav.services.sim.movingai import ScenEntry, read_scen
from antnav.services.sim.scenario import ScenarioError


def _entry(sx, sy, gx, gy, optimal):
    return ScenEntry(0, "m.map", 32, 32, sx, sy, gx, gy, optimal)


def test_trivial_rows():
    # the optimum equals the octile distance: nothing is in the way
    assert cases.is_trivial(_entry(0, 0, 10, 3, 7 + 3 * math.sqrt(2)))
    # the goal is inside the square scanned from the start
    assert cases.is_trivial(_entry(5, 5, 9, 1, 9.0))
    assert not cases.is_trivial(_entry(5, 5, 9, 1, 9.0), lidar_radius=3)
    # a detour
    assert not cases.is_trivial(_entry(0, 0, 10, 3, 7 + 3 * math.sqrt(2) + 2.0))


def test_rows_are_spread_over_the_non_trivial_ones(shared_data):
    scen = shared_data / "movingai" / "room-32-32-4-random-1.scen"
    entries = read_scen(scen)
    rows = cases.select_rows(str(scen), 20)
    assert len(rows) == 20 and rows == sorted(rows)
    assert not any(cases.is_trivial(entries[r]) for r in rows)
    keep = [i for i, e in enumerate(entries) if not cases.is_trivial(e)]
    assert len(keep) < len(entries)  # the file has trivial rows, and they were left out
    assert rows[0] == keep[0] and rows[-1] == keep[-1]  # spread from the first to the last
    assert cases.select_rows(str(scen), 10_000) == keep


def test_movingai_case_has_both_forms(shared_data):
    root = shared_data / "movingai"
    case = cases.movingai_case(str(root / "room-32-32-4.map"), str(root / "room-32-32-4-random-1.scen"), 3, 0.5)
    e = read_scen(root / "room-32-32-4-random-1.scen")[3]
    g = case.grid
    assert g.start == (31 - e.start_y, e.start_x) and g.goal == (31 - e.goal_y, e.goal_x)  # row 0 at the bottom
    assert case.optimal_length_m == pytest.approx(e.optimal_length * 0.5)
    assert g.episode["expansion_cells"] == 0  # the robot a point, no expansion
    sc = case.build_scenario()
    assert (sc.start.x, sc.start.y) == pytest.approx((e.start_x * 0.5, (31 - e.start_y) * 0.5))
    assert case.group == "room-32-32-4" and case.id == "room-32-32-4#3" and case.default_mode == "gridworld"
    with pytest.raises(ScenarioError):
        cases.movingai_case(str(root / "room-32-32-4.map"), str(root / "room-32-32-4-random-1.scen"), 10**6, 1.0)


def test_pictures_hold_the_map():
    case = cases.scenario_case("default")
    pic = cases.picture(case, "stack")
    assert len(pic["polygons"]) == 5 and all(len(p) == 4 for p in pic["polygons"])
    assert pic["start"] == [0.0, 0.0] and pic["goal"] == [7.5, 0.0]
    grid_case = cases.scenario_case("paper_sim")
    assert grid_case.grid is not None and grid_case.grid.start == (1, 1)
    rows = cases.picture(grid_case, "gridworld")["grid"]["rows"]
    assert len(rows) == 27 and set("".join(rows)) == {".", "@"}
    assert cases.scenario_case("movingai_arena").grid is None  # a map and a box: no grid-world form
