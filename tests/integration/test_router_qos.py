"""A host's router never passes a stalled or cut remote back onto the host's own services.

Services publish with congestion control "block" (a busy host holds a publisher back rather than
lose a local message); the launcher's router overwrites what it forwards to "drop" (ROUTER_QOS in
antnav/launch/network.py). Here a remote that stops reading (a subscriber whose callback never
returns: its socket fills as a cut Wi-Fi link's would) hangs off the router, and a service on the
host publishes a stream far larger than every buffer on the way: the publisher must get through it,
and a local subscriber must still get every message. The give-up time of the router and of the
publishing service (`wait_before_close`, 5 s by default) is set to an hour, so a router that blocked would hang the
publisher past the test's deadline instead of freeing it after 5 s.
"""
from __future__ import annotations

import json
import subprocess
import sys
import threading

import pytest

from antnav.launch.network import router_settings, zenoh_conf
from antnav.launch.profile import parse_profile
from antnav.services.runtime.config import ServiceConfig
from antnav.services.runtime.transport import ZenohTransport
from tests.conftest import REPO
from tests.netutil import endpoint, free_port, wait_for

KEY = "antnav/test/scan"
MESSAGES = 600
PAYLOAD = bytes(64 * 1024)  # 38 MB in all: more than the sockets and the router's queues hold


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


def peer(port: int, name: str, config: str | None = None) -> ZenohTransport:
    """A service's session: a peer of the host's router, listening on loopback (as the launcher starts one)."""
    return ZenohTransport(ServiceConfig(service=name, robot="test", connect=(endpoint(port),),
                                        listen=("tcp/127.0.0.1:0",), multicast=False, zenoh_config=config))


def patient(tmp_path) -> str:
    """A service's Zenoh settings that never give up on a full queue (Zenoh's own default closes
    the link after 5 s and goes on: a publisher held back would be freed after 5 s, not forever)."""
    path = tmp_path / "patient.json5"
    path.write_text(json.dumps({"transport": {"shared_memory": {"enabled": False}, "link": {"tx": {"queue": {
        "congestion_control": {"block": {"wait_before_close": 3_600_000_000}}}}}}}))
    return str(path)


# The local subscriber is a process of its own, as a service is: in the test's process it would
# share the interpreter with the publisher and wait on it.
LISTENER = """
import sys, threading
from tests.integration.test_router_qos import KEY, MESSAGES, peer
port, size = int(sys.argv[1]), int(sys.argv[2])
got, done = [], threading.Event()
def on(payload):
    got.append(len(payload) == size)
    if len(got) >= MESSAGES:
        done.set()
with peer(port, "listener") as net:
    net.subscribe(KEY, on, with_key=False)
    print("ready", flush=True)
    done.wait(timeout=float(sys.argv[3]))
print(len(got), sum(got), flush=True)
"""


def test_a_stalled_remote_does_not_hold_back_a_service_on_the_host(router_port, tmp_path):
    release = threading.Event()
    remote = stalled_remote(router_port, release)
    done = threading.Event()
    listener = subprocess.Popen([sys.executable, "-c", LISTENER, str(router_port), str(len(PAYLOAD)), "240"],
                                cwd=REPO, stdout=subprocess.PIPE, text=True)
    try:
        assert listener.stdout.readline().strip() == "ready"
        with peer(router_port, "talker", patient(tmp_path)) as talker:
            assert talker.wait_matched(KEY, timeout_s=30)
            # the listener is linked to the talker directly (peer to peer), not through the router
            assert wait_for(lambda: len(list(talker.session.info.peers_zid())) >= 1, 30)

            def publish():
                for _ in range(MESSAGES):
                    talker.publish(KEY, PAYLOAD)
                done.set()

            threading.Thread(target=publish, daemon=True).start()
            assert done.wait(timeout=180), "the publisher is held back by the stalled remote"
            out, _ = listener.communicate(timeout=300)
        got, whole = (int(v) for v in out.split())
        assert got == whole == MESSAGES, f"the local subscriber got {got} of {MESSAGES} ({whole} whole)"
    finally:
        release.set()
        remote.close()
        if listener.poll() is None:
            listener.kill()
            listener.wait()
