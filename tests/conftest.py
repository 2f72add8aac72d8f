"""Shared fixtures: where the public test data lives (../shared/data beside the checkout)."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def shared_data_dir() -> Path:
    """../shared/data next to the repository (CI lays a copy there); ANTNAV_SHARED_DATA overrides."""
    env = os.environ.get("ANTNAV_SHARED_DATA")
    candidates = [Path(env)] if env else []
    candidates.append(REPO.parent / "shared" / "data")
    for c in candidates:
        if c.is_dir():
            return c
    raise FileNotFoundError("public test data not found: put ../shared/data beside the checkout "
                            "or set ANTNAV_SHARED_DATA")


@pytest.fixture(scope="session")
def shared_data() -> Path:
    return shared_data_dir()



# The files that take longest (minutes each, measured with --durations=0), started first: xdist
# hands whole files to its workers in collection order (`--dist loadfile --no-loadscope-reorder`
# in pyproject.toml), so the short files fill in at the end and the two workers finish together.
LONGEST_FIRST = (
    "tests/integration/test_sim_stack.py",
    "tests/integration/test_install.py",
    "tests/integration/test_two_hosts.py",
    "tests/integration/test_devices_vs_sim.py",
    "tests/integration/test_bench_run_modes.py",
    "tests/faults/test_recover_flips.py",
    "tests/integration/test_foxglove_live.py",
    "tests/faults/test_every_command.py",
    "tests/unit/test_architecture.py",
    "tests/replay/test_offline_run.py",
    "tests/unit/test_bench_run.py",
    "tests/integration/test_planner_plugin.py",
    "tests/integration/test_sim_planners.py",
    "tests/integration/test_goal.py",
    "tests/integration/test_sim_realtime.py",
)


def pytest_collection_modifyitems(config, items):
    rank = {path: i for i, path in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.nodeid.split("::")[0], len(rank)))  # stable: the rest keep their order
