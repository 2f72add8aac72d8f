"""The Zenoh set-up of a profile: the launcher's router, the tools' client sessions, the access control.

Secure by default (DESIGN.md, deployment): every service of a host listens on loopback and connects
to its launcher's router on loopback; on the robot, that router is the one endpoint facing the
network (`zenoh.network`, TLS with mutual authentication), and its access-control policy lets only
the hosts the profile names as operators or planners publish anything (goal and cmd_vel included),
viewers watch, and everyone else nothing; every rule is confined to `antnav/<robot>/**`, so robots
whose routers are linked see none of each other's traffic. A laptop's launcher runs a router on
loopback too, linked to the robot's over TLS with the laptop's certificate, so its services keep
their loopback links when the Wi-Fi drops and the one router-to-router link reconnects by itself.

`--insecure` turns the network endpoints into plaintext TCP without access control (a trusted LAN);
the launcher and `antnav status` say so.
"""
from __future__ import annotations

import errno
import json
import os
import socket
import ssl
from typing import Any

from antnav.services.runtime.config import ConfigError

from .profile import Access, Profile, TlsNames, endpoint_parts

# Every message kind the access control knows (zenoh 1.x).
MESSAGES = ["put", "delete", "declare_subscriber", "query", "reply", "declare_queryable", "liveliness_token",
            "declare_liveliness_subscriber", "liveliness_query"]
# A viewer asks (subscribes, queries) and is answered; it declares nothing the robot would act on.
VIEWER_IN = ["declare_subscriber", "query", "declare_liveliness_subscriber", "liveliness_query"]
VIEWER_OUT = ["put", "delete", "reply", "liveliness_token", "declare_queryable"]
# The wildcard selectors of `antnav status --all-robots` and of finding the robot in sight.
DISCOVERY = ["antnav/*/alive/*", "antnav/*/status/*"]
# A laptop's router reconnects quickly once the link is back (Zenoh's default backs off to 4 s).
RECONNECT = {"period_init_ms": 250, "period_max_ms": 1000, "period_increase_factor": 2}
# What a router sends on drops when its queue is full, whatever the publisher asked for. Services
# publish with congestion control "block", so that a busy host holds a publisher back rather than
# lose a message for a local subscriber (they reach each other directly, peer to peer, not through
# the router). A router only forwards to other hosts and to tools; there "block" would pass a cut
# or slow link back onto this host: the router's queue towards the lost host fills, the router
# stops reading from the services, and their publishers block, the motor's deadline loop among
# them, until the link is declared lost. With "drop" a cut link loses what it cannot carry and
# nothing on this host waits for it.
ROUTER_QOS = [{"id": "router-egress-drops", "messages": ["put", "delete", "query"], "flows": ["egress"],
               "overwrite": {"congestion_control": "drop"}}]


class LinkError(RuntimeError):
    """A network set-up that does not work; the message is one line saying what to check."""


def plaintext(ep: str) -> str:
    """The same endpoint over plain TCP (what --insecure uses)."""
    proto, _sep, rest = ep.partition("/")
    return f"tcp/{rest}" if proto == "tls" else ep


