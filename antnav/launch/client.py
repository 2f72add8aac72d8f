"""How the one-shot tools (`antnav status`, `antnav goal`, `antnav drive`) reach a robot.

By default a tool is a Zenoh client of this host's launcher router on loopback (tcp/127.0.0.1:7447,
or the `zenoh.router` of `--profile`): on a laptop running the laptop's share that is the way to
the robot, over the launcher's TLS link. Without a launcher here, `--connect tls/ROBOT:7448` reaches
the robot's router directly, with this host's certificate from the profile's `zenoh.tls`
(`--as NAME` to use another name than `zenoh.tls.laptop`). `--config FILE` is a Zenoh JSON5 file
applied first. Every failure to connect is one line saying what to check (LinkError).
"""
from __future__ import annotations

import argparse
import os

from antnav.services.runtime.config import ConfigError, ServiceConfig
from antnav.services.runtime.transport import ZenohTransport

from .network import LinkError, check_reachable, client_settings, diagnose_tls, zenoh_conf
from .profile import DEFAULT_LAPTOP, DEFAULT_TLS_DIR, Profile, TlsNames, is_loopback, parse_profile

DEFAULT_ROUTER = "tcp/127.0.0.1:7447"


def add_client_args(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    g = parser.add_argument_group("reaching the robot")
    g.add_argument("--robot", default=os.environ.get("ANTNAV_ROBOT"),
                   help="robot name (default: the profile's, else the one robot in sight)")
    g.add_argument("--connect", default=None, metavar="ENDPOINT",
                   help=f"router to reach (default: this host's launcher, {DEFAULT_ROUTER}, or the profile's zenoh.router)")
    g.add_argument("--config", default=None, metavar="ZENOH_JSON5", help="a Zenoh configuration applied first")
    g.add_argument("--profile", default=None, help="a profile (file or shipped name): robot name, router, certificates")
    g.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a profile value")
    g.add_argument("--as", dest="tls_name", default=None, metavar="NAME",
                   help="this host's certificate name for a tls/ endpoint (default: the profile's zenoh.tls.laptop)")
    g.add_argument("--multicast", default="off", choices=("on", "off"), help=argparse.SUPPRESS)  # always off
    return parser


def client_profile(args) -> Profile | None:
    return parse_profile(args.profile, args.set) if args.profile else None


def _tls_names(profile: Profile | None) -> TlsNames:
    if profile is not None:
        return profile.tls
    return TlsNames(dir=DEFAULT_TLS_DIR, robot="robot", laptop=DEFAULT_LAPTOP)


def open_client(args, service: str) -> tuple[ZenohTransport, Profile | None, str]:
    """A client session as the flags say: (transport, profile or None, endpoint). LinkError or
    ConfigError when it cannot be opened, with the reason in one line."""
    import zenoh

    profile = client_profile(args)
    endpoint = args.connect or (profile.router if profile is not None else DEFAULT_ROUTER)
    tls = _tls_names(profile)
    name = args.tls_name or tls.laptop
    if args.config and not os.path.isfile(args.config):
        raise ConfigError(f"--config: no such file {args.config!r}")
    try:
        check_reachable(endpoint)
    except LinkError as exc:
        hint = ("is `antnav launch` running on this host? (without one here, reach the robot with "
                "--connect tls/ROBOT:7448 --profile PROFILE)" if is_loopback(endpoint) else
                "check the address, that the robot's launcher runs and that its zenoh.network listens there")
        raise LinkError(f"{exc}: {hint}") from None
    conf = zenoh_conf(client_settings(endpoint, tls, name), args.config)
    if not getattr(args, "json", False):  # Zenoh writes its RUST_LOG lines to stdout, where the JSON goes
        zenoh.try_init_log_from_env()
    try:
        session = zenoh.open(conf)
    except Exception:
        if endpoint.startswith("tls/"):
            reason = diagnose_tls(endpoint, tls, name) or "the TLS handshake failed"
        else:
            reason = "the router did not accept a plaintext session (is it a TLS endpoint? use tls/...)"
        raise LinkError(f"cannot open a session with {endpoint}: {reason}") from None
    cfg = ServiceConfig(service=service, robot=(args.robot or (profile.robot if profile else "antnav")),
                        mode="client", multicast=False)
    return ZenohTransport(cfg, session=session), profile, endpoint


def robot_in_sight(transport: ZenohTransport, args, profile: Profile | None, timeout_s: float = 1.0) -> str:
    """The robot to talk to: --robot, the profile's, or the only one whose services are in sight."""
    if args.robot:
        return args.robot
    if profile is not None:
        return profile.robot
    robots = sorted({key.split("/")[1] for key in transport.alive("antnav/*/alive/*", timeout_s=timeout_s)})
    if len(robots) == 1:
        return robots[0]
    if not robots:
        raise LinkError("no robot's services are in sight; name the robot with --robot R")
    raise LinkError(f"several robots are in sight ({', '.join(robots)}); choose one with --robot")


def health_of(transport: ZenohTransport, robot: str, service: str, timeout_s: float = 1.0):
    """The Health report of one service, or None when it does not answer."""
    from antnav.messages import Health, MessageError
    from antnav.messages.keys import status_key

    for _key, payload in transport.query(status_key(robot, service), timeout_s=timeout_s):
        try:
            return Health.decode(payload)
        except MessageError:
            continue
    return None


def received(transport: ZenohTransport, robot: str, service: str, topic: str) -> int | None:
    """How many `topic` messages `service` has received (None when it does not answer)."""
    h = health_of(transport, robot, service, timeout_s=0.5)
    return None if h is None else int(h.msgs_in.get(topic, 0))


def identity(args, profile: Profile | None, endpoint: str) -> str:
    """Who this host is to the robot's router: its certificate name on a tls/ endpoint, else its
    launcher's (the link from this host's router to the robot's)."""
    name = args.tls_name or _tls_names(profile).laptop
    if endpoint.startswith("tls/"):
        return f"certificate {name!r}"
    return f"its launcher's certificate (zenoh.tls.laptop of the laptop's profile, {name!r} by default)"


def denied_hint(topic: str, who: str) -> str:
    return (f"the robot's access control does not let this host send {topic}: a host may only if the "
            f"profile names its certificate in access.operators or access.planners (this host uses {who})")
