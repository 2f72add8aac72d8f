"""The recorder service (`antnav record OUT.mcap`, or the `recorder` service of a launch profile).

It subscribes to everything under ``antnav/<robot>/**`` with one raw subscription (payloads of
every type, not decoded), and writes MCAP through antnav.services.runtime.mcapwriter. The Zenoh callback
only stamps the receive time and appends to a bounded queue; a writer thread of its own empties
the queue, writes, closes a chunk and flushes the file every `flush_period_s`, and rolls split
files. When the queue is full a sample is dropped and counted, never silently: the counts
(received, written, dropped, unknown) are in the Health report's extra, logged when drops
happen, and printed at exit; the messages written per topic are the report's `msgs_in`, so that
`antnav sim` can tell when everything the services sent is in the file (antnav/stack/sim.py).

Parameters (profile ``services.recorder.params``, or flags, the flags winning):
  path            output file (the positional OUT of `antnav record`)
  split_size      start a new file every this many MB (--split-size)
  split_duration  start a new file every this many seconds (--split-duration)
  flush_period    seconds between flushes (--flush-period, default 0.5)
  queue           most samples waiting for the writer (--queue, default 20000)
  duration        stop after this many seconds (--duration)
  compression     zstd (default), lz4 or none
  overwrite       replace an existing recording (--overwrite; default: refuse)

Recording safety (docs/recording.md):
  - an existing recording is never overwritten unless asked (--overwrite, which also removes
    its further parts);
  - a recorder holds a lock on its path (OUT.lock, an flock that dies with the process), so a
    second recorder on the same path is refused and the first one's file stays intact;
  - a recorder restarted by its launcher (same launcher run, the previous holder dead) goes on in
    the next part of the recording, OUT.1.mcap, OUT.2.mcap ..., which every tool reads with OUT
    as one recording;
  - the effective parameters of every service are in the recording: each service announces
    them at start (Event "params"), and the recorder asks every service it sees come alive
    (its param queryable) and writes the answer the same way, so a recording that starts after
    a service, or a new part after a restart, still holds them.
"""
from __future__ import annotations

import collections
import datetime as _dt
import fcntl
import importlib.metadata
import json
import logging
import os
import platform
import queue as _queue
import socket
import sys
import threading
import time
from dataclasses import asdict, dataclass
from typing import Any, Sequence


from antnav.messages.keys import param_key, robot_wildcard, split_key, topic_key
from antnav.services.runtime import ConfigError, Service, ServiceConfig
from antnav.services.runtime.mcapfile import parts_of
from antnav.services.runtime.service import launch_session, params_event, plain_value, read_params_report
from antnav.services.runtime.transport import Transport

from antnav.services.runtime.mcapwriter import RecordingError, RecordingWriter, WriterOptions

_SHELL_KEYS = ("alive", "status", "param")


