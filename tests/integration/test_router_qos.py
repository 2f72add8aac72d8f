"""A host's router never passes a stalled or cut remote back onto the host's own services.

Services publish with congestion control "block" (a busy host holds a publisher back rather than
lose a local message); the launcher's router overwrites what it forwards to "drop" (ROUTER_QOS in
antnav/launch/network.py). Here a remote that stops reading (a subscriber whose callback never
returns: its socket fills as a cut Wi-Fi link's would) hangs off the router, and a service on the
host publishes a stream far larger than every buffer on the way: the publisher must get through it,
and a local subscriber must still get every message. The router's own give-up time
(`wait_before_close`, 5 s by default) is set to an hour, so a router that blocked would hang the
publisher past the test's deadline instead of freeing it after 5 s.
"""
from __future__ import annotations

import json
import threading

import pytest

from antnav.launch.network import router_settings, zenoh_conf
from antnav.launch.profile import parse_profile
from antnav.services.runtime.config import ServiceConfig
from antnav.services.runtime.transport import ZenohTransport
from tests.netutil import endpoint, free_port, wait_for

KEY = "antnav/test/scan"
MESSAGES = 1000
PAYLOAD = bytes(64 * 1024)  # 64 MB in all: far more than the sockets and the router's queues hold


@pytest.fixture
def router_port():
    import zenoh

    port = free_port()
    settings = router_settings(parse_profile("sim", [f"zenoh.router={endpoint(port)}"]), "all")
    settings["transport/link/tx/queue/congestion_control/block/wait_before_close"] = 3_600_000_000  # us: an hour
    session = zenoh.open(zenoh_conf(settings))
    try:
        yield port
    finally:
        session.close()


def stalled_remote(port: int, release: threading.Event):
    """A client of the router whose subscriber blocks its session's reading until `release` is set."""
    import zenoh

    conf = zenoh.Config()
    for key, value in (("mode", "client"), ("connect/endpoints", [endpoint(port)]),
                       ("scouting/multicast/enabled", False), ("transport/shared_memory/enabled", False)):
        conf.insert_json5(key, json.dumps(value))
    session = zenoh.open(conf)
    session.declare_subscriber(KEY, lambda _sample: release.wait())
    return session


def peer(port: int, name: str) -> ZenohTransport:
    """A service's session: a peer of the host's router, listening on loopback (as the launcher starts one)."""
    return ZenohTransport(ServiceConfig(service=name, robot="test", connect=(endpoint(port),),
                                        listen=("tcp/127.0.0.1:0",), multicast=False))


def test_a_stalled_remote_does_not_hold_back_a_service_on_the_host(router_port):
    release = threading.Event()
    remote = stalled_remote(router_port, release)
    got: list[int] = []
    done = threading.Event()
    try:
        with peer(router_port, "listener") as listener, peer(router_port, "talker") as talker:
            listener.subscribe(KEY, lambda payload: got.append(len(payload)), with_key=False)
            assert talker.wait_matched(KEY, timeout_s=30)
            # both subscribers (the local peer and the remote behind the router) are matched
            assert wait_for(lambda: len(list(talker.session.info.peers_zid())) >= 1, 30)

            def publish():
                for _ in range(MESSAGES):
                    talker.publish(KEY, PAYLOAD)
                done.set()

            threading.Thread(target=publish, daemon=True).start()
            assert done.wait(timeout=180), "the publisher is held back by the stalled remote"
            assert wait_for(lambda: len(got) >= MESSAGES, 60), f"the local subscriber got {len(got)} of {MESSAGES}"
            assert got == [len(PAYLOAD)] * MESSAGES  # the local subscriber lost nothing
    finally:
        release.set()
        remote.close()

