"""`antnav replay FILE`: republish a recording's payloads on their keys, with the original spacing.

  antnav replay FILE [--topics T ...] [--rate R | --max-speed] [--loop] [--start S] [--end S]
                     [--robot R] [--wait-for SERVICE ...] [common Zenoh flags]

Each message's payload goes out unchanged on its channel's key expression (with --robot R the
robot part of the key is rewritten to R) in log-time order. Message i is due at
t0 + (log_i - log_first) / R on the monotonic clock: every deadline is absolute, so sleeping
late once does not shift the rest (no drift), and a slow publish is caught up on the next
messages. --start / --end are seconds from the first message of the file.

Stamps: with --restamp on, every stamp field of a message (stamp, source_stamp, scan_stamp, ...)
is shifted by one offset, so that the first message goes out stamped "now" and live services,
which refuse inputs older than their --max-age, take the recording as current. The default
(auto) restamps a recording whose stamps are not current: one whose metadata states a time base
other than the wall clock (an import: `time_base` log or synthetic), or whose first stamp is
more than a minute away from now (a recording of another day, a lockstep run's simulated time).
--restamp off republishes the payloads exactly as recorded (for services run with --clock stamps).

Modes (every other flag then belongs to the mode):
  --stage S   re-run one stage on its recorded inputs and compare (antnav.tools.stage_replay);
  --run S,... run stages over the recorded inputs offline into a new recording
              (antnav.tools.offline).
"""
from __future__ import annotations

import argparse
import collections
import gc
import signal
import sys
import threading
import time
from dataclasses import dataclass
from typing import Callable, Iterator, Sequence

import msgspec

from antnav.messages import MessageError, decode_any
from antnav.messages.keys import PREFIX, alive_key, check_name
from antnav.services.runtime.config import ConfigError, add_common_args, config_from_args
from antnav.services.runtime.transport import keyexpr_matches

from antnav.services.runtime.mcapfile import McapFileError, ReadStats, iter_messages, read_metadata, read_summary


_READ_AHEAD = 10000  # messages read ahead of their deadline at most
_SLACK_NS = 2_000_000  # read ahead only while the next deadline is more than 2 ms away
_SPIN_NS = 1_000_000  # spin instead of sleeping for the last millisecond before a deadline


class ReplayError(ValueError):
    """A replay that cannot start: bad options, or a file with nothing to replay."""


@dataclass(frozen=True)
class ReplayOptions:
    """rate: speed factor (2 = twice as fast); None with max_speed. start_s / end_s: seconds from
    the file's first message (end None: to the end). topics: keys, topic names or key patterns."""

    path: str
    topics: tuple[str, ...] = ()
    rate: float = 1.0
    max_speed: bool = False
    loop: bool = False
    start_s: float = 0.0
    end_s: float | None = None
    robot: str | None = None

    def __post_init__(self):
        if not (self.rate > 0):
            raise ReplayError(f"--rate: must be > 0, got {self.rate}")
        if not (self.start_s >= 0):
            raise ReplayError(f"--start: must be >= 0 s, got {self.start_s}")
        if self.end_s is not None and not (self.end_s > self.start_s):
            raise ReplayError(f"--end: must be after --start ({self.start_s} s), got {self.end_s}")
        if self.robot is not None:
            try:
                check_name(self.robot, "robot")
            except ValueError as exc:
                raise ReplayError(f"--robot: {exc}") from None


def rewrite_robot(key: str, robot: str | None) -> str:
    """antnav/<old>/<topic> -> antnav/<robot>/<topic>; other keys unchanged."""
    if robot is None:
        return key
    parts = key.split("/", 2)
    if len(parts) == 3 and parts[0] == PREFIX:
        return f"{PREFIX}/{robot}/{parts[2]}"
    return key


def topic_selected(key: str, topics: Sequence[str]) -> bool:
    """A key is selected by its full name, its topic part (`scan`, `sim/lidar`), or a key pattern."""
    if not topics:
        return True
    parts = key.split("/", 2)
    topic = parts[2] if len(parts) == 3 else key
    return any(t == key or t == topic or keyexpr_matches(t, key) for t in topics)


def file_start_ns(path: str) -> int | None:
    """Log time of the first message of the file."""
    summary = read_summary(path)
    if summary is not None:
        return summary.statistics.message_start_time if summary.statistics.message_count else None
    for _channel, message in iter_messages(path):
        return message.log_time
    return None


def schedule(opts: ReplayOptions, stats: ReadStats | None = None) -> Iterator[tuple[int, str, bytes]]:
    """(log time offset from the first replayed message in ns, key to publish on, payload) in order."""
    first = file_start_ns(opts.path)
    if first is None:
        raise ReplayError(f"{opts.path}: no messages to replay")
    lo = first + int(round(opts.start_s * 1e9))
    hi = None if opts.end_s is None else first + int(round(opts.end_s * 1e9))
    base = None
    for channel, message in iter_messages(opts.path, stats=stats):
        t = message.log_time
        if t < lo or (hi is not None and t > hi):
            continue
        if not topic_selected(channel.topic, opts.topics):
            continue
        if base is None:
            base = t
        yield t - base, rewrite_robot(channel.topic, opts.robot), message.data


