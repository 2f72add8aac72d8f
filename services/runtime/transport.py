"""Transports behind every service: Zenoh for real, and an in-memory bus for testing a shell.

Both offer the same small surface, so a service never knows which one it has:
publish, subscribe, queryable, query, liveliness token, liveliness listing, close.
Callbacks run on a thread of the transport (zenoh-python's callback threads, or the publisher's thread
on the in-memory bus); the service shell decides where its work runs.
"""
from __future__ import annotations

import json
import threading
import time
from typing import Callable, Protocol

from .config import ServiceConfig

SampleCallback = Callable[..., None]  # (key, payload), or (payload) with with_key=False
QueryHandler = Callable[[str], bytes]


class Transport(Protocol):
    def publish(self, key: str, payload: bytes) -> None: ...
    def wait_matched(self, key: str, timeout_s: float = 1.0) -> bool: ...
    def wait_connected(self, alive_expr: str, timeout_s: float = 1.0) -> bool: ...
    def subscribe(self, key_expr: str, callback: SampleCallback, with_key: bool = True) -> object: ...
    def queryable(self, key: str, handler: QueryHandler) -> object: ...
    def query(self, selector: str, timeout_s: float = 1.0) -> list[tuple[str, bytes]]: ...
    def liveliness_token(self, key: str) -> object: ...
    def alive(self, key_expr: str, timeout_s: float = 1.0) -> list[str]: ...
    def watch_alive(self, key_expr: str, callback: Callable[[str, bool], None]) -> object: ...
    def close(self) -> None: ...


# --------------------------------------------------------------------------- key expressions
def keyexpr_matches(pattern: str, key: str) -> bool:
    """Zenoh-style matching of a concrete key against a pattern with `*` and `**` chunks."""
    return _match(pattern.split("/"), key.split("/"))


def _match(pat: list[str], key: list[str]) -> bool:
    if not pat:
        return not key
    head = pat[0]
    if head == "**":
        return any(_match(pat[1:], key[i:]) for i in range(len(key) + 1))
    if not key:
        return False
    if head == "*" or head == key[0]:
        return _match(pat[1:], key[1:])
    return False


# --------------------------------------------------------------------------- in memory
class MemoryBus:
    """A process-local network for tests: every MemoryTransport on one bus sees the others."""

    def __init__(self):
        self._lock = threading.Lock()
        self._subs: list[tuple[str, SampleCallback]] = []
        self._queryables: dict[str, QueryHandler] = {}
        self._tokens: dict[str, int] = {}
        self._watchers: list[tuple[str, Callable[[str, bool], None]]] = []
        self.published: list[tuple[str, bytes]] = []  # everything put on the bus, in order

    def transport(self) -> "MemoryTransport":
        return MemoryTransport(self)


class _Handle:
    def __init__(self, undo: Callable[[], None]):
        self._undo = undo

    def undeclare(self):
        if self._undo is not None:
            self._undo()
            self._undo = None


