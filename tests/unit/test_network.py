"""The Zenoh set-up a profile makes (router, tools, access control), the certificates, and the status view."""
from __future__ import annotations

import os
import stat

import pytest
from cryptography import x509
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from antnav.launch import certs
from antnav.launch.network import access_control, client_settings, plaintext, router_settings, zenoh_conf
from antnav.launch.profile import Access, parse_profile
from antnav.launch.status import delivery_problems, render
from antnav.messages import Health


def subjects_of(acl: dict, rule: str) -> list[dict]:
    ids = {s for p in acl["policies"] if rule in p["rules"] for s in p["subjects"]}
    return [s for s in acl["subjects"] if s["id"] in ids]


def test_the_policy_confines_every_network_host_to_its_robot():
    acl = access_control("bot1", Access(operators=("laptop",), planners=("laptop", "nuc"), viewers=("tablet",)))
    assert acl["enabled"] and acl["default_permission"] == "deny"
    rules = {r["id"]: r for r in acl["rules"]}
    # anything goes only on loopback TCP links: this host's services and tools
    assert subjects_of(acl, "local") == [{"id": "loopback", "interfaces": ["lo"], "link_protocols": ["tcp"]}]
    # operators and planners may publish (cmd_vel, goal), only under antnav/bot1/
    command = subjects_of(acl, "command")
    assert command == [{"id": "commanders", "cert_common_names": ["laptop", "nuc"]}]
    assert rules["command"]["key_exprs"] == ["antnav/bot1/**"] and "put" in rules["command"]["messages"]
    # viewers subscribe and query; they are answered, but may put nothing nor see the subscribers to put to
    assert subjects_of(acl, "watch-in") == [{"id": "viewers", "cert_common_names": ["tablet"]}]
    assert "put" not in rules["watch-in"]["messages"] and rules["watch-in"]["flows"] == ["ingress"]
    assert "declare_subscriber" not in rules["watch-out"]["messages"] and rules["watch-out"]["flows"] == ["egress"]
    # both may look for robots with a wildcard query; the answers are this robot's keys, under the rules above
    assert subjects_of(acl, "discover") == [{"id": "known", "cert_common_names": ["laptop", "nuc", "tablet"]}]
    assert rules["discover"]["messages"] == ["query", "liveliness_query"] and rules["discover"]["flows"] == ["ingress"]
    assert rules["discover"]["key_exprs"] == ["antnav/*/alive/*", "antnav/*/status/*"]
    assert all(r["key_exprs"] == ["antnav/bot1/**"] for r in acl["rules"] if r["id"] not in ("local", "discover"))
    zenoh_conf({"access_control": acl})  # Zenoh knows every key


def test_a_viewer_who_is_also_an_operator_is_an_operator():
    acl = access_control("bot1", Access(operators=("laptop",), viewers=("laptop",)))
    assert "watch-in" not in {r["id"] for r in acl["rules"]}


def test_the_robots_router_faces_the_network_with_tls_and_the_policy(tmp_path):
    profile = parse_profile("robot", [f"zenoh.tls.dir={tmp_path}"])
    s = router_settings(profile, "robot")
    assert s["mode"] == "router" and s["listen/endpoints"] == ["tcp/127.0.0.1:7447", "tls/0.0.0.0:7448"]
    assert s["transport/link/tls/enable_mtls"] is True and s["transport/link/tls/verify_name_on_connect"] is True
    assert s["transport/link/tls/listen_certificate"] == str(tmp_path / "bot1.pem")
    assert s["transport/link/tls/root_ca_certificate"] == str(tmp_path / "ca.pem")
    assert s["access_control"] == access_control("bot1", profile.access)
    assert s["scouting/multicast/enabled"] is False
    zenoh_conf(s)


def test_the_laptops_router_links_to_the_robot_with_its_own_certificate(tmp_path):
    profile = parse_profile("robot", [f"zenoh.tls.dir={tmp_path}", "zenoh.tls.laptop=pc7"])
    s = router_settings(profile, "laptop")
    assert s["listen/endpoints"] == ["tcp/127.0.0.1:7447"] and s["connect/endpoints"] == ["tls/bot1.local:7448"]
    assert s["transport/link/tls/connect_certificate"] == str(tmp_path / "pc7.pem")
    assert "access_control" not in s and "transport/link/tls/listen_certificate" not in s
    assert s["connect/retry"]["period_max_ms"] <= 1000  # back quickly once the link returns
    zenoh_conf(s)


def test_insecure_is_plaintext_without_policy():
    profile = parse_profile("robot")
    robot, laptop = router_settings(profile, "robot", insecure=True), router_settings(profile, "laptop", insecure=True)
    assert robot["listen/endpoints"][1] == "tcp/0.0.0.0:7448" and "access_control" not in robot
    assert laptop["connect/endpoints"] == ["tcp/bot1.local:7448"]
    assert not any(k.startswith("transport/link/tls") for k in list(robot) + list(laptop))
    assert plaintext("tls/h:1") == "tcp/h:1" and plaintext("tcp/h:1") == "tcp/h:1"


def test_a_loopback_profile_faces_nothing():
    s = router_settings(parse_profile("sim"), "all")
    assert s["listen/endpoints"] == ["tcp/127.0.0.1:7447"] and "access_control" not in s


def test_a_tool_on_a_tls_endpoint_presents_the_hosts_certificate(tmp_path):
    tls = parse_profile("robot", [f"zenoh.tls.dir={tmp_path}"]).tls
    s = client_settings("tls/10.0.0.1:7448", tls, "visitor")
    assert s["mode"] == "client" and s["transport/link/tls/connect_private_key"] == str(tmp_path / "visitor-key.pem")
    assert not any(k.startswith("transport/link/tls") for k in client_settings("tcp/127.0.0.1:7447", tls, None))
    zenoh_conf(s)


