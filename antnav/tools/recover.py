"""`antnav recover IN OUT`: an indexed copy of everything complete in a damaged or unfinished MCAP file.

The input is read front to back (antnav.services.runtime.mcapfile.scan_records): every complete record
and every intact chunk is kept, and the scan stops cleanly at the first record that is cut
short or damaged. The output is a valid MCAP file with a summary (schemas, channels, messages
with their log and publish times and sequence numbers, metadata and attachments).
"""
from __future__ import annotations

import argparse
import itertools
import os
import sys
from dataclasses import dataclass, field
from typing import Iterator, Sequence


from antnav.services.runtime.mcapfile import (Attachment, Channel, Header, McapFileError, Message, Metadata, Schema,
                                      ScanReport, scan_records)
from antnav.services.runtime.mcapwriter import CompressionType, Writer

_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
COMPRESSIONS = sorted(_COMPRESSION)  # the --compression choices of every rewrite


class RecoverError(ValueError):
    """Recovery cannot start: same input and output, or an input that is not MCAP."""


@dataclass
class RecoverResult:
    source: str
    output: str
    report: ScanReport
    messages: int = 0
    metadata: int = 0
    attachments: int = 0
    per_topic: dict[str, int] = field(default_factory=dict)
    first_log_ns: int = 0
    last_log_ns: int = 0
    orphans: int = 0  # messages whose channel record was not in the kept part (cannot be placed)

    def lines(self) -> list[str]:
        r = self.report
        out = [f"recovered {self.output} from {self.source}",
               f"kept:  {self.messages} messages in {r.chunks} complete chunks, {self.metadata} metadata, "
               f"{self.attachments} attachments; {r.good_bytes} of {r.size} bytes"]
        if self.messages:
            out.append(f"       log time span {(self.last_log_ns - self.first_log_ns) / 1e9:.3f} s")
        for topic, count in sorted(self.per_topic.items()):
            out.append(f"       {topic}: {count}")
        if r.complete:
            out.append("lost:  nothing (the input was complete)")
        else:
            out.append(f"lost:  {r.lost_bytes} bytes after byte {r.good_bytes}: {r.stop_reason}")
        if self.orphans:
            out.append(f"lost:  {self.orphans} messages whose channel record was missing")
        return out


def start_rewrite(source: str, output: str, compression: str) -> tuple[CompressionType, ScanReport, Iterator]:
    """What every rewrite of a recording (recover, export) starts with: its options checked, and the
    records of `source` as recover keeps them (the report fills in as they are read). RecoverError
    for a bad option, IN = OUT, or an input that is not MCAP."""
    if compression not in _COMPRESSION:
        raise RecoverError(f"compression: {compression!r} is not one of {', '.join(_COMPRESSION)}")
    if os.path.abspath(source) == os.path.abspath(output):
        raise RecoverError("IN and OUT must be different files")
    report = ScanReport(source)
    records = scan_records(source, report)
    try:
        first = next(records)
    except StopIteration:
        return _COMPRESSION[compression], report, iter(())
    except McapFileError as exc:
        raise RecoverError(str(exc)) from None
    return _COMPRESSION[compression], report, itertools.chain([first], records)


def recover(source: str, output: str, compression: str = "zstd") -> RecoverResult:
    """Copy every complete record of `source` into a new, indexed `output`."""
    kind, report, records = start_rewrite(source, output, compression)
    first = next(records, None)
    result = RecoverResult(source=source, output=output, report=report)
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    topics: dict[int, str] = {}  # new channel id -> topic
    with open(output, "wb") as fh:
        writer = Writer(fh, compression=kind)
        profile, library = "", "antnav-recover"
        if isinstance(first, Header):
            profile = first.profile
            first = None
        writer.start(profile=profile, library=library)

        def take(rec):
            if isinstance(rec, Schema):
                if rec.id not in schema_ids:
                    schema_ids[rec.id] = writer.register_schema(rec.name, rec.encoding, rec.data)
            elif isinstance(rec, Channel):
                if rec.id not in channel_ids:
                    sid = schema_ids.get(rec.schema_id, 0) if rec.schema_id else 0
                    channel_ids[rec.id] = writer.register_channel(rec.topic, rec.message_encoding, sid,
                                                                  dict(rec.metadata))
                    topics[channel_ids[rec.id]] = rec.topic
            elif isinstance(rec, Message):
                cid = channel_ids.get(rec.channel_id)
                if cid is None:
                    result.orphans += 1
                    return
                writer.add_message(cid, rec.log_time, rec.data, rec.publish_time, rec.sequence)
                topic = topics[cid]
                result.per_topic[topic] = result.per_topic.get(topic, 0) + 1
                if result.messages == 0:
                    result.first_log_ns = result.last_log_ns = rec.log_time
                result.first_log_ns = min(result.first_log_ns, rec.log_time)
                result.last_log_ns = max(result.last_log_ns, rec.log_time)
                result.messages += 1
            elif isinstance(rec, Metadata):
                writer.add_metadata(rec.name, dict(rec.metadata))
                result.metadata += 1
            elif isinstance(rec, Attachment):
                writer.add_attachment(rec.create_time, rec.log_time, rec.name, rec.media_type, rec.data)
                result.attachments += 1

        if first is not None:
            take(first)
        for rec in records:
            take(rec)
        writer.finish()
    return result


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="antnav recover", description=__doc__.splitlines()[0])
    parser.add_argument("source", metavar="IN")
    parser.add_argument("output", metavar="OUT")
    parser.add_argument("--compression", default="zstd", choices=COMPRESSIONS)
    args = parser.parse_args(argv)
    try:
        result = recover(args.source, args.output, args.compression)
    except (RecoverError, OSError) as exc:
        print(f"antnav recover: {exc}", file=sys.stderr)
        return 2
    print("\n".join(result.lines()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
