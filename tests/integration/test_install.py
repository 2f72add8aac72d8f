"""A non-editable install outside the clone: `pip install` of a copy of the repository into a fresh virtual
environment (made without pip of its own: this interpreter's pip installs into it), then `antnav launch sim`
(the shipped profile, by name) from an empty folder reaches its goal.

The new environment reuses this one's dependencies (a .pth file listing this interpreter's site-packages
folders, whose own .pth hooks, such as an editable install of the clone, are not run from there),
and installs antnav itself with `--no-deps`. Bounded: every step has a timeout.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from antnav.messages import Event, MessageError
from tests.netutil import client_of_launcher, endpoint, free_port, pip_install, stop, wait_for

REPO = Path(__file__).resolve().parents[2]
IGNORE = shutil.ignore_patterns(".git", "build", "dist", "*.egg-info", "__pycache__", ".pytest_cache", "*.mcap",
                                "*.png", "recordings")

pytestmark = pytest.mark.slow


def dependency_paths() -> list[str]:
    """This interpreter's site-packages folders (where eclipse-zenoh, numpy, ... are), not the clone."""
    out = []
    for p in sys.path:
        if p and ("site-packages" in p or "dist-packages" in p) and os.path.isdir(p) \
                and not Path(p).resolve().is_relative_to(REPO):
            out.append(p)
    return list(dict.fromkeys(out))


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    root = tmp_path_factory.mktemp("install")
    src, venv = root / "src", root / "venv"
    shutil.copytree(REPO, src, ignore=IGNORE)
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    python = venv / "bin" / "python"
    site = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True, timeout=60).stdout.strip()
    Path(site, "antnav-test-dependencies.pth").write_text("\n".join(dependency_paths()) + "\n")
    out = subprocess.run(pip_install(str(src), into=python), capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    shutil.rmtree(src)  # nothing of the sources is left to import from
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    return {"venv": venv, "python": python, "antnav": venv / "bin" / "antnav", "env": env, "root": root}


def test_the_install_carries_the_profiles_and_runs_from_itself(installed, tmp_path):
    out = subprocess.run([str(installed["python"]), "-c",
                          "import antnav, antnav.deploy, antnav.launch.profile as p; "
                          "print(antnav.__file__); print(p.resolve_profile('sim')); print(p.resolve_profile('robot'))"],
                         capture_output=True, text=True, cwd=tmp_path, env=installed["env"], timeout=120)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.split()
    venv = str(installed["venv"])
    assert all(line.startswith(venv) for line in lines), lines  # the installed copy, not the clone
    for name in ("zenoh/router.json5", "systemd/antnav-robot.service"):
        assert (Path(lines[1]).parent / name).is_file()
    dry = subprocess.run([str(installed["antnav"]), "launch", "sim", "--dry-run"], capture_output=True, text=True,
                         cwd=tmp_path, env=installed["env"], timeout=120)
    assert dry.returncode == 0, dry.stderr
    assert json.loads(dry.stdout.splitlines()[0])[0].startswith(venv)  # the services run from the install too


def test_antnav_launch_sim_by_name_reaches_its_goal(installed, tmp_path):
    port = free_port()
    # (180 s of simulated time instead of the scenario's 60: a real-time run on a busy host is slower)
    launch = subprocess.Popen([str(installed["antnav"]), "launch", "sim", "--set", f"zenoh.router={endpoint(port)}",
                               "--set", "services.sim.params.time_limit_s=180",
                               "--table-period", "0", "--log-dir", str(tmp_path / "logs")],
                              cwd=tmp_path, env=installed["env"], stdin=subprocess.DEVNULL,
                              stdout=open(tmp_path / "launch.log", "wb"), stderr=subprocess.STDOUT)
    finished: list[dict] = []

    def on_event(payload: bytes) -> None:
        try:
            ev = Event.decode(payload)
        except MessageError:
            return
        if ev.kind == "run_finished":
            finished.append(dict(ev.data))

    try:
        with client_of_launcher(port, "sim", timeout=60) as net:
            net.subscribe("antnav/sim/event", on_event, with_key=False)
            assert wait_for(lambda: finished, timeout=600, period=0.5), (tmp_path / "launch.log").read_text()
    finally:
        stop(launch, timeout=30)
    assert finished[0]["reached"] is True and finished[0]["collisions"] == 0, finished[0]
    assert (tmp_path / "antnav-default.mcap").stat().st_size > 0  # the profile's recording, written here