def test_a_zenoh_key_zenoh_refuses_is_a_config_error():
    with pytest.raises(Exception, match="zenoh: transport/link/tls/no_such_key"):
        zenoh_conf({"transport/link/tls/no_such_key": 1})


# --------------------------------------------------------------------------- certificates
def test_certs_init_makes_a_ca_and_a_certificate_per_host_that_it_signed(tmp_path):
    d = str(tmp_path / "tls")
    certs.init(d, "bot1", ("laptop", "pc2"), ("192.168.1.20", "bot1.lan"))
    ca = x509.load_pem_x509_certificate(open(certs.ca_file(d), "rb").read())
    assert ca.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    for name in ("bot1", "laptop", "pc2"):
        files = certs.host_files(d, name)
        cert = x509.load_pem_x509_certificate(open(files.cert, "rb").read())
        assert cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value == name
        ca.public_key().verify(cert.signature, cert.tbs_certificate_bytes, ec.ECDSA(cert.signature_hash_algorithm))
        eku = cert.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value
        assert {ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH} <= set(eku)
        assert stat.S_IMODE(os.stat(files.key).st_mode) == 0o600
    san = x509.load_pem_x509_certificate(open(certs.host_files(d, "bot1").cert, "rb").read()) \
        .extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert set(san.get_values_for_type(x509.DNSName)) == {"bot1", "bot1.local", "bot1.lan"}
    assert [str(a) for a in san.get_values_for_type(x509.IPAddress)] == ["192.168.1.20"]
    # a second run adds a host with the same CA
    before = open(certs.ca_file(d), "rb").read()
    certs.init(d, "bot2", ())
    assert open(certs.ca_file(d), "rb").read() == before
    new = x509.load_pem_x509_certificate(open(certs.host_files(d, "bot2").cert, "rb").read())
    ca.public_key().verify(new.signature, new.tbs_certificate_bytes, ec.ECDSA(new.signature_hash_algorithm))


def test_certs_refuse_bad_names_and_say_where_files_go(tmp_path, capsys):
    with pytest.raises(certs.CertError, match="host name"):
        certs.init(str(tmp_path), "bot 1", ())
    with pytest.raises(certs.CertError, match="its own name"):
        certs.init(str(tmp_path), "bot", ("bot",))
    assert certs.main(["init", str(tmp_path / "t"), "--robot", "bot9", "--laptop", "me"]) == 0
    out = capsys.readouterr().out
    assert "to the robot (bot9)" in out and "bot9-key.pem" in out and "to the laptop 'me'" in out
    assert "ca-key.pem off the robot" in out
    assert certs.main(["init", str(tmp_path / "u"), "--robot", "no/slash"]) == 2
    assert capsys.readouterr().err.startswith("antnav certs: host name")


# --------------------------------------------------------------------------- status view
def health(service, msgs_in=None, msgs_out=None, uptime=10.0, extra=None, robot="bot1"):
    return Health(stamp=1, service=service, robot=robot, pid=100, uptime_s=uptime, msgs_in=msgs_in or {},
                  msgs_out=msgs_out or {}, decode_errors=0, stale_drops=0, last_proc_ms=0.1, extra=extra or {})


def test_a_topic_sent_and_never_received_is_a_problem_naming_both_ends():
    motor = health("motor", msgs_in={"cmd_vel": 0, "sim/wheel_ticks": 40})
    planner = health("planner", msgs_in={"grid": 30}, msgs_out={"cmd_vel": 30, "path": 30})
    problems = delivery_problems([motor, planner])
    assert len(problems) == 1
    assert problems[0].startswith("cmd_vel to motor: planner sent 30, motor on robot bot1 received none")
    assert "access control" in problems[0]
    assert delivery_problems([health("motor", msgs_in={"cmd_vel": 5}), planner]) == []
    assert delivery_problems([health("motor", msgs_in={"cmd_vel": 0}, uptime=1.0), planner]) == []  # just started
    assert delivery_problems([motor, planner], senders={"recorder"}) == []  # not one of the asker's


def test_status_shows_host_restarts_rates_last_error_and_the_link():
    rows = [{"robot": "bot1", "service": "motor",
             "health": health("motor", {"cmd_vel": 20}, extra={"in_hz.cmd_vel": 9.8, "last_error": "port lost",
                                                              "last_error_age_s": 3.0, "handler_errors": 0})},
            {"robot": "bot1", "service": "lidar", "health": None}]
    launch = health("launch-robot", extra={"host": "robot", "hostname": "pi", "insecure": True,
                                           "link": "PLAINTEXT network endpoint tcp/0.0.0.0:7448 (--insecure)",
                                           "state.motor": "running", "restarts.motor": 2, "host.motor": "robot",
                                           "state.odometry": "restarting", "restarts.odometry": 5,
                                           "exit.odometry": 1, "host.odometry": "robot"})
    text = render(rows, [launch], elapsed_s=0.034)
    motor = next(line for line in text.splitlines() if line.split()[:2] == ["bot1", "motor"])
    assert "robot" in motor and " 2 " in motor and "cmd_vel:9.8" in motor and "port lost (3.0 s ago)" in motor
    assert "no answer" in next(line for line in text.splitlines() if "lidar" in line)
    assert "WARNING: robot bot1, launch-robot on pi: PLAINTEXT" in text
    assert "odometry: not alive (restarting, last exit 1)" in text
    assert text.splitlines()[-1] == "answered in 34 ms"

