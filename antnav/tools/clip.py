"""`antnav clip IN OUT [--start S] [--end S] [--topics ...]`: cut a time window out of a recording.

Keeps the messages whose log time lies in the window (seconds from the start of the file), with
their channels, schemas and the metadata, as a new indexed MCAP. Clips cut from the start of a
run keep every output's inputs, so `antnav replay --stage` can check them (recordings/).
Topics are given as `antnav replay` takes them: full keys, topic names (scan, sim/state) or key
patterns. A split recording is read as one; what a damaged input loses is said on stderr
(exit code 1), an input that cannot be read is exit code 2.
"""
from __future__ import annotations

import argparse
import os
import sys

from antnav.services.runtime.mcapfile import McapFileError, ReadStats, iter_messages, read_metadata
from antnav.services.runtime.mcapwriter import RecordingError, RecordingWriter, WriterOptions


def clip(src: str, dst: str, start_s: float = 0.0, end_s: float | None = None, topics=None,
         until: tuple[str, int] | None = None, stats: ReadStats | None = None) -> int:
    """Copy a window of `src` to `dst`; `until` = (topic suffix, n) stops after the n-th message on a
    topic ending with that suffix (e.g. ("cmd_vel", 40): the first 40 cycles of a run)."""
    from antnav.tools.replay import topic_selected

    if os.path.abspath(src) == os.path.abspath(dst):
        raise McapFileError("IN and OUT must be different files")
    meta = read_metadata(src, stats=stats)
    t0 = None
    kept = 0
    seen = 0
    with RecordingWriter(WriterOptions(path=dst), metadata=meta.get("antnav", {})) as out:
        for channel, message in iter_messages(src, stats=stats):
            if topics and not topic_selected(channel.topic, topics):
                continue
            t0 = message.log_time if t0 is None else t0
            rel = (message.log_time - t0) / 1e9
            if rel < start_s:
                continue
            if end_s is not None and rel > end_s:
                break
            out.write(channel.topic, message.data, message.log_time)
            kept += 1
            if until is not None and channel.topic.endswith("/" + until[0]):
                seen += 1
                if seen >= until[1]:
                    break
    return kept


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="antnav clip", description=__doc__.split("\n\n")[0])
    parser.add_argument("src")
    parser.add_argument("dst")
    parser.add_argument("--start", type=float, default=0.0)
    parser.add_argument("--end", type=float, default=None)
    parser.add_argument("--topics", nargs="*", default=None)
    parser.add_argument("--until", default=None, metavar="TOPIC:N",
                        help="stop after the N-th message on TOPIC (a key suffix, e.g. cmd_vel:40)")
    args = parser.parse_args(argv)
    until = None
    if args.until:
        topic, _, count = args.until.rpartition(":")
        if not topic or not count.isdigit():
            parser.error("--until: expected TOPIC:N, e.g. cmd_vel:40")
        until = (topic, int(count))
    stats = ReadStats()
    try:
        n = clip(args.src, args.dst, args.start, args.end, args.topics, until, stats)
    except (McapFileError, RecordingError) as exc:
        print(f"antnav clip: {exc}", file=sys.stderr)
        return 2
    print(f"{n} messages -> {args.dst}")
    if stats.problem_line():  # damage skipped, or an unfinished input read up to where it ends
        print(f"antnav clip: {stats.problem_line()}", file=sys.stderr)
    if stats.damaged:
        return 1
    if not n:
        print("antnav clip: no message in the window and topics asked for", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
