"""Demo services for trying the launcher before the robot stack: a talker and a listener.

The talker publishes one example of every message type per period on its usual topic; the
listener subscribes to all of them and counts what it decoded. Both are ordinary services, so
they show the shell at work (liveliness, status, rates) and serve the integration tests.
"""
from __future__ import annotations

import msgspec

from antnav.messages import ALL_TYPES
from antnav.examples import example_messages
from antnav.services.runtime import Service


class Talker(Service):
    name = "talker"
    description = "publish one example of every message type each period"

    def setup(self) -> None:
        self.period_s = float(self.config.param("period_s", 0.1))
        self.count = 0
        self.every(self.period_s, self.tick)

    def tick(self) -> None:
        stamp = self.now_ns()
        for msg in example_messages(stamp=stamp, seed=self.count):
            if "seq" in {f.name for f in msgspec.structs.fields(msg)}:
                msg = msgspec.structs.replace(msg, seq=self.count)
            self.publish(msg.TOPIC, msg)
        self.count += 1


class Listener(Service):
    name = "listener"
    description = "subscribe to every message type and count what decodes"

    def setup(self) -> None:
        self.received: dict[str, int] = {}
        for cls in ALL_TYPES:
            self.subscribe(cls.TOPIC, cls, self._on(cls.TYPE), check_age=False)

    def _on(self, type_name: str):
        def handler(_msg) -> None:
            self.received[type_name] = self.received.get(type_name, 0) + 1

        return handler

    def health_extra(self) -> dict:
        return {f"got_{k}": v for k, v in self.received.items()}
