"""A planner from another package: installed into a temporary folder, found by its entry point,
and driving the whole stack, the in-process runner and stage replay like a built-in planner."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.netutil import pip_install

EXAMPLE = Path(__file__).resolve().parents[1] / "plugin_example"


@pytest.fixture(scope="module")
def plugin_env(tmp_path_factory):
    """The environment of a process that sees the example package as installed (pip --target)."""
    target = tmp_path_factory.mktemp("plugin")
    out = subprocess.run(pip_install("--target", str(target), str(EXAMPLE)),
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(target), env.get("PYTHONPATH", "")) if p)
    return env


def _python(env, code: str) -> str:
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_the_registry_finds_the_plugin_only_where_it_is_installed(plugin_env):
    code = "from antnav.services.planner.registry import planner_names; print(' '.join(planner_names()))"
    assert "bfs_example" in _python(plugin_env, code).split()
    assert "bfs_example" not in _python(dict(os.environ), code).split()


def test_the_stack_runs_with_the_plugin_planner(plugin_env, tmp_path):
    record = tmp_path / "plugin.mcap"
    out = subprocess.run([sys.executable, "-m", "antnav.cli", "sim", "--scenario", "corridor", "--lockstep",
                          "--planner", "bfs_example", "--no-plot", "--json", "--quiet", "--record", str(record)],
                         cwd=tmp_path, env=plugin_env, capture_output=True, text=True, timeout=400)
    summary = json.loads([ln for ln in out.stdout.splitlines() if ln.startswith("{")][-1])
    assert out.returncode == 0 and summary["reached"] and summary["collisions"] == 0, out.stderr[-2000:]
    # every path of the run came from the plug-in, and stage replay rebuilds it from the recording
    check = f"""
from antnav.stack.summary import read_run
from antnav.tools.stage_replay import run_stage
planners = {{p.planner for _t, p in read_run({str(record)!r}, "sim")["path"]}}
report = run_stage({str(record)!r}, "planner")
print(sorted(planners), report["ok"], report["outputs"], report["mismatches"])
"""
    planners, ok, outputs, mismatches = _python(plugin_env, check).rsplit(" ", 3)
    assert planners == "['bfs_example']" and ok == "True" and int(outputs) > 10 and mismatches.strip() == "0"


def test_the_in_process_runner_takes_the_plugin(plugin_env):
    code = ("from antnav.stack.inprocess import run_inprocess\n"
            "run = run_inprocess('corridor', planner='bfs_example')\n"
            "print(run.summary['reached'], {p.planner for p in run.outputs['path']})")
    assert _python(plugin_env, code).strip() == "True {'bfs_example'}"