def replay(opts: ReplayOptions, publish: Callable[[str, bytes], None],
           stop: threading.Event | None = None, clock: Callable[[], int] = time.monotonic_ns,
           sleep: Callable[[float], None] = time.sleep, stats: ReadStats | None = None) -> dict:
    """Publish the selected messages with the original spacing / rate (or as fast as possible).

    Returns counts: messages, passes, elapsed_s, max_late_ms (how far behind a deadline a
    publish happened at worst).
    """
    stop = stop or threading.Event()
    sent = passes = 0
    max_late = 0
    t_start = clock()
    t0 = None
    while not stop.is_set():
        items = schedule(opts, stats)
        ahead: collections.deque = collections.deque()
        exhausted = False

        def pull() -> bool:
            nonlocal exhausted
            if exhausted:
                return False
            try:
                ahead.append(next(items))
                return True
            except StopIteration:
                exhausted = True
                return False

        if not pull():
            break  # nothing selected
        if t0 is None or opts.max_speed:
            t0 = clock()  # the clock starts once the first message is read, not before
        last_due = t0
        while ahead and not stop.is_set():
            offset, key, payload = ahead.popleft()
            if not ahead:
                pull()
            if not opts.max_speed:
                due = t0 + int(offset / opts.rate)
                # read ahead (chunks are decompressed as they are reached) while there is slack
                while len(ahead) < _READ_AHEAD and due - clock() > _SLACK_NS and pull():
                    pass
                # Sleep to just before the deadline, then spin to it: waking from a sleep on a busy
                # machine can take milliseconds, a process that is already running does not wait.
                # The spin is at most a tenth of the gap, so a fast replay does not burn a core.
                spin = min(_SPIN_NS, max(0, due - last_due) // 10)
                wait = due - spin - clock()
                if wait > 0:
                    sleep(wait / 1e9)
                while clock() < due:
                    pass
                late = clock() - due
                if late > max_late:
                    max_late = late
                last_due = due
            publish(key, payload)
            sent += 1
        passes += 1
        if not opts.loop:
            break
        t0 = last_due  # the next pass starts where this one ended
    return {"messages": sent, "passes": passes, "elapsed_s": (clock() - t_start) / 1e9,
            "max_late_ms": max_late / 1e6}


def _wait_for(transport, robot: str, services: Sequence[str], timeout_s: float) -> list[str]:
    """Wait until each service's liveliness token is seen; return the ones still missing."""
    deadline = time.monotonic() + timeout_s
    missing = list(services)
    while missing and time.monotonic() < deadline:
        missing = [s for s in missing if not transport.alive(alive_key(robot, s), timeout_s=0.5)]
        if missing:
            time.sleep(0.05)
    return missing


def _declared_publishers(transport, opts: ReplayOptions, settle_s: float = 0.5) -> Callable[[str, bytes], None]:
    """Declare a publisher for every key of the replay before the clock starts: the first put on an
    undeclared key costs a declaration and a route computation (milliseconds), which would otherwise
    delay the first message of each topic."""
    import zenoh

    publishers = {}
    for _offset, key, _payload in schedule(opts):
        if key not in publishers:
            publishers[key] = transport.session.declare_publisher(
                key, congestion_control=zenoh.CongestionControl.BLOCK)
    # Give the declarations a moment to reach the subscribers (at most `settle_s`; keys nobody
    # subscribes to never match, so this is bounded rather than waited out).
    deadline = time.monotonic() + settle_s
    while time.monotonic() < deadline and not all(p.matching_status.matching for p in publishers.values()):
        time.sleep(0.01)

    def publish(key: str, payload: bytes) -> None:
        publishers[key].put(payload)

    return publish


def restamped(msg, shift_ns: int):
    """The message with every non-zero stamp field moved by `shift_ns` (zero means "none")."""
    changes = {f.name: getattr(msg, f.name) + shift_ns for f in msgspec.structs.fields(msg)
               if f.name.endswith("stamp") and getattr(msg, f.name) > 0}
    return msgspec.structs.replace(msg, **changes)


def restamping(publish: Callable[[str, bytes], None], now_ns: Callable[[], int]) -> Callable[[str, bytes], None]:
    """A publish that restamps every message that decodes, by the offset that makes the first one
    "now"; a payload that does not decode goes out as it is."""
    shift: list[int] = []

    def publish_restamped(key: str, payload: bytes) -> None:
        try:
            msg = decode_any(payload)
        except MessageError:
            publish(key, payload)
            return
        if not shift:
            shift.append(now_ns() - msg.stamp)
        publish(key, restamped(msg, shift[0]).encode())

    return publish_restamped


def _first_stamp(path: str) -> int | None:
    """The stamp of the recording's first message that decodes."""
    for _channel, message in iter_messages(path):
        try:
            return decode_any(message.data).stamp
        except MessageError:
            continue
    return None


def _robot_of_file(path: str) -> str | None:
    for channel, _message in iter_messages(path):
        parts = channel.topic.split("/", 2)
        if len(parts) == 3 and parts[0] == PREFIX:
            return parts[1]
        return None
    return None


def build_parser() -> argparse.ArgumentParser:
    modes = __doc__[__doc__.index("Modes"):]
    parser = argparse.ArgumentParser(prog="antnav replay", description=__doc__.splitlines()[0], epilog=modes,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("file", metavar="FILE")
    parser.add_argument("--topics", nargs="+", default=[], metavar="T",
                        help="only these keys, topic names (scan, odom) or key patterns")
    speed = parser.add_mutually_exclusive_group()
    speed.add_argument("--rate", type=float, default=1.0, metavar="R", help="speed factor (default 1)")
    speed.add_argument("--max-speed", action="store_true", help="publish as fast as possible")
    parser.add_argument("--loop", action="store_true", help="start again at the end, until interrupted")
    parser.add_argument("--start", type=float, default=0.0, metavar="S", help="skip the first S seconds")
    parser.add_argument("--end", type=float, default=None, metavar="S", help="stop S seconds into the file")
    parser.add_argument("--wait-for", action="append", default=[], metavar="SERVICE",
                        help="wait until this service of the target robot is alive before starting")
    parser.add_argument("--wait-timeout", type=float, default=10.0, metavar="S")
    parser.add_argument("--restamp", choices=("auto", "on", "off"), default="auto",
                        help="shift the stamps to now (auto: for recordings not on the wall clock, e.g. imports)")
    add_common_args(parser)
    parser.set_defaults(robot=None)  # --robot here rewrites the keys; absent: keys as recorded
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--stage" in argv:
        from antnav.tools import stage_replay  # the stage mode lives in its own module

        return stage_replay.main(argv)
    if "--run" in argv:
        from antnav.tools import offline

        return offline.main(argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        opts = ReplayOptions(path=args.file, topics=tuple(args.topics), rate=args.rate, max_speed=args.max_speed,
                             loop=args.loop, start_s=args.start, end_s=args.end, robot=args.robot)
        robot = args.robot or _robot_of_file(args.file) or "antnav"
        args.robot = robot
        config = config_from_args("replay", args)
    except (ReplayError, ConfigError, McapFileError, OSError) as exc:
        print(f"antnav replay: {exc}", file=sys.stderr)
        return 2
    summary = read_summary(args.file)
    if summary is None:
        print(f"antnav replay: {args.file} has no summary; replaying its complete chunks in file order "
              f"(run antnav recover for an indexed copy)", file=sys.stderr)
    time_base = read_metadata(args.file, summary).get("antnav", {}).get("time_base", "wall")
    first = _first_stamp(args.file)
    stale = first is not None and abs(time.time_ns() - first) > 60e9
    restamp = args.restamp == "on" or (args.restamp == "auto" and (time_base != "wall" or stale))
    if restamp:
        print(f"stamps shifted to now (time base {time_base}, first stamp "
              f"{'not current' if stale else 'current'}; --restamp off keeps them)", flush=True)
    stats = ReadStats()
    from antnav.services.runtime.service import tune_interpreter
    from antnav.services.runtime.transport import ZenohTransport

    stop = threading.Event()

    def on_signal(_sig, _frame):
        stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    tune_interpreter()
    with ZenohTransport(config) as transport:
        missing = _wait_for(transport, robot, args.wait_for, args.wait_timeout)
        if missing:
            print(f"antnav replay: not alive after {args.wait_timeout} s: {', '.join(missing)}", file=sys.stderr)
            return 1
        try:
            publish = _declared_publishers(transport, opts)
            if restamp:
                publish = restamping(publish, time.time_ns)
            # Everything alive now (modules, the session) stays alive: keep it out of the garbage
            # collector's full passes, which otherwise stall a publish by milliseconds.
            gc.freeze()
            result = replay(opts, publish, stop=stop, stats=stats)
        except (ReplayError, McapFileError) as exc:
            print(f"antnav replay: {exc}", file=sys.stderr)
            return 2
    print(f"replayed {result['messages']} messages in {result['elapsed_s']:.3f} s "
          f"({result['passes']} pass{'es' if result['passes'] != 1 else ''}, "
          f"worst lateness {result['max_late_ms']:.2f} ms)", flush=True)
    if stats.damaged:  # what could be read was replayed; say what could not
        print(f"antnav replay: {stats.problem_line()}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
