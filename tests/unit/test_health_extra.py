"""What `antnav status` reads from a service's Health beyond its fields: the last error it logged."""
from __future__ import annotations

from antnav.messages import Odometry
from antnav.services.runtime import MemoryBus, Service, ServiceConfig, memory_service


class Fussy(Service):
    name = "fussy"

    def setup(self) -> None:
        self.subscribe("odom", Odometry, self.on_odom, check_age=False)

    def on_odom(self, msg: Odometry) -> None:
        if msg.x < 0:
            raise ValueError(f"x {msg.x} is negative")


def test_the_last_error_logged_is_in_the_health_report_even_when_the_log_holds_it_back():
    bus = MemoryBus()
    svc, _ = memory_service(Fussy, bus, ServiceConfig(service="fussy", robot="r"))
    peer = bus.transport()
    assert "last_error" not in svc.health().extra
    for x in (-1.0, -2.0):  # the second line is held back by the rate limit, but is the newest error
        peer.publish("antnav/r/odom", Odometry(stamp=1, source_stamp=1, x=x, y=0.0, yaw=0.0).encode())
    svc.drain()
    extra = svc.health().extra
    assert "x -2.0 is negative" in extra["last_error"] and extra["last_error_age_s"] >= 0
    peer.publish("antnav/r/odom", Odometry(stamp=1, source_stamp=1, x=1.0, y=0.0, yaw=0.0).encode())
    peer.publish("antnav/r/odom", b"\xc1")  # a bad payload: a warning, now the newest
    svc.drain()
    assert "dropped a bad odom message" in svc.health().extra["last_error"]