class MemoryTransport:
    def __init__(self, bus: MemoryBus):
        self.bus = bus
        self._handles: list[_Handle] = []
        self._closed = False

    def _keep(self, undo) -> _Handle:
        handle = _Handle(undo)
        self._handles.append(handle)
        return handle

    def wait_connected(self, alive_expr: str, timeout_s: float = 1.0) -> bool:
        """The in-memory bus is connected from the start."""
        return True

    def wait_matched(self, key: str, timeout_s: float = 1.0) -> bool:
        """True if a subscriber of `key` is on the bus (the in-memory bus delivers at once)."""
        with self.bus._lock:
            return any(keyexpr_matches(pat, key) for pat, _cb in self.bus._subs)

    def publish(self, key: str, payload: bytes) -> None:
        with self.bus._lock:
            self.bus.published.append((key, bytes(payload)))
            targets = [cb for pat, cb in self.bus._subs if keyexpr_matches(pat, key)]
        for cb in targets:
            cb(key, bytes(payload))

    def subscribe(self, key_expr: str, callback: SampleCallback, with_key: bool = True):
        if not with_key:
            payload_only = callback
            callback = lambda _key, payload: payload_only(payload)  # noqa: E731
        entry = (key_expr, callback)
        with self.bus._lock:
            self.bus._subs.append(entry)

        def undo():
            with self.bus._lock:
                if entry in self.bus._subs:
                    self.bus._subs.remove(entry)

        return self._keep(undo)

    def queryable(self, key: str, handler: QueryHandler):
        with self.bus._lock:
            self.bus._queryables[key] = handler

        def undo():
            with self.bus._lock:
                self.bus._queryables.pop(key, None)

        return self._keep(undo)

    def query(self, selector: str, timeout_s: float = 1.0) -> list[tuple[str, bytes]]:
        with self.bus._lock:
            hits = [(k, h) for k, h in self.bus._queryables.items() if keyexpr_matches(selector, k)]
        return [(k, h(k)) for k, h in hits]

    def liveliness_token(self, key: str):
        with self.bus._lock:
            self.bus._tokens[key] = self.bus._tokens.get(key, 0) + 1
            watchers = [cb for pat, cb in self.bus._watchers if keyexpr_matches(pat, key)]
        for cb in watchers:
            cb(key, True)

        def undo():
            with self.bus._lock:
                self.bus._tokens[key] -= 1
                gone = self.bus._tokens[key] == 0
                if gone:
                    del self.bus._tokens[key]
                watchers2 = [cb for pat, cb in self.bus._watchers if keyexpr_matches(pat, key)]
            if gone:
                for cb in watchers2:
                    cb(key, False)

        return self._keep(undo)

    def alive(self, key_expr: str, timeout_s: float = 1.0) -> list[str]:
        with self.bus._lock:
            return sorted(k for k in self.bus._tokens if keyexpr_matches(key_expr, k))

    def watch_alive(self, key_expr: str, callback: Callable[[str, bool], None]):
        entry = (key_expr, callback)
        with self.bus._lock:
            self.bus._watchers.append(entry)
            present = [k for k in self.bus._tokens if keyexpr_matches(key_expr, k)]
        for k in present:
            callback(k, True)

        def undo():
            with self.bus._lock:
                if entry in self.bus._watchers:
                    self.bus._watchers.remove(entry)

        return self._keep(undo)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for handle in reversed(self._handles):
            handle.undeclare()
        self._handles.clear()


# --------------------------------------------------------------------------- zenoh
def zenoh_config(cfg: ServiceConfig):
    """A zenoh.Config from the service flags (the JSON5 file first, the flags over it)."""
    import zenoh

    conf = zenoh.Config.from_file(cfg.zenoh_config) if cfg.zenoh_config else zenoh.Config()
    conf.insert_json5("mode", json.dumps(cfg.mode))
    if cfg.connect:
        conf.insert_json5("connect/endpoints", json.dumps(list(cfg.connect)))
    if cfg.listen:
        conf.insert_json5("listen/endpoints", json.dumps(list(cfg.listen)))
    conf.insert_json5("scouting/multicast/enabled", json.dumps(cfg.multicast_enabled))
    if not cfg.zenoh_config:
        # zenoh >= 1.x sends payloads over a few KB between local peers through shared memory and
        # builds that pool lazily, which stalls one early put of every session by 5-30 ms (a 720-beam
        # Scan is over the threshold). Plain TCP on loopback is fast enough; a --config file may turn
        # shared memory back on.
        try:
            conf.insert_json5("transport/shared_memory/enabled", "false")
        except Exception:
            pass  # a zenoh build without the shared-memory feature has no such key
    return conf


