"""`antnav foxglove`: the live bridge from a robot's Zenoh topics to the Foxglove viewer.

A thin service shell around foxglove-sdk's WebSocket server (the Foxglove WebSocket protocol):

- channels are advertised from the start for every known topic (`TOPICS`: each message type's
  topic and the simulator's raw sensor topics);
- a Zenoh subscription per antnav topic, declared when a client subscribes to one of its channels
  and let go `UNWATCH_GRACE_S` after the last one leaves (the goal and the odometry, which the goal
  input needs, always): a topic nobody watches costs neither the bridge nor the stage that
  publishes it;
- the Zenoh callback only appends the sample to a bounded inbox (when it is full the oldest sample
  is dropped and counted), so a slow viewer or a slow bridge never holds back Zenoh, and through it
  the robot's stages;
- a mapper thread decodes each sample and, for every Foxglove channel of it that a client has
  subscribed to, converts it with the mapping table (antnav.foxglove.mapping) and logs it to the
  SDK, which keeps a bounded queue per client (`backlog` messages; for a client that stops
  reading it drops the oldest, and reports it in its log, which the bridge counts);
- while a client is subscribed, the services' Health reports are polled once a second and shown
  as a table (``/health``) and as JSON per service (``/antnav/health/<service>``);
- goals from the viewer: only `GOAL_TOPIC` may be published (antnav.foxglove.goals); each accepted
  message becomes an antnav `Goal` on ``antnav/<robot>/goal`` with the next goal_id, repeated once a
  second (same goal_id) until a newer goal is seen, so that a service that starts later gets it;
  every other client channel or message is refused, counted and reported to the viewer.

Parameters (profile ``services.foxglove.params``, or the flags): port (8765; 0: any free port),
host (127.0.0.1; the WebSocket faces only this machine unless told otherwise), accept_goals,
goal_tolerance, backlog, inbox, health_period_s, max_hz (20: a topic's messages are thinned to this
rate by their stamps, so the 50 Hz odometry reaches the viewer at 20 Hz and scans at their own rate;
events and goals are never thinned; 0: every message), nice (10: the process runs at a lower CPU
priority than the robot's stages, so that watching never takes their time; 0 leaves it).
"""
from __future__ import annotations

import collections
import logging
import os
import sys
import threading
import time
from dataclasses import dataclass
from typing import Sequence

import foxglove
import msgspec
from foxglove.websocket import Capability, StatusLevel

from antnav.messages import Event, Goal, Health, MessageError, decode_any
from antnav.services.runtime import ConfigError, Service
from antnav.services.runtime.params import build_params

from .goals import GOAL_TOPIC, GoalRefused, GoalRequest, check_channel, parse_goal
from .mapping import TOPICS, Route, SchemaSpec, routes_for

DEFAULT_ROUTER = "tcp/127.0.0.1:7447"  # the launcher's router on this machine (as `antnav status`)
GOAL_REPEAT_S = 1.0  # the viewer's goal is repeated this often while it is the newest
UNWATCH_GRACE_S = 10.0  # a topic's subscription is let go this long after its last viewer left
ALWAYS = ("goal", "odom")  # subscribed whether watched or not: the goal ids and the robot's pose
KEEP_EVERY = ("Event", "Goal")  # types never thinned to max_hz: every event is a log line
HEALTH_TOPIC = "/health"
HEALTH_SCHEMA = SchemaSpec(name="antnav.HealthTable", encoding="jsonschema", data=msgspec.json.encode({
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "antnav.HealthTable",
    "description": "One row per service that answered its status query (msgs_in / msgs_out: totals over topics).",
    "type": "object",
    "properties": {
        "stamp": {"type": "integer", "description": "wall clock of the poll, ns"},
        "services": {"type": "array", "items": {"type": "object", "properties": {
            "service": {"type": "string"}, "state": {"type": "string"}, "pid": {"type": "integer"},
            "uptime_s": {"type": "number"}, "msgs_in": {"type": "integer"}, "msgs_out": {"type": "integer"},
            "decode_errors": {"type": "integer"}, "stale_drops": {"type": "integer"},
            "last_proc_ms": {"type": "number"}, "max_proc_ms": {"type": "number"},
            "proc_p50_ms": {"type": "number"}, "proc_p99_ms": {"type": "number"}}}},
    },
}))


