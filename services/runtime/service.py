"""The shell every antnav service runs in.

A service subclasses `Service`, declares its inputs in `setup()` with `subscribe(...)`,
publishes with `publish(...)`, and may add periodic work with `every(...)`. The shell
owns the rest: the loop, decoding with counted and rate-limited errors, refusal of
stale inputs, timing, the liveliness token, the status (Health) and parameter
queryables, and a clean stop on SIGINT/SIGTERM.

Work is done one item at a time, under the service's work lock, so a service's code never runs
on two threads at once. A message of an ordinary input that arrives while the service is idle
(nothing running, nothing queued) is handled at once on the thread that delivered it: waking the
loop thread would add a thread hand-off to every hop. Anything else is queued for the loop thread:
messages that arrive while the service is busy, the newest-only inputs (so that a backlog
collapses to its newest message; their payloads are decoded on arrival, so that garbage never
takes the place of a good message), posted calls and timers. Zenoh's network threads never run
service code (the transport delivers on zenoh-python's own callback threads).

Nothing an input carries can stop a service: any exception while decoding or handling one
message is caught, counted per input and kind (`Health.decode_errors`, and `err:<topic>:<kind>`
in `Health.extra`), logged at most once per period per input and kind, and the message dropped.
An input whose handler fails `FAILING_STREAK` times in a row marks the service "degraded" in its
Health (listed under `failing`) until that handler succeeds again; the process goes on, so it
is not restarted into the same failure. A configuration error found in setup() ends the process
with exit code 2 and one line on stderr.

A start goes: link to the services alive (nothing is published before), setup() (inputs
subscribed), the liveliness token (alive: inputs queue from here), then warmup() on a thread of
its own under the work lock (kernels; `Health.extra.warming` meanwhile), then the loop. The phases
are logged in one line ("up (s since exec): ...").

At start (and whenever `announce_params` is called again) a service publishes its effective
parameters on its `event` topic as an Event of kind "params", so a recording holds them (the
recorder also asks every service it sees for them). Under a launcher a service may keep a
checkpoint of its state (`checkpoint`, `restored`), so a restart resumes where it was.
"""
from __future__ import annotations

import collections
import hashlib
import json
import logging
import os
import queue
import signal
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import msgpack

from antnav.messages import Event, Health, Message, MessageError
from antnav.messages.keys import alive_key, param_key, status_key, topic_key

from .config import ConfigError, ServiceConfig, parse_service_args
from .transport import MemoryTransport, Transport, ZenohTransport

log = logging.getLogger("antnav")

FAILING_STREAK = 3  # handler failures in a row on one input that mark the service degraded


class RateLimitedLog:
    """At most one line per key per period; the lines held back are counted and reported with the next."""

    def __init__(self, logger: logging.Logger, period_s: float, clock: Callable[[], float] = time.monotonic):
        self.logger, self.period_s, self.clock = logger, period_s, clock
        self._last: dict[str, float] = {}
        self._held: dict[str, int] = {}
        self.last_error: tuple[str, float] | None = None  # the newest warning or error, held back or not

    def __call__(self, level: int, key: str, text: str) -> bool:
        now = self.clock()
        if level >= logging.WARNING:
            self.last_error = (text, now)
        last = self._last.get(key)
        if last is not None and now - last < self.period_s:
            self._held[key] = self._held.get(key, 0) + 1
            return False
        held = self._held.pop(key, 0)
        self._last[key] = now
        suffix = f" (+{held} like it held back)" if held else ""
        self.logger.log(level, "%s%s", text, suffix)
        return True


@dataclass
class _Input:
    topic: str
    msg_type: type[Message]
    handler: Callable[[Any], None]
    check_age: bool
    latest_only: bool
    dispatch: Callable[[bytes], None] | None = None  # the work of one arrival (Service._dispatcher)
    decode: Callable[[bytes], Any] | None = None  # payload -> message, or None (refused and counted)
    deliver: Callable[[Any], None] | None = None  # the work of one decoded message