class ZenohTransport:
    """The real network. Use as a context manager so the session is always closed (DESIGN.md traps)."""

    def __init__(self, cfg: ServiceConfig, session=None):
        import zenoh

        self._zenoh = zenoh
        if session is None:  # (a session handed in was opened by a caller who chose about Zenoh's log)
            zenoh.try_init_log_from_env()
            session = zenoh.open(zenoh_config(cfg))
        self.session = session
        self._publishers: dict[str, object] = {}
        self._entities: list[object] = []
        self._lock = threading.Lock()
        self._closed = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _publisher(self, key: str):
        pub = self._publishers.get(key)
        if pub is None:
            with self._lock:
                pub = self._publishers.get(key)
                if pub is None:
                    # BLOCK: a full queue holds the publisher rather than dropping what a recorder
                    # must keep (a DROP publisher may lose a message for one subscriber on a busy host)
                    pub = self.session.declare_publisher(
                        key, congestion_control=self._zenoh.CongestionControl.BLOCK
                    )
                    self._publishers[key] = pub
        return pub

    def publish(self, key: str, payload: bytes) -> None:
        self._publisher(key).put(payload)

    def wait_connected(self, alive_expr: str, timeout_s: float = 1.0) -> bool:
        """Wait (at most `timeout_s`) until this session is linked to as many peers as there are
        other services alive (liveliness tokens under `alive_expr`): a session that has just opened
        reaches only some of them at first, and what it publishes then is lost for the others."""
        deadline = time.monotonic() + timeout_s
        others = len(self.alive(alive_expr, timeout_s=min(0.5, timeout_s)))
        while len(list(self.session.info.peers_zid())) < others:
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.01)
        return True

    def wait_matched(self, key: str, timeout_s: float = 1.0) -> bool:
        """Wait until some subscriber matches `key` (at most `timeout_s`): a session that has just
        opened has no routes yet, and what it publishes first would reach nobody."""
        pub = self._publisher(key)
        deadline = time.monotonic() + timeout_s
        while not pub.matching_status.matching:
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.005)
        return True

    def subscribe(self, key_expr: str, callback: SampleCallback, with_key: bool = True):
        """Deliver each sample as callback(key, payload); with_key=False, as callback(payload) (a
        subscriber of one concrete key knows it, and the key's conversion is work on every hop)."""
        if with_key:
            def on_sample(sample):
                callback(str(sample.key_expr), sample.payload.to_bytes())
        else:
            def on_sample(sample):
                callback(sample.payload.to_bytes())

        # zenoh-python calls a plain Python callback on a Python thread of its own, one per
        # subscriber, fed from Zenoh's network threads through a channel. The shell may run a
        # handler on it (see Service), which must never stall Zenoh's network threads.
        sub = self.session.declare_subscriber(key_expr, on_sample)
        self._entities.append(sub)
        return sub

    def queryable(self, key: str, handler: QueryHandler):
        def on_query(query):
            try:
                payload = handler(str(query.key_expr))
            except Exception as exc:  # a status handler must never take the service down
                query.reply_err(f"{type(exc).__name__}: {exc}")
                return
            query.reply(key, payload)

        q = self.session.declare_queryable(key, on_query)
        self._entities.append(q)
        return q

    def query(self, selector: str, timeout_s: float = 1.0) -> list[tuple[str, bytes]]:
        out = []
        for reply in self.session.get(selector, timeout=timeout_s):
            if reply.ok is not None:
                out.append((str(reply.ok.key_expr), reply.ok.payload.to_bytes()))
        return out

    def liveliness_token(self, key: str):
        token = self.session.liveliness().declare_token(key)
        self._entities.append(token)
        return token

    def alive(self, key_expr: str, timeout_s: float = 1.0) -> list[str]:
        keys = set()
        for reply in self.session.liveliness().get(key_expr, timeout=timeout_s):
            if reply.ok is not None:
                keys.add(str(reply.ok.key_expr))
        return sorted(keys)

    def watch_alive(self, key_expr: str, callback: Callable[[str, bool], None]):
        def on_sample(sample):
            callback(str(sample.key_expr), sample.kind == self._zenoh.SampleKind.PUT)

        sub = self.session.liveliness().declare_subscriber(key_expr, on_sample, history=True)
        self._entities.append(sub)
        return sub

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for ent in reversed(self._entities + list(self._publishers.values())):
            try:
                ent.undeclare()
            except Exception:
                pass  # already gone with the session
        self._entities.clear()
        self._publishers.clear()
        self.session.close()
