"""Every shipped profile and Zenoh configuration is valid, down to each service's parameters; profiles
are found by name, overridden from the command line, and refuse what would face the network."""
from __future__ import annotations

from pathlib import Path

import pytest
import zenoh

from antnav.launch import launcher
from antnav.launch.launcher import missing_ports, service_argv
from antnav.launch.network import check_secure
from antnav.launch.profile import apply_overrides, parse_profile, resolve_profile, shipped_dir, shipped_profiles
from antnav.launch.registry import SERVICES
from antnav.services.runtime.config import ConfigError, parse_service_args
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


def test_there_are_profiles_and_they_are_the_installed_ones():
    assert {"demo", "robot", "robot-ydlidar", "sim"} <= set(shipped_profiles())
    assert Path(shipped_dir()) == DEPLOY  # antnav.deploy is this folder (installed as package data)


def test_a_shipped_profile_is_found_by_name_and_a_path_still_works(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # nothing called "robot" here: the shipped one is meant
    assert resolve_profile("robot") == str(DEPLOY / "robot.yaml")
    assert resolve_profile("sim.yaml") == str(DEPLOY / "sim.yaml")
    mine = tmp_path / "mine.yaml"
    mine.write_text("robot: r2\nservices: {talker: {host: robot}}\n")
    assert parse_profile(str(mine)).robot == "r2"
    with pytest.raises(ConfigError, match="no profile 'robbot'.*demo, robot, robot-ydlidar, sim"):
        resolve_profile("robbot")


def test_set_overrides_a_value_that_the_services_then_read(tmp_path):
    sets = ["services.lidar.params.port=/dev/ttyUSB1", "robot=bot2", "zenoh.tls.dir=certs",
            "services.planner.params.follower.v_max=0.15"]
    profile = parse_profile("robot", sets)
    assert profile.robot == "bot2" and profile.tls.dir == str(Path.cwd() / "certs")  # a --set path: from here
    assert profile.entry("lidar").params["port"] == "/dev/ttyUSB1"
    run = launcher.Launcher(profile, "robot", str(tmp_path), out=open("/dev/null", "w"), table_period_s=0)
    argv = run.children[0].argv
    assert argv[argv.index("--profile") + 1] == str(tmp_path / "profile.yaml")
    cfg, _ = parse_service_args("lidar", argv[argv.index("lidar") + 1:])
    assert cfg.params["port"] == "/dev/ttyUSB1" and cfg.robot == "bot2"
    planner, _ = parse_service_args("planner", ["--profile", str(tmp_path / "profile.yaml")])
    assert planner.params["follower"]["v_max"] == 0.15


@pytest.mark.parametrize("text, needle", [("services.lidar", "expected KEY=VALUE"),
                                          ("robot.name=x", "robot is not a mapping"),
                                          ("services..params=1", "dotted path")])
def test_a_bad_override_names_the_problem(text, needle):
    with pytest.raises(ConfigError, match=needle):
        apply_overrides({"robot": "bot1", "services": {}}, [text])


def test_services_and_the_router_stay_on_loopback():
    with pytest.raises(ConfigError, match="faces the network"):
        parse_profile("robot", ["zenoh.router=tcp/0.0.0.0:7447"])
    with pytest.raises(ConfigError, match="faces the network"):
        parse_profile("robot", ["zenoh.listen=tcp/192.168.1.5:0"])
    for path in PROFILES:
        profile = parse_profile(str(path))
        for entry in profile.services:
            argv = service_argv(profile, entry)
            assert "127.0.0.1" in argv[argv.index("--listen") + 1]
            assert argv[argv.index("--multicast") + 1] == "off" and "--config" not in argv


def test_a_plaintext_network_endpoint_must_be_chosen_explicitly(tmp_path):
    plain = parse_profile("robot", ["zenoh.network=tcp/0.0.0.0:7448"])
    with pytest.raises(ConfigError, match="plaintext.*--insecure"):
        check_secure(plain, "robot", insecure=False)
    check_secure(plain, "robot", insecure=True)
    tls = parse_profile("robot", [f"zenoh.tls.dir={tmp_path}"])
    with pytest.raises(ConfigError, match=f"{tmp_path}/ca.pem does not exist.*antnav certs init"):
        check_secure(tls, "laptop", insecure=False)


def test_access_defaults_name_the_laptop_when_it_plans():
    robot = parse_profile("robot")
    assert robot.access.operators == ("laptop",) and robot.access.planners == ("laptop",)
    everything_on_the_robot = parse_profile("robot-ydlidar")
    assert everything_on_the_robot.access.planners == ()
    with pytest.raises(ConfigError, match="unknown key.*drivers"):
        parse_profile("robot", ["access.drivers=[x]"])


def test_a_missing_serial_port_is_one_line_naming_it(tmp_path):
    profile = parse_profile("robot", ["services.lidar.params.port=/dev/antnav-no-such-port"])
    problems = missing_ports(profile, "robot")
    assert any("services.lidar.params.port: /dev/antnav-no-such-port does not exist" in p for p in problems)
    assert missing_ports(profile, "laptop") == []  # the laptop opens no port
    emulated = {"robot": "e", "services": {
        "sim": {"host": "robot", "params": {"emulate_devices": True, "device_dir": str(tmp_path / "dev")}},
        "lidar": {"host": "robot", "params": {"backend": "rplidar", "port": str(tmp_path / "dev" / "rplidar")}}}}
    path = tmp_path / "e.yaml"
    path.write_text(__import__("yaml").safe_dump(emulated))
    assert missing_ports(parse_profile(str(path)), "robot") == []  # the simulator makes it when it starts


def test_launch_refuses_with_one_line_and_no_traceback(capsys, tmp_path):
    code = launcher.main(["robot", "--host", "robot", "--set", f"zenoh.tls.dir={tmp_path}"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("antnav launch: zenoh.tls:")
    code = launcher.main(["robot", "--host", "robot", "--insecure", "--set", "services.motor.params.port=/dev/nope0"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "does not exist" in err[0]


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


def test_systemd_unit_runs_the_robots_share_unprivileged_and_restarts_it():
    unit = (DEPLOY / "systemd" / "antnav-robot.service").read_text()
    keys = dict(line.split("=", 1) for line in unit.splitlines() if "=" in line and not line.startswith("#"))
    assert "antnav launch robot --host robot" in keys["ExecStart"] and keys["KillSignal"] == "SIGTERM"
    assert keys["User"] not in ("", "root") and keys["Restart"] == "on-failure"
    assert keys["NoNewPrivileges"] == "yes" and "dialout" in keys["SupplementaryGroups"]


class _Exited:
    """A child process that has already ended (what the launcher's supervision sees of a crash)."""

    def __init__(self, code: int = -9):
        self.returncode = code

    def poll(self):
        return self.returncode


class _Running:
    returncode = None

    def poll(self):
        return None


def test_a_dead_service_is_restarted_at_once_and_only_a_crash_loop_backs_off(tmp_path, monkeypatch):
    path = tmp_path / "p.yaml"
    path.write_text("robot: r\nzenoh: {router: tcp/127.0.0.1:7447, listen: tcp/127.0.0.1:0, multicast: false}\n"
                    "restart: {enabled: true, backoff_s: 5.0, max_backoff_s: 20.0, max_restarts: 4, stable_s: 60.0}\n"
                    "services:\n  talker: {host: robot}\n")
    run = launcher.Launcher(parse_profile(str(path)), "all", str(tmp_path), out=open(tmp_path / "out", "w"))
    spawned = []

    def spawn(child):  # no process: a start is noted, and the child runs until the test ends it
        spawned.append(launcher.time.monotonic())
        child.proc = _Running()
        child.started = spawned[-1]

    monkeypatch.setattr(run, "_spawn", spawn)
    child = run.children[0]
    run._supervise()
    assert len(spawned) == 1
    # the first death: restarted in the same look, no backoff
    child.proc = _Exited()
    run._supervise()
    assert len(spawned) == 2 and child.restarts == 1
    # dead again within stable_s of that start: it waits backoff_s, then twice that
    child.proc = _Exited()
    run._supervise()
    assert len(spawned) == 2 and child.proc is None and child.next_start - spawned[-1] >= 5.0
    child.next_start = 0.0  # (its time has come)
    run._supervise()
    assert len(spawned) == 3
    child.proc = _Exited()
    run._supervise()
    assert child.proc is None and child.next_start - spawned[-1] >= 10.0
    # a run longer than stable_s resets it: the next death is restarted at once again
    child.next_start = 0.0
    run._supervise()
    child.started -= 61.0
    child.proc = _Exited()
    run._supervise()
    assert len(spawned) == 5
    # nothing is started once the launcher stops
    run._stop.set()
    child.proc = _Exited()
    child.started -= 61.0
    run._supervise()
    assert len(spawned) == 5 and not child.gave_up
    # after max_restarts it is given up
    run._stop.clear()
    run._supervise()
    assert child.gave_up and len(spawned) == 5
