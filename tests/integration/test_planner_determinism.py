"""The same planner inputs and seed give the same path in another process (DESIGN.md, determinism)."""
from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np

from antnav.services.planner.aco import ImprovedACO
from tests.unit.test_planner_aco import random_local_grid


def test_same_seed_same_path_across_processes():
    rng = np.random.default_rng(20240601)
    cells, start, goal = [random_local_grid(rng) for _ in range(8)][7]
    here = ImprovedACO().plan(cells, start, goal, np.random.default_rng(99)).cells
    code = textwrap.dedent(
        f"""
        import numpy as np
        from antnav.services.planner.aco import ImprovedACO
        cells = np.array({cells.tolist()}, dtype=np.int8)
        r = ImprovedACO().plan(cells, {start}, {goal}, np.random.default_rng(99))
        print(r.cells.tolist())
        """
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120)
    assert out.stdout.strip() == str(here.tolist())
