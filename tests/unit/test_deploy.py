"""Every shipped profile and Zenoh configuration is valid, down to each service's parameters."""
from __future__ import annotations

from pathlib import Path

import pytest
import zenoh

from antnav.launch.launcher import service_argv
from antnav.launch.profile import parse_profile
from antnav.launch.registry import SERVICES
from antnav.services.runtime.config import ConfigError
from antnav.services.runtime.params import build_params

DEPLOY = Path(__file__).resolve().parents[2] / "deploy"
PROFILES = sorted(DEPLOY.glob("*.yaml"))


def check_params(name: str, params: dict) -> None:
    """Build the service's frozen parameters exactly as its setup() does (raises ConfigError)."""
    if name == "perception":
        from antnav.services.perception.service import stage_from_params
        stage_from_params(params)
    elif name == "subgoal":
        from antnav.services.subgoal.service import stage_from_params
        stage_from_params(params)
    elif name == "planner":
        from antnav.services.planner.service import stage_from_params
        stage_from_params(params)
    elif name == "odometry":
        from antnav.services.odometry.service import stage_from_params
        stage_from_params(params)
    elif name == "motor":
        from antnav.services.motor.service import MotorParams
        build_params(MotorParams, params, name)
    elif name == "lidar":
        from antnav.services.lidar.service import LidarServiceParams
        build_params(LidarServiceParams, params, name)
    elif name == "sim":
        from antnav.services.sim.scenario import load_scenario
        from antnav.services.sim.service import SimParams
        load_scenario(build_params(SimParams, params, name).scenario)
    elif name == "recorder":
        assert params.get("path")


def test_there_are_profiles():
    assert {"demo.yaml", "robot-rplidar.yaml", "sim-default.yaml"} <= {p.name for p in PROFILES}


@pytest.mark.parametrize("path", PROFILES, ids=lambda p: p.name)
def test_profile_is_valid(path):
    profile = parse_profile(str(path))
    assert profile.services
    for entry in profile.services:
        assert entry.name in SERVICES
        check_params(entry.name, entry.params)
        argv = service_argv(profile, entry)
        assert argv[argv.index("--robot") + 1] == profile.robot


def test_a_typo_in_a_parameter_is_caught():
    with pytest.raises(ConfigError, match="resolutoin"):
        check_params("perception", {"resolutoin": 0.1})
    with pytest.raises(ConfigError, match="antz"):
        check_params("planner", {"planner": "improved_aco", "planner_params": {"antz": 3}})


@pytest.mark.parametrize("path", sorted((DEPLOY / "zenoh").glob("*.json5")), ids=lambda p: p.name)
def test_zenoh_configuration_loads(path):
    zenoh.Config.from_file(str(path))  # zenoh refuses unknown keys: a typo fails here


def test_systemd_unit_runs_the_launcher():
    unit = (DEPLOY / "systemd" / "antnav-robot.service").read_text()
    assert "ExecStart=" in unit and "antnav launch" in unit and "KillSignal=SIGTERM" in unit
