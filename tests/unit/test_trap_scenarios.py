"""The trap scenarios really are traps: the defaults (``distance: map``) reach each goal, the
paper's ``distance: euclidean`` does not (it circles until the time limit).

The stack runs in one process (antnav.stack.inprocess: the stages and parameters of `antnav sim
--lockstep`); tests/integration/test_sim_stack.py runs every shipped scenario, these included,
through the process stack with the defaults.
"""
from __future__ import annotations

import dataclasses

import pytest

from antnav.services.sim.scenario import load_scenario
from antnav.stack.inprocess import run_inprocess

TRAPS = ["u_trap", "dead_end", "maze", "rooms"]


def with_distance(name: str, distance: str):
    scn = load_scenario(name)
    stack = {k: dict(v) for k, v in scn.stack.items()}
    stack.setdefault("subgoal", {})["distance"] = distance
    return dataclasses.replace(scn, stack=stack)


@pytest.mark.slow
@pytest.mark.parametrize("name", TRAPS)
def test_the_map_gets_out_and_the_paper_distance_stays_caught(name):
    by_map = run_inprocess(load_scenario(name)).summary
    assert by_map["reached"] and by_map["collisions"] == 0, by_map
    paper = run_inprocess(with_distance(name, "euclidean")).summary
    assert not paper["reached"] and paper["reason"] == "time_limit", paper
    assert paper["collisions"] == 0  # caught, not crashed: it circles where the trap holds it