@dataclass(frozen=True)
class BridgeParams:
    port: int = 8765
    host: str = "127.0.0.1"
    accept_goals: bool = True
    goal_tolerance: float = 0.2  # m, for goals that do not carry one (the 3D panel's poses)
    backlog: int = 256  # messages the SDK queues per client before it drops the oldest
    inbox: int = 1024  # samples waiting for the mapper before the oldest is dropped
    health_period_s: float = 1.0
    max_hz: float = 20.0  # at most this many messages per second of a topic, by their stamps (0: all)
    nice: int = 10  # the process's niceness: the robot's stages come first for the CPU (0: unchanged)

    def __post_init__(self):
        if isinstance(self.port, bool) or not isinstance(self.port, int) or not 0 <= self.port <= 65535:
            raise ValueError(f"port must be 0..65535, got {self.port!r}")
        if not self.goal_tolerance > 0:
            raise ValueError(f"goal_tolerance must be > 0, got {self.goal_tolerance}")
        for name in ("backlog", "inbox"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if not self.health_period_s > 0:
            raise ValueError(f"health_period_s must be > 0, got {self.health_period_s}")
        if not self.max_hz >= 0:
            raise ValueError(f"max_hz must be >= 0 (0: every message), got {self.max_hz}")
        if isinstance(self.nice, bool) or not isinstance(self.nice, int) or not 0 <= self.nice <= 19:
            raise ValueError(f"nice must be 0..19, got {self.nice!r}")


class _SdkReports(logging.Handler):
    """Counts foxglove-sdk's reports that a client's outbox was full (the SDK then drops the oldest
    message for that client; it reports the condition, not each message)."""

    def __init__(self):
        super().__init__(logging.INFO)
        self.outbox_full = 0

    def emit(self, record: logging.LogRecord) -> None:
        text = record.getMessage()
        if "outbox" in text and "full" in text:
            self.outbox_full += 1


class FoxgloveBridge(Service):
    name = "foxglove"
    description = "serve the robot's topics to the Foxglove viewer (Foxglove WebSocket protocol)"

    def __init__(self, config, transport, params: BridgeParams | None = None, clock=None):
        super().__init__(config, transport, clock=clock)
        self.params = params if params is not None else build_params(BridgeParams, config.params, "foxglove")
        self.server = None
        self.port = 0
        self._ctx = None
        self._channels: dict[str, foxglove.Channel] = {}
        self._channel_lock = threading.Lock()
        self._inbox: collections.deque = collections.deque(maxlen=self.params.inbox)
        self._wake = threading.Event()
        self._done = threading.Event()
        self._threads: list[threading.Thread] = []
        self._count_lock = threading.Lock()  # counters the SDK's threads touch
        self._subscriptions: set[tuple[int, int]] = set()
        self._clients_seen: set[int] = set()
        self._client_channels: dict[tuple[int, int], str] = {}  # accepted goal channels -> schema name
        self._outputs: dict[str, tuple] = {}  # antnav topic -> its (route, channel)s
        self._topic_of: dict[int, str] = {}  # Foxglove channel id -> antnav topic
        self._unwatched_since: dict[str, float] = {}  # antnav topic -> when its last watcher left
        self._next_due: dict[str, int] = {}  # antnav topic -> the stamp from which its next message is sent
        self._min_gap_ns = int(1e9 / self.params.max_hz) if self.params.max_hz > 0 else 0
        self._zenoh_subs: dict[str, object] = {}  # antnav topic -> its Zenoh subscription
        self._sdk_reports = _SdkReports()
        self.robot_clock = 0  # the newest stamp seen on the robot's data topics: the bridge's clock for goals
        self.robot_pose: tuple[float, float, float] | None = None
        self.goal_seen = 0  # the highest goal_id seen on the robot's goal topic
        self.goal_sent = 0
        self.viewer_goal: GoalRequest | None = None  # the last goal from the viewer, repeated while in force
        self.inbox_dropped = 0
        self.inbox_peak = 0
        self.sent = 0
        self.unwatched = 0  # outputs not built: no client subscribed to their channel
        self.decimated = 0  # messages above max_hz, not sent
        self.map_errors = 0
        self.goals_sent = 0
        self.refused_channels = 0
        self.refused_messages = 0
        self.refused_goals = 0

    # ------------------------------------------------------------------ flags
    @classmethod
    def add_arguments(cls, parser) -> None:
        parser.add_argument("--port", type=int, default=None, help="WebSocket port (default 8765; 0: any free one)")
        parser.add_argument("--host", default=None, help="address to serve on (default 127.0.0.1: this machine only)")
        parser.add_argument("--no-goals", action="store_true", help="refuse every client publication (view only)")

    @classmethod
    def from_args(cls, config, args, transport) -> "FoxgloveBridge":
        values = dict(config.params)
        if args.port is not None:
            values["port"] = args.port
        if args.host is not None:
            values["host"] = args.host
        if args.no_goals:
            values["accept_goals"] = False
        params = build_params(BridgeParams, values, "foxglove")
        if params.nice:
            lower_priority(params.nice)  # a process of its own (the command, the launcher): once, here
        return cls(config, transport, params=params)

    # ------------------------------------------------------------------ the shell
    def setup(self) -> None:
        p = self.params
        foxglove.set_log_level("INFO")  # the SDK's log reaches Python's logging (its first call wins)
        sdk_log = logging.getLogger("foxglove")
        sdk_log.setLevel(logging.INFO)
        sdk_log.addHandler(self._sdk_reports)
        self._ctx = foxglove.Context()
        for topic, cls in TOPICS.items():
            for _route, ch in self._outputs_of(topic, cls.TYPE):
                self._topic_of[ch.id()] = topic
        self._channel(HEALTH_TOPIC, HEALTH_SCHEMA, "json")
        try:
            self.server = foxglove.start_server(
                name=f"antnav {self.config.robot}", host=p.host, port=p.port,
                capabilities=[Capability.ClientPublish] if p.accept_goals else [],
                supported_encodings=["json"] if p.accept_goals else None,
                server_listener=_Listener(self), context=self._ctx, message_backlog_size=p.backlog)
        except Exception as exc:  # the SDK raises a plain RuntimeError for a port in use
            raise ConfigError(f"cannot serve on {p.host}:{p.port}: {exc}") from None
        self.port = self.server.port
        for target, name in ((self._map_loop, "foxglove-mapper"), (self._health_loop, "foxglove-health")):
            thread = threading.Thread(target=target, name=name, daemon=True)
            thread.start()
            self._threads.append(thread)
        self._status_pattern = f"antnav/{self.config.robot}/status/*"
        for topic in ALWAYS:
            self._listen(topic)
        self.every(GOAL_REPEAT_S, self._repeat_goal)
        self.every(1.0, self._let_go_unwatched)
        print(f"antnav foxglove: serving robot {self.config.robot} on ws://{p.host}:{self.port} "
              f"(goals on {GOAL_TOPIC}: {'accepted' if p.accept_goals else 'refused'})", flush=True)

    def teardown(self) -> None:
        for sub in self._zenoh_subs.values():
            try:
                sub.undeclare()
            except Exception:
                pass  # the session may be closing already
        self._done.set()
        self._wake.set()
        for thread in self._threads:
            thread.join(timeout=5)
        if self.server is not None:
            self.server.stop()
        logging.getLogger("foxglove").removeHandler(self._sdk_reports)
        print(f"antnav foxglove: stopped {msgspec.json.encode(self.health_extra()).decode()}", flush=True)

    def health_extra(self) -> dict:
        with self._count_lock:
            clients = len({c for c, _ in self._subscriptions})
            subscriptions = len(self._subscriptions)
            seen = len(self._clients_seen)
        return {"port": self.port, "cpu_s": round(time.process_time(), 3), "clients": clients,
                "subscriptions": subscriptions, "clients_seen": seen, "channels": len(self._channels),
                "topics_received": " ".join(sorted(list(self._zenoh_subs))),
                "sent": self.sent, "unwatched": self.unwatched, "decimated": self.decimated,
                "inbox_dropped": self.inbox_dropped, "inbox_peak": self.inbox_peak,
                "client_outbox_full": self._sdk_reports.outbox_full, "map_errors": self.map_errors,
                "goals_sent": self.goals_sent, "refused_channels": self.refused_channels,
                "refused_messages": self.refused_messages, "refused_goals": self.refused_goals}

    # ------------------------------------------------------------------ robot -> viewer
    def _channel(self, topic: str, schema: SchemaSpec, encoding: str) -> foxglove.Channel:
        ch = self._channels.get(topic)
        if ch is None:
            with self._channel_lock:
                ch = self._channels.get(topic)
                if ch is None:
                    ch = self._channels[topic] = foxglove.Channel(
                        topic, schema=foxglove.Schema(name=schema.name, encoding=schema.encoding, data=schema.data),
                        message_encoding=encoding, context=self._ctx)
        return ch

    # ------------------------------------------------------------------ which topics come in
    def watch(self, channel_id: int) -> None:
        """A client subscribed to or left a channel (on the SDK's thread, after the bookkeeping): a
        watched topic is received (declared once); one nobody watches is let go a while later."""
        topic = self._topic_of.get(channel_id)
        if topic is None:
            return  # the health table and the per-service health: status queries, not topics
        with self._count_lock:
            watched = any(self._topic_of.get(ch) == topic for _client, ch in self._subscriptions)
            if watched:
                self._unwatched_since.pop(topic, None)
            else:
                self._unwatched_since.setdefault(topic, time.monotonic())
        if watched:
            self.post(lambda: self._listen(topic))

    def _listen(self, topic: str) -> None:
        """On the loop thread: receive `topic` from now on."""
        if topic not in self._zenoh_subs:
            self._zenoh_subs[topic] = self.transport.subscribe(
                self.key(topic), lambda payload, topic=topic: self._on_sample(topic, payload), with_key=False)

    def _let_go_unwatched(self) -> None:
        """On the loop thread: stop receiving topics nobody has watched for UNWATCH_GRACE_S."""
        now = time.monotonic()
        with self._count_lock:
            idle = [t for t, since in self._unwatched_since.items() if now - since >= UNWATCH_GRACE_S]
            for t in idle:
                del self._unwatched_since[t]
        for topic in idle:
            sub = self._zenoh_subs.pop(topic, None) if topic not in ALWAYS else None
            if sub is not None:
                sub.undeclare()

    def _on_sample(self, topic: str, payload: bytes) -> None:
        """On Zenoh's callback thread: append and wake the mapper, nothing else."""
        inbox = self._inbox
        if len(inbox) == inbox.maxlen:
            self.inbox_dropped += 1  # append() below pushes the oldest out
        inbox.append((topic, payload))
        if not self._wake.is_set():
            self._wake.set()

    def _map_loop(self) -> None:
        inbox = self._inbox
        while True:
            try:
                topic, payload = inbox.popleft()
            except IndexError:
                if self._done.is_set():
                    return
                self._wake.clear()
                if not inbox:  # checked after clear(): a sample appended before it is seen here
                    self._wake.wait(0.5)
                continue
            depth = len(inbox) + 1
            if depth > self.inbox_peak:
                self.inbox_peak = depth
            try:
                self._forward(topic, payload)
            except Exception as exc:  # one message the mapping cannot take must not stop the viewer's feed
                self.map_errors += 1
                self.log(logging.ERROR, f"forward:{topic}", f"foxglove: a {topic} message failed: {exc!r}")

    def _forward(self, topic: str, payload: bytes) -> None:
        self.msgs_in[topic] = self.msgs_in.get(topic, 0) + 1
        outputs = self._outputs.get(topic)
        if outputs is not None and topic not in ALWAYS and not any(ch.has_sinks() for _r, ch in outputs):
            self.unwatched += len(outputs)  # its viewers just left: not even decoded
            return
        try:
            msg = decode_any(payload)
        except MessageError as exc:
            self.decode_errors += 1
            self.log(logging.WARNING, f"decode:{topic}", f"foxglove: dropped a bad {topic} message: {exc}")
            return
        if msg.TYPE != TOPICS[topic].TYPE:
            self.decode_errors += 1
            self.log(logging.WARNING, f"type:{topic}", f"foxglove: dropped a {msg.TYPE} on {topic}, which carries "
                                                       f"{TOPICS[topic].TYPE}")
            return
        if msg.stamp > self.robot_clock and msg.TYPE not in ("Event", "Goal"):
            self.robot_clock = msg.stamp  # the data's clock (events and goals may be on a host's own)
        if msg.TYPE == "Odometry":
            self.robot_pose = (msg.x, msg.y, msg.yaw)
        elif msg.TYPE == "Goal":
            self.goal_seen = max(self.goal_seen, msg.goal_id)
        if self._min_gap_ns and msg.TYPE not in KEEP_EVERY:
            due = self._next_due.get(topic)
            if due is not None and msg.stamp < due and msg.stamp >= due - self._min_gap_ns:
                self.decimated += 1  # (a stamp that went back, a new run, starts over)
                return
            self._next_due[topic] = msg.stamp + self._min_gap_ns
        self.emit(msg, topic)

    def _outputs_of(self, topic: str, type_name: str) -> tuple:
        outputs = self._outputs.get(topic)
        if outputs is None:
            outputs = self._outputs[topic] = tuple(
                (route, self._channel(route.topic_for(topic), route.schema, route.encoding))
                for route in routes_for(type_name))
        return outputs

    def emit(self, msg, topic: str) -> None:
        """Log `msg` (of antnav `topic`) on each of its Foxglove channels that a client watches."""
        for route, ch in self._outputs_of(topic, msg.TYPE):
            if not ch.has_sinks():
                self.unwatched += 1
                continue
            self._log(ch, route, msg)

    def _log(self, ch, route: Route, msg) -> None:
        try:
            data = route.convert(msg)
        except (ValueError, TypeError, OverflowError) as exc:  # a message the mapping cannot express
            self.map_errors += 1
            self.log(logging.WARNING, f"map:{route.topic}", f"foxglove: cannot map a {msg.TYPE} to {route.topic}: {exc!r}")
            return
        ch.log(data)
        self.sent += 1

    # ------------------------------------------------------------------ service health
    def _health_loop(self) -> None:
        period = self.params.health_period_s
        while not self._done.wait(period):
            with self._count_lock:
                watched = bool(self._subscriptions)
            if not watched:
                continue  # no viewer, no queries
            try:
                replies = self.transport.query(self._status_pattern, timeout_s=min(0.5, period))
            except Exception as exc:  # a session that is closing
                self.log(logging.WARNING, "health", f"foxglove: status query failed: {exc!r}")
                continue
            rows = []
            for _key, payload in replies:
                try:
                    h = Health.decode(payload)
                except MessageError:
                    self.decode_errors += 1
                    continue
                rows.append(health_row(h))
                self.emit(h, f"health/{h.service}")
            table = self._channel(HEALTH_TOPIC, HEALTH_SCHEMA, "json")
            if table.has_sinks():
                rows.sort(key=lambda r: r["service"])
                table.log(msgspec.json.encode({"stamp": self._wall(), "services": rows}))
                self.sent += 1

    # ------------------------------------------------------------------ viewer -> robot
    def client_advertised(self, client_id: int, channel_id: int, topic: str, encoding: str, schema_name: str) -> None:
        try:
            if not self.params.accept_goals:
                raise GoalRefused("channel", "this bridge takes no publications (--no-goals)")
            check_channel(topic, encoding, schema_name)
        except GoalRefused as exc:
            with self._count_lock:
                self.refused_channels += 1
            self._tell_viewer("refused_channel", f"refused client channel {topic!r}: {exc}", StatusLevel.Warning)
            return
        with self._count_lock:
            self._client_channels[(client_id, channel_id)] = schema_name

    def client_message(self, client_id: int, channel_id: int, data: bytes) -> None:
        with self._count_lock:
            schema_name = self._client_channels.get((client_id, channel_id))
            if schema_name is None:
                self.refused_messages += 1
        if schema_name is None:
            self.log(logging.WARNING, "refused", "foxglove: refused a client message on a channel that may not publish")
            return
        try:
            request = parse_goal(schema_name, data, self.robot_pose, self.params.goal_tolerance)
        except GoalRefused as exc:
            with self._count_lock:
                self.refused_goals += 1
            self._tell_viewer("refused_goal", f"refused a goal: {exc}", StatusLevel.Warning)
            return
        self.post(lambda: self._send_goal(request, client_id))

    def _send_goal(self, request: GoalRequest, client_id: int) -> None:
        """On the loop thread: publish the goal with the next goal_id, stamped with the robot's clock."""
        goal_id = max(self.goal_seen, self.goal_sent) + 1
        self.goal_sent = goal_id
        self.viewer_goal = request
        stamp = self.robot_clock
        self.publish("goal", Goal(stamp=stamp, x=request.x, y=request.y, tolerance=request.tolerance, goal_id=goal_id))
        self.goals_sent += 1
        text = f"goal {goal_id} from the viewer: ({request.x:.2f}, {request.y:.2f}), tolerance {request.tolerance:.2f} m"
        self.publish("event", Event(stamp=stamp, source=self.name, kind="goal_from_viewer", severity="info", text=text,
                                    data={"goal_id": goal_id, "x": request.x, "y": request.y, "client": client_id}))
        self._tell_viewer("goal", text, StatusLevel.Info)

    def _repeat_goal(self) -> None:
        """The viewer's goal again (same goal_id), so that a service that starts later gets it too; until
        a newer goal (a higher goal_id, from anyone) is seen."""
        g = self.viewer_goal
        if g is None or self.goal_seen > self.goal_sent:
            return
        self.publish("goal", Goal(stamp=self.robot_clock, x=g.x, y=g.y, tolerance=g.tolerance, goal_id=self.goal_sent))

    def _tell_viewer(self, what: str, text: str, level) -> None:
        """A status line in the viewer, and in the service's log (rate-limited per kind)."""
        self.log(logging.INFO if level == StatusLevel.Info else logging.WARNING, what, f"foxglove: {text}")
        if self.server is not None:
            self.server.publish_status(text, level)


def health_row(h: Health) -> dict:
    """One row of the /health table."""
    return {"service": h.service, "state": h.state, "pid": h.pid, "uptime_s": h.uptime_s,
            "msgs_in": sum(int(v) for v in h.msgs_in.values()), "msgs_out": sum(int(v) for v in h.msgs_out.values()),
            "decode_errors": h.decode_errors, "stale_drops": h.stale_drops, "last_proc_ms": h.last_proc_ms,
            "max_proc_ms": h.max_proc_ms, "proc_p50_ms": float(h.extra.get("proc_p50_ms", 0.0)),
            "proc_p99_ms": float(h.extra.get("proc_p99_ms", 0.0))}


class _Listener:
    """foxglove-sdk's server callbacks (on the SDK's threads): bookkeeping, then the bridge decides."""

    def __init__(self, bridge: FoxgloveBridge):
        self.bridge = bridge

    def on_subscribe(self, client, channel) -> None:
        b = self.bridge
        with b._count_lock:
            b._subscriptions.add((client.id, channel.id))
            b._clients_seen.add(client.id)
        b.watch(channel.id)

    def on_unsubscribe(self, client, channel) -> None:
        b = self.bridge
        with b._count_lock:
            b._subscriptions.discard((client.id, channel.id))
        b.watch(channel.id)

    def on_client_advertise(self, client, channel) -> None:
        self.bridge.client_advertised(client.id, channel.id, channel.topic, channel.encoding, channel.schema_name)

    def on_client_unadvertise(self, client, client_channel_id: int) -> None:
        b = self.bridge
        with b._count_lock:
            b._client_channels.pop((client.id, client_channel_id), None)

    def on_message_data(self, client, client_channel_id: int, data: bytes) -> None:
        self.bridge.client_message(client.id, client_channel_id, data)


def lower_priority(nice: int) -> None:
    """Raise the niceness of every thread of this process by `nice`. On Linux a thread's niceness is
    its own (nice() changes the calling thread only) and new threads inherit their creator's, so the
    threads Zenoh started when the session opened are lowered one by one, and the later ones follow."""
    try:
        tids = [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:  # not Linux: the process's niceness is shared by its threads
        os.nice(nice)
        return
    for tid in tids:
        try:
            os.setpriority(os.PRIO_PROCESS, tid, min(19, os.getpriority(os.PRIO_PROCESS, tid) + nice))
        except OSError:
            pass  # a thread that has just ended


def profile_entry(port: int = 8765) -> dict:
    """The bridge as a service of a launch profile (`antnav sim --foxglove`, the benchmark)."""
    return {"host": "laptop", "class": "antnav.foxglove.service:FoxgloveBridge", "params": {"port": int(port)}}


def main(argv: Sequence[str] | None = None) -> int:
    """`antnav foxglove [--robot R] [--connect EP] [--port 8765] ...`."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not any(a.split("=", 1)[0] in ("--connect", "--listen", "--config") for a in argv):
        # the launcher's router on this machine, and a listener so the stages' peers link directly
        argv += ["--connect", DEFAULT_ROUTER, "--listen", "tcp/127.0.0.1:0"]
    return FoxgloveBridge.cli(argv)


if __name__ == "__main__":
    sys.exit(main())