@dataclass(frozen=True)
class RecorderParams:
    """What the recorder writes and how; validated before anything is opened."""

    path: str
    split_size_mb: float | None = None
    split_duration_s: float | None = None
    flush_period_s: float = 0.5
    queue: int = 20000
    duration_s: float | None = None
    compression: str = "zstd"
    overwrite: bool = False

    def __post_init__(self):
        if not isinstance(self.path, str) or not self.path:
            raise ConfigError("recorder: an output path is required (OUT, or param path)")
        if self.split_size_mb is not None and not (self.split_size_mb > 0):
            raise ConfigError(f"--split-size: must be > 0 MB, got {self.split_size_mb}")
        if self.split_duration_s is not None and not (self.split_duration_s > 0):
            raise ConfigError(f"--split-duration: must be > 0 s, got {self.split_duration_s}")
        if not (0 < self.flush_period_s <= 60):
            raise ConfigError(f"--flush-period: must be in (0, 60] s, got {self.flush_period_s}")
        if isinstance(self.queue, bool) or not isinstance(self.queue, int) or self.queue < 1:
            raise ConfigError(f"--queue: must be a positive integer, got {self.queue!r}")
        if self.duration_s is not None and not (self.duration_s > 0):
            raise ConfigError(f"--duration: must be > 0 s, got {self.duration_s}")
        if self.compression not in ("zstd", "lz4", "none"):
            raise ConfigError(f"compression: {self.compression!r} is not one of zstd, lz4, none")
        if not isinstance(self.overwrite, bool):
            raise ConfigError(f"overwrite: must be true or false, got {self.overwrite!r}")

    def writer_options(self, first_part: int = 0) -> WriterOptions:
        size = None if self.split_size_mb is None else max(4096, int(self.split_size_mb * 1024 * 1024))
        return WriterOptions(path=self.path, split_size_bytes=size, split_duration_s=self.split_duration_s,
                             compression=self.compression, first_part=first_part, overwrite=False)

    @classmethod
    def from_sources(cls, config: ServiceConfig, args: Any = None) -> "RecorderParams":
        """Profile parameters first, then the flags that were given; an unknown parameter is an error."""
        p = config.params
        unknown = sorted(set(p) - set(PARAM_NAMES))
        if unknown:
            raise ConfigError(f"recorder: unknown parameter(s) {', '.join(unknown)}; known: {', '.join(PARAM_NAMES)}")

        def pick(flag: str | None, param: str, default, cast):
            value = getattr(args, flag, None) if args is not None and flag else None
            if value is None:
                value = p.get(param, default)
            if value is None:
                return None
            try:
                return cast(value)
            except (TypeError, ValueError):
                what = {float: "a number", str: "a string", _integer: "an integer",
                        _boolean: "true or false"}.get(cast, cast.__name__)
                raise ConfigError(f"recorder: {param} = {value!r} is not {what}") from None

        return cls(
            path=pick("out", "path", "", str),
            split_size_mb=pick("split_size", "split_size", None, float),
            split_duration_s=pick("split_duration", "split_duration", None, float),
            flush_period_s=pick("flush_period", "flush_period", 0.5, float),
            queue=pick("queue", "queue", 20000, _integer),
            duration_s=pick("duration", "duration", None, float),
            compression=pick("compression", "compression", "zstd", str),
            overwrite=bool(getattr(args, "overwrite", False)) or pick(None, "overwrite", False, _boolean),
        )


PARAM_NAMES = ("compression", "duration", "flush_period", "overwrite", "path", "queue", "split_duration",
               "split_size")


def _integer(value) -> int:
    if isinstance(value, bool) or (isinstance(value, float) and not value.is_integer()):
        raise ValueError(value)
    return int(value)


def _boolean(value) -> bool:
    if not isinstance(value, bool):
        raise ValueError(value)
    return value


class RecordingLock:
    """The claim of one recorder on one recording: an flock on OUT.lock, released by the kernel
    when the process dies, holding who took it (pid, host, launcher run, time) for the next one."""

    def __init__(self, path: str, session: str | None):
        self.path = os.path.abspath(path) + ".lock"
        self.previous: dict = {}
        folder = os.path.dirname(self.path)
        try:
            os.makedirs(folder, exist_ok=True)
            self._fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise RecordingError(f"cannot create the lock {self.path!r}: {exc.strerror}") from None
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = self._read()
            os.close(self._fd)
            who = f"pid {holder.get('pid', '?')} on {holder.get('host', '?')}" if holder else "another process"
            raise RecordingError(f"{path!r} is being recorded by another recorder ({who}); pick another path") from None
        self.previous = self._read()
        info = {"pid": os.getpid(), "host": socket.gethostname(), "session": session, "started_ns": time.time_ns()}
        os.ftruncate(self._fd, 0)
        os.pwrite(self._fd, json.dumps(info).encode(), 0)

    @staticmethod
    def holder(path: str) -> dict | None:
        """Who holds the lock on `path` now (pid, host, ...), or None: a look that changes nothing."""
        lock_path = os.path.abspath(path) + ".lock"
        try:
            fd = os.open(lock_path, os.O_RDONLY)
        except OSError:
            return None
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                raw = os.pread(fd, 4096, 0)
                try:
                    info = json.loads(raw.decode()) if raw.strip() else {}
                except ValueError:
                    info = {}
                return info if isinstance(info, dict) else {}
            fcntl.flock(fd, fcntl.LOCK_UN)
            return None
        finally:
            os.close(fd)

    def _read(self) -> dict:
        try:
            raw = os.pread(self._fd, 4096, 0)
            data = json.loads(raw.decode()) if raw.strip() else {}
            return data if isinstance(data, dict) else {}
        except (OSError, ValueError):
            return {}

    def release(self) -> None:
        if self._fd is None:
            return
        try:
            os.remove(self.path)
        except OSError:
            pass
        os.close(self._fd)  # closing the descriptor lets go of the flock
        self._fd = None