def access_control(robot: str, access: Access) -> dict:
    """The robot router's policy: loopback links may do anything; operators and planners anything on
    antnav/<robot>/**; viewers may subscribe and query there; both may ask which robots are there
    (queries on antnav/*/alive/* and antnav/*/status/*, answered with this robot's keys only); every
    other host nothing."""
    own = [f"antnav/{robot}/**"]
    rules = [{"id": "local", "messages": MESSAGES, "flows": ["ingress", "egress"], "permission": "allow",
              "key_exprs": ["**"]}]
    subjects = [{"id": "loopback", "interfaces": ["lo"], "link_protocols": ["tcp"]}]
    policies = [{"rules": ["local"], "subjects": ["loopback"]}]
    if access.commanders:
        rules.append({"id": "command", "messages": MESSAGES, "flows": ["ingress", "egress"], "permission": "allow",
                      "key_exprs": own})
        subjects.append({"id": "commanders", "cert_common_names": list(access.commanders)})
        policies.append({"rules": ["command"], "subjects": ["commanders"]})
    viewers = [v for v in access.viewers if v not in access.commanders]
    if access.commanders or viewers:
        # `antnav status` and the tools look for robots with antnav/*/...: such a query may come in (the
        # answers that go back are this robot's own keys, allowed above or below)
        rules.append({"id": "discover", "messages": ["query", "liveliness_query"], "flows": ["ingress"],
                      "permission": "allow", "key_exprs": DISCOVERY})
        subjects.append({"id": "known", "cert_common_names": list(dict.fromkeys(access.commanders + tuple(viewers)))})
        policies.append({"rules": ["discover"], "subjects": ["known"]})
    if viewers:
        rules += [{"id": "watch-in", "messages": VIEWER_IN, "flows": ["ingress"], "permission": "allow",
                   "key_exprs": own},
                  {"id": "watch-out", "messages": VIEWER_OUT, "flows": ["egress"], "permission": "allow",
                   "key_exprs": own}]
        subjects.append({"id": "viewers", "cert_common_names": viewers})
        policies.append({"rules": ["watch-in", "watch-out"], "subjects": ["viewers"]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}


def tls_settings(tls: TlsNames, name: str, listen: bool) -> dict[str, Any]:
    """TLS with mutual authentication as host `name`: its certificate and key, the CA that signs everyone."""
    out = {"transport/link/tls/root_ca_certificate": tls.ca, "transport/link/tls/enable_mtls": True,
           "transport/link/tls/verify_name_on_connect": True,
           "transport/link/tls/connect_certificate": tls.cert(name),
           "transport/link/tls/connect_private_key": tls.key(name)}
    if listen:
        out["transport/link/tls/listen_certificate"] = tls.cert(name)
        out["transport/link/tls/listen_private_key"] = tls.key(name)
    return out


def check_tls_files(tls: TlsNames, name: str) -> None:
    """Every file host `name` needs is there (ConfigError naming the missing one and how to make it)."""
    for path in (tls.ca, tls.cert(name), tls.key(name)):
        if not os.path.isfile(path):
            raise ConfigError(f"zenoh.tls: {path} does not exist: make the certificates with `antnav certs init DIR "
                              f"--robot {tls.robot} --laptop {tls.laptop}` and copy them there, or point "
                              f"zenoh.tls.dir at them (--set zenoh.tls.dir=DIR)")


def router_settings(profile: Profile, host: str, insecure: bool = False) -> dict[str, Any]:
    """The Zenoh keys of the launcher's router on `host` (robot, laptop or all), as JSON values."""
    listen = [profile.router]
    connect: list[str] = []
    if host in ("robot", "all") and profile.network:
        listen.append(plaintext(profile.network) if insecure else profile.network)
    if host in ("robot", "all"):
        connect += [plaintext(ep) if insecure else ep for ep in profile.connect]
    elif profile.robot_endpoint:
        connect.append(plaintext(profile.robot_endpoint) if insecure else profile.robot_endpoint)
    out: dict[str, Any] = {"mode": "router", "listen/endpoints": listen, "connect/endpoints": connect,
                           "scouting/multicast/enabled": bool(profile.multicast and insecure),
                           "transport/shared_memory/enabled": False, "qos/network": ROUTER_QOS}
    if connect:
        out["connect/retry"] = RECONNECT
    if any(ep.startswith("tls/") for ep in listen + connect):
        name = profile.tls.name("robot" if host in ("robot", "all") else "laptop")
        out.update(tls_settings(profile.tls, name, listen=any(ep.startswith("tls/") for ep in listen)))
    if host in ("robot", "all") and profile.network and not insecure:
        out["access_control"] = access_control(profile.robot, profile.access)
    return out


def check_secure(profile: Profile, host: str, insecure: bool) -> None:
    """A plaintext endpoint facing the network needs --insecure; TLS needs its certificate files."""
    facing = []
    if host in ("robot", "all"):
        facing += [("zenoh.network", profile.network)] + [("zenoh.connect", ep) for ep in profile.connect]
    if host == "laptop":
        facing.append(("zenoh.robot_endpoint", profile.robot_endpoint))
    for where, ep in facing:
        if ep is None:
            continue
        if ep.startswith("tcp/") and not insecure:
            raise ConfigError(f"{where}: {ep!r} is plaintext: anyone on the network could drive the robot; use "
                              f"tls/... (certificates: antnav certs init) or choose it explicitly with --insecure")
        if ep.startswith("tls/") and not insecure:
            check_tls_files(profile.tls, profile.tls.name("robot" if host in ("robot", "all") else "laptop"))


def zenoh_conf(settings: dict[str, Any], base: str | None = None):
    """A zenoh.Config: the base JSON5 file (if any), then each setting; a key Zenoh refuses is a ConfigError."""
    import zenoh

    conf = zenoh.Config.from_file(base) if base else zenoh.Config()
    for key, value in settings.items():
        try:
            conf.insert_json5(key, json.dumps(value))
        except Exception as exc:
            raise ConfigError(f"zenoh: {key}: {exc}") from None
    return conf


def client_settings(endpoint: str, tls: TlsNames | None, name: str | None) -> dict[str, Any]:
    """A tool's session: a client of one router (open() then fails at once when it cannot reach it)."""
    out: dict[str, Any] = {"mode": "client", "connect/endpoints": [endpoint], "scouting/multicast/enabled": False,
                           "transport/shared_memory/enabled": False}
    if endpoint.startswith("tls/") and tls is not None:
        out.update(tls_settings(tls, name or tls.laptop, listen=False))
    return out


# --------------------------------------------------------------------------- diagnosis
def _address(endpoint: str) -> tuple[str, str, int]:
    try:
        proto, host, port = endpoint_parts(endpoint, "endpoint")
    except ConfigError as exc:
        raise LinkError(str(exc)) from None
    return proto, host.strip("[]"), port


def check_reachable(endpoint: str, timeout_s: float = 3.0) -> None:
    """A TCP connection to the endpoint's address, or LinkError saying why there is none."""
    _proto, host, port = _address(endpoint)
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            return
    except socket.timeout:
        why = f"no answer within {timeout_s:.0f} s"
    except socket.gaierror as exc:
        why = f"the name {host!r} does not resolve ({exc.strerror})"
    except OSError as exc:
        why = {errno.ECONNREFUSED: "connection refused: nothing listens there",
               errno.ENETUNREACH: "network unreachable", errno.EHOSTUNREACH: "host unreachable"}.get(
            exc.errno, exc.strerror or str(exc))
    raise LinkError(f"no router reachable at {endpoint} ({why})")


def diagnose_tls(endpoint: str, tls: TlsNames, name: str, timeout_s: float = 3.0) -> str | None:
    """Why a TLS session to `endpoint` as host `name` fails, in one phrase (None if the handshake works)."""
    _proto, host, port = _address(endpoint)
    for path in (tls.ca, tls.cert(name), tls.key(name)):
        if not os.path.isfile(path):
            return f"{path} does not exist (antnav certs init, then copy the host's files there)"
    ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
    try:
        ctx.load_verify_locations(tls.ca)
        ctx.load_cert_chain(tls.cert(name), tls.key(name))
    except (ssl.SSLError, OSError) as exc:
        return f"this host's certificate files cannot be used ({exc})"
    try:
        with socket.create_connection((host, port), timeout=timeout_s) as raw:
            with ctx.wrap_socket(raw, server_hostname=host) as s:
                s.settimeout(0.5)
                try:
                    s.recv(1)  # the router speaks only after the client: an alert here is a refusal
                except socket.timeout:
                    return None
    except ssl.SSLCertVerificationError as exc:
        return f"the router's certificate does not verify against {tls.ca} ({exc.verify_message})"
    except ssl.SSLError as exc:
        reason = (exc.reason or str(exc)).lower().replace("_", " ")
        return f"the router refused this host's certificate {tls.cert(name)} ({reason})"
    except OSError as exc:
        return f"no TLS answer ({exc.strerror or exc})"
    return None
