"""Every planner picked by name on the process stack (`antnav sim --planner NAME`, lockstep)."""
from __future__ import annotations

import concurrent.futures

import pytest

from antnav.stack.summary import read_run
from tests.netutil import antnav_sim

ROBOT = "sim"

PICKED = ["aco", "astar", "apf", "bfo"]


@pytest.fixture(scope="module")
def picked_runs(tmp_path_factory):
    """A lockstep run of the default scenario with each planner picked by name, two at a time (every
    one of them reaches this goal; in u_shape APF circles until the time limit, five times as long)."""
    def one(planner):
        folder = tmp_path_factory.mktemp(f"picked-{planner}")
        return antnav_sim(folder, "--lockstep", "--no-plot", "--planner", planner,
                          "--record", str(folder / "p.mcap"), timeout=900)

    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
        return dict(zip(PICKED, pool.map(one, PICKED)))


@pytest.mark.parametrize("planner", PICKED)
def test_every_planner_can_be_picked_by_name(picked_runs, planner):
    code, s = picked_runs[planner]
    rec = read_run(s["recording"], ROBOT)
    assert {p.planner for _t, p in rec["path"]} == {planner}
    assert s["cycles"] > 10
    assert s["reached"] and s["collisions"] == 0 and code == 0
