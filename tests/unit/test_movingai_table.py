"""The Moving AI table (antnav bench map --movingai): the problems it picks, how it pools them, and
a fixed subset of its episodes that must all reach the goal with the default options."""
from __future__ import annotations

import pytest

from antnav.gridworld import movingai as mv
from antnav.services.sim.movingai import read_scen

# Two problems of every map (the 6th and 16th of its 20): long ones on the trap maps.
SUBSET = (5, 15)


@pytest.fixture(scope="module")
def maps(shared_data):
    found = mv.default_maps(shared_data / "movingai")
    assert {p.stem for p in found} >= {"arena", "den020d", "maze-32-32-2", "room-32-32-4", "room-64-64-8",
                                       "random-32-32-10", "warehouse-10-20-10-2-1", "empty-16-16"}
    return found


def test_problems_are_spread_over_the_scen_with_an_optimum_of_at_least_10(maps):
    for path in maps:
        picked = mv.problems(path)
        entries = read_scen(mv.scen_for(path))
        eligible = [i for i, e in enumerate(entries) if e.optimal_length >= 10]
        assert len(picked) == min(20, len(eligible))
        assert [p.entry for p in picked] == sorted(p.entry for p in picked)
        assert picked[0].entry == eligible[0] and picked[-1].entry == eligible[-1]
        assert all(p.optimum >= 10 for p in picked)
        p = picked[0]
        e = entries[p.entry]
        assert p.goal[1] == e.goal_x and mv.episode_params(p).max_steps >= 4 * e.optimal_length


@pytest.mark.slow
def test_a_fixed_subset_is_reached_on_every_map_with_the_defaults(maps):
    for path in maps:
        occ = mv.load_occupancy(path)
        picked = mv.problems(path)
        for k in SUBSET:
            if k < len(picked):
                rec = mv.record(picked[k], mv.run_problem(occ, picked[k], "map"))
                assert rec["reached"] and not rec["collision"], (path.stem, k, rec)


def test_table_pools_the_maps_and_compares_on_episodes_both_reached():
    def rec(length, reached=True, corners=2, optimum=10.0):
        return {"entry": 0, "optimum": optimum, "reached": reached, "reason": "reached" if reached else "step_limit",
                "collision": False, "length": length, "corners": corners, "steps": int(length)}

    runs = {
        "a": {"map": [rec(11.0), rec(20.0)], "freespace": [rec(10.0), rec(20.0, corners=4)]},
        "b": {"map": [rec(30.0, reached=False)], "freespace": [rec(12.0)]},
    }
    tab = mv.table(runs)
    assert tab["a"]["map"]["reached"] == 2 and tab["a"]["map"]["vs_reference"] == pytest.approx(31 / 30)
    assert tab["a"]["map"]["corners_vs_reference"] == pytest.approx(4 / 6)
    assert tab["b"]["map"]["reached"] == 0 and "vs_reference" not in tab["b"]["map"]
    pooled = tab["all maps"]["map"]
    assert pooled["episodes"] == 3 and pooled["reached"] == 2 and pooled["vs_reference"] == pytest.approx(31 / 30)
    assert pooled["vs_optimum"] == pytest.approx(31 / 20)
    assert "| all maps |" in mv.render(tab)