def first_part_for(params: "RecorderParams", lock: RecordingLock, session: str | None) -> int:
    """Where this recorder starts writing: part 0 of a new recording, the next part of the
    recording its predecessor in the same launcher run left (a restart), or a refusal."""
    parts = [p for p in parts_of(params.path) if os.path.exists(p)]
    if not parts:
        return 0
    if session is not None and lock.previous.get("session") == session:
        return len(parts)  # a restart: continue the recording in its next part (overwrite or not)
    if params.overwrite:
        for p in parts:
            os.remove(p)
        return 0
    left = " (left by a recorder that did not finish: `antnav recover` can index it)" if lock.previous else ""
    raise RecordingError(f"{params.path!r} exists{left}; not overwriting it (ask for --overwrite, or pick another "
                         f"name)")


def _version(dist: str) -> str:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


class Recorder(Service):
    """Records every data key of the robot to MCAP on a writer thread of its own."""

    name = "recorder"
    description = "Record everything under antnav/<robot>/ to MCAP."

    def __init__(self, config: ServiceConfig, transport: Transport, params: RecorderParams | None = None,
                 clock=None):
        super().__init__(config, transport, clock=clock)
        self.params = params if params is not None else RecorderParams.from_sources(config)
        self._queue: collections.deque = collections.deque()
        self._count_lock = threading.Lock()
        self._writer_done = threading.Event()
        self._asking_done = threading.Event()  # set first at teardown: no parameter report after the drain
        self._ask_thread: threading.Thread | None = None
        self._wakeup = threading.Event()  # set by the callback when the writer may be asleep
        self._writer_thread: threading.Thread | None = None
        self._subscription = None
        self._writer: RecordingWriter | None = None
        self.received = 0
        self.dropped = 0
        self.skipped = 0  # shell keys (alive/status/param) seen on the wildcard and left out
        self.peak_queue = 0
        self.write_error = ""
        self.paths: list[str] = []
        self.lock: RecordingLock | None = None
        self.first_part = 0
        self.params_written = 0  # parameter reports of services written into the recording
        self._asks: _queue.SimpleQueue = _queue.SimpleQueue()  # services whose parameters to ask for

    # ------------------------------------------------------------------ metadata
    def recording_metadata(self) -> dict[str, str]:
        """The `antnav` metadata record: what produced this file, with which configuration."""
        profile_text = ""
        if self.config.profile:
            try:
                with open(self.config.profile, "r", encoding="utf-8") as fh:
                    profile_text = fh.read()
            except OSError as exc:
                profile_text = f"(cannot read {self.config.profile}: {exc.strerror})"
        start = self._wall()
        return {
            "robot": self.config.robot,
            "start_time_ns": str(start),
            "start_time": _dt.datetime.fromtimestamp(start / 1e9, tz=_dt.timezone.utc).isoformat(),
            "profile_path": self.config.profile or "",
            "profile": profile_text,
            "params": json.dumps({k: plain_value(v) for k, v in self.config.params.items()}, sort_keys=True),
            "recorder": json.dumps(asdict(self.params), sort_keys=True),
            "antnav_version": _version("antnav"),
            "python_version": platform.python_version(),
            "zenoh_version": _version("eclipse-zenoh"),
            "mcap_version": _version("mcap"),
            "host": platform.node(),
        }

    # ------------------------------------------------------------------ the shell
    def setup(self) -> None:
        session = launch_session(self.config)
        try:
            self.lock = RecordingLock(self.params.path, session)
        except RecordingError as exc:  # a path another recorder holds: refused, like a bad argument
            raise ConfigError(str(exc)) from None
        try:
            self.first_part = first_part_for(self.params, self.lock, session)
            self._writer = RecordingWriter(self.params.writer_options(self.first_part),
                                           metadata=self.recording_metadata())
        except RecordingError as exc:
            self.lock.release()
            raise ConfigError(str(exc)) from None
        except BaseException:
            self.lock.release()
            raise
        self.paths = list(self._writer.paths)
        self._writer_thread = threading.Thread(target=self._write_loop, name="recorder-writer", daemon=True)
        self._writer_thread.start()
        self._subscription = self.transport.subscribe(robot_wildcard(self.config.robot), self._on_sample)
        self._ask_thread = threading.Thread(target=self._ask_loop, name="recorder-params", daemon=True)
        self._ask_thread.start()
        self.transport.watch_alive(f"antnav/{self.config.robot}/alive/*", self._on_alive)
        self.logger.info("recording %s to %s", robot_wildcard(self.config.robot), self.paths[0])

    # ------------------------------------------------------------------ parameters of the services
    def _on_alive(self, key: str, alive: bool) -> None:
        """A service came alive (or was alive when this recorder started): ask for its parameters."""
        if alive:
            self._asks.put(key.rsplit("/", 1)[-1])

    def _ask_loop(self) -> None:
        """On a thread of its own (a query waits for its answer): each service's effective
        parameters, from its param queryable, written into the recording as an Event "params"."""
        robot = self.config.robot
        key = topic_key(robot, "event")
        while not self._asking_done.is_set():
            try:
                name = self._asks.get(timeout=0.2)
            except _queue.Empty:
                continue
            try:
                replies = self.transport.query(param_key(robot, name), timeout_s=1.0)
            except Exception as exc:  # a session closing, a service gone again
                self.log(logging.INFO, "params", f"recorder: no parameters from {name}: {exc!r}")
                continue
            for _key, payload in replies:
                report = read_params_report(payload)
                if report is None:
                    continue
                try:
                    payload = params_event(report, self._wall(), str(report.get("service", name))).encode()
                except Exception:  # an answer that is no parameter report
                    continue
                self._queue.append((key, payload, self._wall()))
                self.params_written += 1
                self._wakeup.set()

    def _on_sample(self, key: str, payload: bytes) -> None:
        """On the transport's thread: stamp, count, enqueue. Nothing else (DESIGN.md)."""
        recv = self._wall()
        with self._count_lock:
            self.received += 1
            if len(self._queue) >= self.params.queue:
                self.dropped += 1
                return
        self._queue.append((key, payload, recv))
        if not self._wakeup.is_set():  # a plain read; the lock of set() only when the writer sleeps
            self._wakeup.set()

    def _write_loop(self) -> None:
        writer = self._writer
        period = self.params.flush_period_s
        next_flush = time.monotonic() + period
        reported_drops = 0
        queue = self._queue
        try:
            while True:
                try:
                    key, payload, recv = queue.popleft()
                except IndexError:
                    if self._writer_done.is_set():
                        break
                    self._wakeup.clear()
                    if not queue:  # checked after clear(): a sample appended before it is seen here
                        self._wakeup.wait(max(0.0, next_flush - time.monotonic()))
                else:
                    depth = len(queue) + 1
                    if depth > self.peak_queue:
                        self.peak_queue = depth
                    topic = self._data_topic(key)
                    if topic is None:
                        self.skipped += 1
                    else:
                        writer.write(key, payload, recv)
                        self.msgs_in[topic] = self.msgs_in.get(topic, 0) + 1
                now = time.monotonic()
                if now >= next_flush:
                    writer.flush()
                    self.paths = list(writer.paths)
                    next_flush = max(next_flush + period, now)
                    if self.dropped != reported_drops:
                        self.log(logging.WARNING, "dropped",
                                 f"recorder: {self.dropped - reported_drops} samples dropped, queue full "
                                 f"(--queue {self.params.queue}); {self.dropped} in all")
                        reported_drops = self.dropped
        except Exception as exc:  # a disk that is full or gone (RecordingError), or a fault here
            self.write_error = str(exc) if isinstance(exc, RecordingError) else repr(exc)
            self.state = "error"
            self.logger.error("recorder: writing stopped: %s; stopping the service", self.write_error)
            self.stop()
        finally:
            try:
                self.paths = writer.close()
            except RecordingError as exc:
                self.write_error = self.write_error or str(exc)
                self.state = "error"

    @staticmethod
    def _data_topic(key: str) -> str | None:
        """The topic a key carries, None for the shell's keys (liveliness, status, parameters); a key
        that is no antnav key is recorded as it is, under its own name."""
        try:
            _robot, topic = split_key(key)
        except ValueError:
            return key
        return None if topic.split("/", 1)[0] in _SHELL_KEYS else topic

    def run(self, duration_s: float | None = None) -> None:
        super().run(duration_s=duration_s if duration_s is not None else self.params.duration_s)

    def teardown(self) -> None:
        """Stop taking samples, let the writer empty the queue, close the file(s), report."""
        if self._subscription is not None:
            try:
                self._subscription.undeclare()
            except Exception:
                pass  # the session may already be closing; the queue is drained either way
            self._subscription = None
        self._asking_done.set()  # a report the asker is still waiting for is queued before the drain
        if self._ask_thread is not None:
            self._ask_thread.join(timeout=3.0)
        self._writer_done.set()
        self._wakeup.set()
        if self._writer_thread is not None:
            self._writer_thread.join()
        if self.lock is not None:
            self.lock.release()
        print(self.summary_line(), flush=True)

    @property
    def written(self) -> int:
        return self._writer.written if self._writer is not None else 0

    def summary_line(self) -> str:
        w = self._writer
        files = ", ".join(self.paths)
        return (f"recorder: received {self.received}, written {self.written}, dropped {self.dropped}, "
                f"unknown {w.unknown if w else 0}, {w.bytes_written if w else 0} bytes in {files}"
                + (f"; error: {self.write_error}" if self.write_error else ""))

    def health_extra(self) -> dict:
        w = self._writer
        return {
            "received": self.received, "written": self.written, "dropped": self.dropped,
            "unknown": w.unknown if w else 0, "skipped": self.skipped, "queued": len(self._queue),
            "peak_queue": self.peak_queue, "bytes": w.bytes_written if w else 0,
            "files": len(self.paths), "path": self.paths[-1] if self.paths else "",
            "first_part": self.first_part, "params_written": self.params_written,
            "error": self.write_error,
        }

    # ------------------------------------------------------------------ entry points
    @classmethod
    def add_arguments(cls, parser) -> None:
        g = parser.add_argument_group("recorder")
        g.add_argument("out", nargs="?", default=None, metavar="OUT",
                       help="output MCAP file (default: param path of the profile)")
        g.add_argument("--split-size", type=float, default=None, metavar="MB",
                       help="go on in a new file OUT.1.mcap, OUT.2.mcap ... every MB megabytes")
        g.add_argument("--split-duration", type=float, default=None, metavar="S",
                       help="start a new file every S seconds")
        g.add_argument("--flush-period", type=float, default=None, metavar="S",
                       help="close the chunk and flush the file every S seconds (default 0.5)")
        g.add_argument("--queue", type=int, default=None, metavar="N",
                       help="most samples waiting for the writer before drops (default 20000)")
        g.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S seconds")
        g.add_argument("--overwrite", action="store_true",
                       help="replace OUT (and its further parts) if it exists (default: refuse)")

    @classmethod
    def cli(cls, argv: Sequence[str] | None = None) -> int:
        """The recorder as a program: run as every service (whose shell tunes the GIL switch interval
        and the collector, which matters here: receive times are taken on the Zenoh thread, and
        a 5 ms switch interval would go into the log times)."""
        try:
            return super().cli(argv)
        except (ConfigError, RecordingError) as exc:  # raised before the loop: no path, cannot open
            print(f"antnav record: error: {exc}", file=sys.stderr)
            return 2

    @classmethod
    def from_args(cls, config: ServiceConfig, args, transport: Transport) -> "Recorder":
        return cls(config, transport, params=RecorderParams.from_sources(config, args))


def main(argv: Sequence[str] | None = None) -> int:
    """`antnav record OUT.mcap [flags]`."""
    return Recorder.cli(argv)


if __name__ == "__main__":
    sys.exit(main())