class Service:
    """Base class of every antnav service. Subclasses set `name` and implement `setup()`."""

    name: str = "service"
    description: str = ""
    host: str = "laptop"  # where a two-host profile runs it by default: beside the devices ("robot") or not

    def __init__(self, config: ServiceConfig, transport: Transport, clock: Callable[[], int] | None = None):
        self.config = config
        self.transport = transport
        self._wall = clock or time.time_ns
        self._shell_queue: collections.deque = collections.deque()  # (kind, topic, content), taken under _shell_lock
        self._shell_wake: queue.SimpleQueue = queue.SimpleQueue()  # one token per queued item: wakes the loop
        self._shell_lock = threading.Lock()  # held while any service code runs
        self._shell_live = False  # between setup and teardown of run(): arrivals may be handled at once
        self.running = threading.Event()  # set while run() is processing inputs
        self._latest: dict[str, bytes] = {}
        self._latest_lock = threading.Lock()
        self._inputs: dict[str, _Input] = {}
        self._keys: dict[str, str] = {}
        self._timers: list[list] = []  # [period_s, next_due_monotonic, fn]
        self._stop = threading.Event()
        self._newest_stamp = 0
        self._started_mono = time.monotonic()
        self.msgs_in: dict[str, int] = {}
        self.msgs_out: dict[str, int] = {}
        self.decode_errors = 0
        self.stale_drops = 0
        self.superseded = 0
        self.handler_errors = 0
        self.errors: dict[str, int] = {}  # "<topic>:<kind>" -> count, decode and handler failures
        self._streaks: dict[str, int] = {}  # input -> handler failures in a row
        self.restored: dict | None = None  # the checkpoint this process resumed from (load_checkpoint)
        self._session: str | None | bool = False  # launch_session(), computed once
        self.last_proc_ms = 0.0
        self.max_proc_ms = 0.0
        self._proc_ms: collections.deque[float] = collections.deque(maxlen=2048)  # recent handler times
        self._rate_marks: collections.deque = collections.deque(maxlen=3)  # (monotonic, msgs_in), one a second
        self.state = "ok"
        self.startup: list[tuple[str, float]] = []  # (phase, s since exec): the "up" log line
        self.warming = False  # while warmup() runs (said in Health.extra, see warming_services)
        self.logger = logging.getLogger(f"antnav.{self.name}")
        self.log = RateLimitedLog(self.logger, config.log_period_s)

    # ------------------------------------------------------------------ API for subclasses
    def setup(self) -> None:
        """Declare inputs and timers. Called once before the loop starts."""

    @classmethod
    def prepare(cls) -> None:
        """Load what every instance of the class needs, before any exists (compiled kernels).
        The launcher's fork server calls it once, so that a service forked from it starts warm."""

    def warmup(self) -> None:
        """Prepare what the first input needs (compile kernels). Runs once on a thread of its own
        after the liveliness token is declared, under the work lock, so no input or timer is
        handled before it ends. By default the class's prepare() (at once where the fork server
        has run it)."""
        self.prepare()

    def teardown(self) -> None:
        """Release devices. Called once after the loop ends, before the session closes."""

    def health_extra(self) -> dict:
        """Service-specific counters for the Health report."""
        return {}

    def key(self, topic: str) -> str:
        """antnav/<robot>/<topic>, validated once per topic (publish is on every message's path)."""
        key = self._keys.get(topic)
        if key is None:
            key = self._keys[topic] = topic_key(self.config.robot, topic)
        return key

    def subscribe(self, topic: str, msg_type: type[Message], handler: Callable[[Any], None],
                  check_age: bool = True, latest_only: bool = False) -> None:
        """Deliver decoded `msg_type` messages of `topic` to `handler` on the loop thread.

        check_age: refuse messages whose stamp is older than --max-age (counted as stale drops).
        latest_only: when inputs queue up, keep only the newest (older ones counted as superseded).
            Such a payload is decoded on arrival, so that one that does not decode never
            supersedes a good one (a stranger's garbage must not suppress the robot's inputs).
        """
        inp = self._inputs[topic] = _Input(topic, msg_type, handler, check_age, latest_only)
        inp.dispatch = dispatch = self._dispatcher(inp)
        decode = inp.decode
        self.msgs_in.setdefault(topic, 0)
        work = self._shell_lock

        def on_sample(payload: bytes, topic=topic, latest=latest_only):
            if latest:
                msg = decode(payload)
                if msg is None:
                    return
                with self._latest_lock:
                    had = topic in self._latest
                    self._latest[topic] = msg
                if had:
                    self.superseded += 1  # the token already queued delivers this newer one
                    return
                self._enqueue(("latest", topic, None))
            elif self._shell_live and work.acquire(False):
                try:
                    if self._shell_live and not self._shell_queue:
                        dispatch(payload)  # idle: handle it now, on this thread
                        return
                    self._shell_queue.append(("msg", topic, payload))  # behind what is queued, in order
                finally:
                    work.release()
                self._shell_wake.put(None)
            else:
                self._enqueue(("msg", topic, payload))

        self.transport.subscribe(self.key(topic), on_sample, with_key=False)

    def publish(self, topic: str, msg: Message) -> None:
        self.transport.publish(self._keys.get(topic) or self.key(topic), msg.encode())
        self.msgs_out[topic] = self.msgs_out.get(topic, 0) + 1

    def event(self, kind: str, severity: str = "info", text: str = "", **data) -> None:
        self.publish("event", Event(stamp=self.now_ns(), source=self.name, kind=kind, severity=severity,
                                    text=text, data=data))

    def every(self, period_s: float, fn: Callable[[], None]) -> None:
        """Call `fn` on the loop thread every `period_s` seconds (wall time)."""
        self._timers.append([period_s, time.monotonic() + period_s, fn])

    def post(self, fn: Callable[[], None]) -> None:
        """Run `fn` on the loop thread (thread-safe; for device reader threads)."""
        self._enqueue(("call", "", fn))

    def now_ns(self) -> int:
        """Now: the wall clock, or with --clock stamps the newest stamp seen on an input whose age
        is checked (the data flow; not goals, which an operator's host may stamp on its own clock)."""
        if self.config.clock == "stamps":
            return self._newest_stamp
        return self._wall()

    def startup_mark(self, phase: str) -> None:
        """Note when a phase of the start ended (seconds since exec), for the "up" log line."""
        self.startup.append((phase, process_age_s()))

    def stop(self) -> None:
        self._stop.set()
        self._shell_wake.put(None)

    @property
    def stopping(self) -> bool:
        return self._stop.is_set()

    # ------------------------------------------------------------------ the shell
    def failing(self) -> list[str]:
        """Inputs whose handler failed FAILING_STREAK times in a row and has not succeeded since."""
        return sorted(t for t, n in self._streaks.items() if n >= FAILING_STREAK)

    def health(self) -> Health:
        failing = self.failing()
        state = self.state if self.state != "ok" or not failing else "degraded"
        try:
            extra = self.health_extra()
        except Exception as exc:  # a report must not fail because a counter cannot be read
            extra = {"health_extra_error": repr(exc)}
        return Health(
            stamp=self._wall(), service=self.name, robot=self.config.robot, pid=os.getpid(),
            uptime_s=time.monotonic() - self._started_mono, msgs_in=dict(self.msgs_in),
            msgs_out=dict(self.msgs_out), decode_errors=self.decode_errors, stale_drops=self.stale_drops,
            last_proc_ms=self.last_proc_ms, max_proc_ms=self.max_proc_ms, state=state,
            extra={"superseded": self.superseded, "handler_errors": self.handler_errors, **self._proc_percentiles(),
                   **self._input_rates(), **self._last_error(),
                   **{f"err:{k}": v for k, v in list(self.errors.items())},
                   **({"failing": ",".join(failing)} if failing else {}),
                   **({"warming": True} if self.warming else {}), **extra},
        )

    def _count_error(self, topic: str, kind: str) -> None:
        key = f"{topic}:{kind}"
        self.errors[key] = self.errors.get(key, 0) + 1

    def _mark_rates(self) -> None:
        self._rate_marks.append((time.monotonic(), dict(self.msgs_in)))

    def _input_rates(self) -> dict:
        """in_hz.<topic>: messages per second over the last two to three seconds (while run() runs)."""
        if not self._rate_marks:
            return {}
        t0, counts = self._rate_marks[0]
        dt = time.monotonic() - t0
        if dt < 0.5:
            return {}
        return {f"in_hz.{t}": round((n - counts.get(t, 0)) / dt, 2) for t, n in self.msgs_in.items()}

    def _last_error(self) -> dict:
        last = self.log.last_error
        if last is None:
            return {}
        text, when = last
        return {"last_error": text[:300], "last_error_age_s": round(self.log.clock() - when, 1)}

    def _proc_percentiles(self) -> dict:
        if not self._proc_ms:
            return {}
        times = sorted(self._proc_ms)
        return {"proc_p50_ms": times[len(times) // 2], "proc_p99_ms": times[min(len(times) - 1, int(0.99 * len(times)))]}

    def _declare_shell(self) -> None:
        robot, name = self.config.robot, self.name
        self.transport.queryable(status_key(robot, name), lambda _k: self.health().encode())
        self.transport.queryable(
            param_key(robot, name), lambda _k: msgpack.packb(self.params_report(), use_bin_type=True))
        self.transport.liveliness_token(alive_key(robot, name))

    # ------------------------------------------------------------------ parameters
    def params_report(self) -> dict:
        """The effective parameters: the profile block merged with the --param flags, as this
        process runs with them, with the seed and clock (what a stage replay needs)."""
        return {"service": self.name, "params": plain_value(self.config.params), "seed": self.config.seed,
                "clock": self.config.clock, "max_age_s": self.config.max_age_s, "pid": os.getpid(),
                "profile": self.config.profile or ""}

    def announce_params(self) -> None:
        """Publish the effective parameters as an Event "params" (at start, and on any change)."""
        self.publish("event", params_event(self.params_report(), self.now_ns(), self.name))

    # ------------------------------------------------------------------ restarts
    def launch_session(self) -> str | None:
        """An id of the launcher run this process belongs to (its pid, start time and profile),
        so that a restarted process can find what its predecessor left; None outside a launcher."""
        if self._session is False:
            self._session = launch_session(self.config)
        return self._session

    def checkpoint_path(self) -> str | None:
        session = self.launch_session()
        if session is None:
            return None
        return os.path.join(state_dir(), f"{self.config.robot}.{self.name}.{session}.json")

    def checkpoint(self, state: dict) -> None:
        """Keep `state` (JSON-able) where a restart of this service in the same launcher run finds
        it (load_checkpoint). Written to a temporary file and renamed, so a kill never leaves half."""
        path = self.checkpoint_path()
        if path is None:
            return
        try:
            os.makedirs(os.path.dirname(path), exist_ok=True)
            tmp = f"{path}.{os.getpid()}.tmp"
            with open(tmp, "w", encoding="utf-8") as fh:
                json.dump(state, fh)
            os.replace(tmp, path)
        except OSError as exc:
            self.log(logging.WARNING, "checkpoint", f"{self.name}: cannot write checkpoint {path}: {exc.strerror}")

    def load_checkpoint(self) -> dict | None:
        """The state the previous process of this service left in this launcher run, if any."""
        path = self.checkpoint_path()
        if path is None or not os.path.isfile(path):
            return None
        try:
            with open(path, "r", encoding="utf-8") as fh:
                state = json.load(fh)
        except (OSError, ValueError) as exc:
            self.logger.warning("%s: ignoring an unreadable checkpoint %s: %r", self.name, path, exc)
            return None
        self.restored = state if isinstance(state, dict) else None
        return self.restored

    def drop_checkpoint(self) -> None:
        path = self.checkpoint_path()
        if path is not None:
            try:
                os.remove(path)
            except OSError:
                pass

    def _enqueue(self, item: tuple) -> None:
        self._shell_queue.append(item)
        self._shell_wake.put(None)

    def _dispatcher(self, inp: _Input) -> Callable[[bytes], None]:
        """The work of one arrival of `inp`, with what it needs bound once: decode, refuse if
        stale, handle; the counting and timing come after the handler, off the message's path.
        Also sets inp.decode and inp.deliver, the two halves."""
        topic, decode, handler, check_age = inp.topic, inp.msg_type.decode, inp.handler, inp.check_age
        perf = time.perf_counter
        streaks = self._streaks

        def decode_one(payload: bytes):
            try:
                msg = decode(payload)
                stamp = msg.stamp
                if check_age and stamp > self._newest_stamp:  # (a goal from elsewhere may be on another clock)
                    self._newest_stamp = stamp
                return msg
            except Exception as exc:  # MessageError, or anything else a decoder lets through
                self.decode_errors += 1
                kind = exc.kind if isinstance(exc, MessageError) else type(exc).__name__
                self._count_error(topic, kind)
                self.log(logging.WARNING, f"decode:{topic}:{kind}",
                         f"{self.name}: dropped a bad {topic} message: {exc!r:.300}")
                return None

        def deliver(msg) -> None:
            if check_age and self.config.max_age_s > 0 and self._refuse_stale(topic, msg.stamp):
                return
            t0 = perf()
            try:
                handler(msg)
            except Exception as exc:  # one bad input must not stop the robot's pipeline
                self.handler_errors += 1
                kind = type(exc).__name__
                self._count_error(topic, f"handler:{kind}")
                streaks[topic] = streaks.get(topic, 0) + 1
                self.log(logging.ERROR, f"handler:{topic}:{kind}",
                         f"{self.name}: {topic} handler failed: {exc!r:.300}")
            else:
                if streaks.get(topic):
                    streaks[topic] = 0
            ms = (perf() - t0) * 1e3
            self.msgs_in[topic] = self.msgs_in.get(topic, 0) + 1
            self.last_proc_ms = ms
            if ms > self.max_proc_ms:
                self.max_proc_ms = ms
            self._proc_ms.append(ms)

        def dispatch(payload: bytes) -> None:
            msg = decode_one(payload)
            if msg is not None:
                deliver(msg)

        inp.decode, inp.deliver = decode_one, deliver
        return dispatch

    def _refuse_stale(self, topic: str, stamp: int) -> bool:
        """Count and refuse an input older than --max-age (it counts as received)."""
        age_s = (self.now_ns() - stamp) / 1e9
        if age_s <= self.config.max_age_s:
            return False
        self.msgs_in[topic] = self.msgs_in.get(topic, 0) + 1
        self.stale_drops += 1
        self.log(logging.WARNING, f"stale:{topic}",
                 f"{self.name}: refused a {topic} message {age_s:.3f} s old (max {self.config.max_age_s} s)")
        return True

    def _handle(self, item: tuple) -> None:
        """One inbox item: a message, the newest message of a latest-only topic, or a posted call.
        Nothing raised here leaves it: a failure is counted and logged, and the loop goes on."""
        kind, topic, content = item
        try:
            if kind == "msg":
                self._inputs[topic].dispatch(content)
            elif kind == "latest":
                with self._latest_lock:
                    msg = self._latest.pop(topic)
                self._inputs[topic].deliver(msg)
            elif kind == "call":
                content()
        except Exception as exc:
            self.handler_errors += 1
            name = topic or getattr(content, "__name__", "call")
            self._count_error(name, f"{kind}:{type(exc).__name__}")
            self.log(logging.ERROR, f"{kind}:{name}", f"{self.name}: {kind} {name} failed: {exc!r:.300}")


    def _run_timers(self) -> float:
        """Run due timers; return the seconds until the next one is due."""
        now = time.monotonic()
        wait = 0.1
        for timer in self._timers:
            period, due, fn = timer
            if now >= due:
                try:
                    fn()
                except Exception as exc:
                    self.handler_errors += 1
                    name = getattr(fn, "__name__", "timer")
                    self._count_error(name, f"timer:{type(exc).__name__}")
                    self.log(logging.ERROR, f"timer:{name}", f"{self.name}: timer {name} failed: {exc!r:.300}")
                timer[1] = max(due + period, now)
            wait = min(wait, max(0.0, timer[1] - now))
        return wait

    def _wait_linked(self) -> None:
        """At most 1.5 s: linked to every service alive, and, when a recorder runs, reached by its
        subscription. Linked is not enough for the recorder: its subscription may reach a new
        session a few milliseconds after the link and after the simulator's (a restarted motor's
        first zero then reached the wheels but not the recording). A key that no stage subscribes
        to (`link/probe`, never published on) is matched only by a subscriber of every key, such as
        the recorder's."""
        robot = self.config.robot
        deadline = time.monotonic() + 1.5
        self.transport.wait_connected(f"antnav/{robot}/alive/*", 1.5)
        if self.name != "recorder" and self.transport.alive(f"antnav/{robot}/alive/recorder", 0.3):
            self.transport.wait_matched(f"antnav/{robot}/link/probe", max(0.0, deadline - time.monotonic()))

    def run(self, duration_s: float | None = None) -> None:
        """Set up, then process inputs until stop() (or for `duration_s`), then tear down."""
        # a new session reaches the other services one by one: what it publishes before that (the
        # motor's first zero, the simulator's "resumed") would be lost for some of them
        if hasattr(self.transport, "wait_connected"):
            self._wait_linked()
        self.startup_mark("linked")
        self.setup()
        self.startup_mark("setup")
        self._declare_shell()
        self.startup_mark("token")
        self._start_warmup()
        self._watch_parent()
        self._mark_rates()
        self.every(1.0, self._mark_rates)
        self.announce_params()
        deadline = None if duration_s is None else time.monotonic() + duration_s
        self._shell_live = True
        self.running.set()
        try:
            while not self._stop.is_set():
                # one queued item, then the timers: a backlog must not hold a due timer back (the
                # motor's deadline stop is one); the lock is let go in between
                with self._shell_lock:
                    if self._shell_queue:
                        self._handle(self._shell_queue.popleft())
                    wait = self._run_timers()
                    more = bool(self._shell_queue)
                if deadline is not None:
                    left = deadline - time.monotonic()
                    if left <= 0:
                        break
                    wait = min(wait, left)
                if more:
                    continue
                try:
                    self._shell_wake.get(timeout=max(wait, 0.0005))
                except queue.Empty:
                    continue
                while True:  # the loop works until the queue is empty, so the other tokens are spent
                    try:
                        self._shell_wake.get_nowait()
                    except queue.Empty:
                        break
        finally:
            with self._shell_lock:
                self._shell_live = False
                self.running.clear()
                self.teardown()

    def _start_warmup(self) -> None:
        """Run warmup() on a thread of its own, holding the work lock: the service is alive and its
        inputs queue up meanwhile (handled in order once it is done), so a restart is back on the
        network without waiting for kernels that only its first input needs."""
        def warm() -> None:
            try:
                self.warmup()
            except Exception as exc:  # a kernel that cannot be prepared now is compiled on first use
                self.logger.warning("%s: warm-up failed: %r", self.name, exc)
            finally:
                self.startup_mark("warm")
                self.warming = False
                self._shell_lock.release()
            cpu = os.times()
            self.logger.info("%s: up (s since exec): %s; cpu %.2f s", self.name,
                             " ".join(f"{k} {v:.3f}" for k, v in self.startup), cpu.user + cpu.system)

        self.warming = True
        self._shell_lock.acquire()  # taken here, so that nothing is handled before the warm-up
        threading.Thread(target=warm, name=f"{self.name}-warmup", daemon=True).start()

    def _watch_parent(self) -> None:
        """Stop when the launcher that started this process is gone, so no service is orphaned.
        The launcher is watched by its pid and start time, not as the parent: a service's parent
        is the launcher's fork server, which lives on while any of its children does."""
        parent = os.environ.get("ANTNAV_PARENT_PID", "")
        if not parent.isdigit():
            return
        started = process_start(int(parent))

        def check() -> None:
            if started is None or process_start(int(parent)) != started:
                self.logger.warning("%s: launcher %s is gone; stopping", self.name, parent)
                self.stop()

        self.every(0.5, check)

    def drain(self, max_items: int = 100000) -> int:
        """Process what is queued now, without blocking (for tests over the in-memory transport)."""
        done = 0
        with self._shell_lock:
            while done < max_items and self._shell_queue:
                self._handle(self._shell_queue.popleft())
                done += 1
        return done

    def start_in_memory(self) -> "Service":
        """Declare everything without starting the loop; feed with the transport, then call drain()."""
        self.setup()
        self._declare_shell()
        self.warmup()
        return self

    # ------------------------------------------------------------------ entry points
    @classmethod
    def main(cls, config: ServiceConfig, transport: Transport, duration_s: float | None = None, **kwargs) -> "Service":
        """Run the service on a given transport until stopped (STYLE.md 7: callable by a test)."""
        svc = cls(config, transport, **kwargs)
        svc.run(duration_s=duration_s)
        return svc

    @classmethod
    def add_arguments(cls, parser) -> None:
        """Service-specific flags beyond the common ones."""

    @classmethod
    def from_args(cls, config: ServiceConfig, args, transport: Transport) -> "Service":
        return cls(config, transport)

    @classmethod
    def cli(cls, argv: Sequence[str] | None = None) -> int:
        """Program entry: parse flags, open Zenoh, run until SIGINT/SIGTERM, always close the session."""
        logging.basicConfig(level=os.environ.get("ANTNAV_LOG", "INFO"),
                            format="%(asctime)s %(name)s %(levelname)s %(message)s", stream=sys.stderr)
        imported = process_age_s()
        config, args = parse_service_args(cls.name, argv, cls.description, cls.add_arguments)
        tune_interpreter()
        try:
            transport = ZenohTransport(config)
            opened = process_age_s()
        except Exception as exc:  # an endpoint that cannot be listened on (a port in use), a bad config file
            text = (str(exc).strip().splitlines() or [type(exc).__name__])[-1]
            print(f"antnav {cls.name}: cannot open the Zenoh session (listen {', '.join(config.listen) or '-'}, "
                  f"connect {', '.join(config.connect) or '-'}): {text}", file=sys.stderr)
            return 2
        with transport:
            try:
                svc = cls.from_args(config, args, transport)
                svc.startup += [("imported", imported), ("session", opened)]
            except ConfigError as exc:
                print(f"antnav {cls.name}: {exc}", file=sys.stderr)
                return 2

            def on_signal(_sig, _frame):
                svc.stop()

            signal.signal(signal.SIGINT, on_signal)
            signal.signal(signal.SIGTERM, on_signal)
            try:
                svc.run()
            except ConfigError as exc:  # found while setting up: the same start would fail again
                text = str(exc)
                print(f"antnav {cls.name}: {text.removeprefix(cls.name + ': ')}", file=sys.stderr)
                return 2
            except Exception as exc:
                svc.logger.error("%s stopped on an error: %r", cls.name, exc)
                return 1
        return 0


def process_age_s() -> float:
    """Seconds since this process was started (from /proc; 0 where there is none)."""
    try:
        with open("/proc/self/stat", "rb") as fh:
            ticks = int(fh.read().rsplit(b")", 1)[-1].split()[19])
        return time.clock_gettime(time.CLOCK_BOOTTIME) - ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError, AttributeError):
        return 0.0


def tune_interpreter() -> None:
    """Settings for a service process: a short GIL switch interval, so that the loop thread takes
    over from a Zenoh callback thread quickly (the default 5 ms shows up in a hop's latency), and
    the start-up objects frozen out of the garbage collector, so that its pauses stay short."""
    import gc

    sys.setswitchinterval(0.0005)
    gc.collect()
    gc.freeze()


def state_dir() -> str:
    """Where checkpoints live: $ANTNAV_STATE_DIR, else a folder in /dev/shm (memory: a checkpoint is
    written many times a second, and a rename on a disk file system costs milliseconds), else in
    the temporary folder."""
    env = os.environ.get("ANTNAV_STATE_DIR")
    if env:
        return env
    base = "/dev/shm" if os.path.isdir("/dev/shm") and os.access("/dev/shm", os.W_OK) else tempfile.gettempdir()
    return os.path.join(base, "antnav-state")


def warming_services(transport: Transport, robot: str, timeout_s: float = 0.3) -> set[str]:
    """The services of `robot` whose warm-up still runs (alive, taking inputs, not handling them yet)."""
    out = set()
    for _key, payload in transport.query(f"antnav/{robot}/status/*", timeout_s=timeout_s):
        try:
            h = Health.decode(payload)
        except MessageError:
            continue
        if h.extra.get("warming"):
            out.add(h.service)
    return out


def process_start(pid: int) -> str | None:
    """A running process's start time (clock ticks since boot, from /proc), which tells it from a
    later process with the same pid; None when there is no such process or it has exited (a
    zombie). Without /proc, "" for a process that exists."""
    if not os.path.exists("/proc/self/stat"):
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return None
        except PermissionError:  # someone else's: it exists
            pass
        return ""
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            fields = fh.read().rsplit(b")", 1)[-1].split()
    except OSError:
        return None
    return None if fields[0] in (b"Z", b"X") else fields[19].decode()


def launch_session(config: ServiceConfig) -> str | None:
    """The launcher run a process belongs to: the launcher's pid (ANTNAV_PARENT_PID) and start
    time, the profile and the robot; None when no launcher started this process."""
    parent = os.environ.get("ANTNAV_PARENT_PID", "")
    if not parent.isdigit():
        return None
    started = process_start(int(parent)) or ""
    text = f"{parent}:{started}:{os.path.abspath(config.profile) if config.profile else ''}:{config.robot}"
    return hashlib.sha1(text.encode()).hexdigest()[:12]


def params_event(report: dict, stamp: int, source: str) -> Event:
    """The Event that carries a service's effective parameters (`Service.params_report`) into a
    recording: kind "params", data {"service", "params" (JSON), "seed", "clock", ...}."""
    data = {k: (json.dumps(v, sort_keys=True) if isinstance(v, (dict, list)) else v) for k, v in report.items()}
    return Event(stamp=max(0, int(stamp)), source=source, kind="params", severity="info",
                 text=f"parameters of {report.get('service', source)}", data=data)


def plain_value(value):
    """A parameter value as JSON can hold it: mappings with string keys, lists, numbers, strings,
    booleans and None as they are, anything else as its ``str``."""
    if isinstance(value, dict):
        return {str(k): plain_value(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain_value(v) for v in value]
    if isinstance(value, (int, float, str, bool)) or value is None:
        return value
    return str(value)


def memory_service(cls, bus, service_config: ServiceConfig | None = None, **kwargs) -> tuple[Service, MemoryTransport]:
    """A service of class `cls` on an in-memory bus, declared but not looping (for tests)."""
    transport = bus.transport()
    cfg = service_config or ServiceConfig(service=cls.name)
    svc = cls(cfg, transport, **kwargs)
    svc.start_in_memory()
    return svc, transport


def read_params_report(payload: bytes) -> dict | None:
    """The parameter report a service's param queryable answered (Service.params_report), or None
    for an answer that is no such report."""
    try:
        report = msgpack.unpackb(payload, raw=False)
    except Exception:  # msgpack raises several types for bytes that are not its format
        return None
    return report if isinstance(report, dict) else None
