"""`antnav recover IN OUT`: an indexed copy of everything readable in an unfinished or damaged MCAP file.

The input is read front to back (antnav.services.runtime.mcapfile.scan_records): every intact
record and chunk is kept; a damaged record is stepped over to the next valid one, and a damaged
chunk is salvaged record by record, so one bad byte costs only the messages it touches. A message
taken out of a damaged chunk whose payload no longer decodes as its channel's antnav type is
dropped (counted): a corrupted payload is not a message. The output is a valid MCAP file with a
summary (schemas, channels, messages with their log and publish times and sequence numbers,
metadata and attachments), and the report says what was kept and what was skipped.

Exit code: 0 when nothing but an unfinished end was lost (a killed writer's file), 1 when
damage was skipped (the output is still written), 2 when the input cannot be read at all.
"""
from __future__ import annotations

import argparse
import itertools
import os
import sys
from dataclasses import dataclass, field
from typing import Iterator, Sequence

from antnav.services.runtime.mcapfile import (Attachment, Channel, Header, McapFileError, Message, Metadata, Schema,
                                              ScanReport, decode_recorded, scan_records)
from antnav.services.runtime.mcapwriter import UNKNOWN_SCHEMA, CompressionType, Writer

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
    bad_payloads: int = 0  # messages of damaged chunks whose payload no longer decodes (dropped)

    @property
    def damaged(self) -> bool:
        return self.report.damaged or self.orphans > 0

    def lines(self) -> list[str]:
        r = self.report
        out = [f"recovered {self.output} from {self.source}",
               f"kept:  {self.messages} messages in {r.chunks} chunks, {self.metadata} metadata, "
               f"{self.attachments} attachments; {r.size - r.lost_bytes} of {r.size} bytes read"]
        if self.messages:
            out.append(f"       log time span {(self.last_log_ns - self.first_log_ns) / 1e9:.3f} s")
        for topic, count in sorted(self.per_topic.items()):
            out.append(f"       {topic}: {count}")
        if r.damaged_chunks:
            out.append(f"salvaged: {r.salvaged} messages out of {r.damaged_chunks} damaged chunk(s)")
        for skip in r.skipped:
            out.append(f"skipped: {skip.length} bytes at byte {skip.offset}: {skip.reason}")
        if r.skipped_regions > len(r.skipped):
            out.append(f"skipped: {r.skipped_regions - len(r.skipped)} more damaged region(s)")
        if r.damaged_records:
            out.append(f"kept:  {r.damaged_records} record(s) whose damaged text was replaced")
        if r.complete:
            out.append("lost:  nothing at the end (the input was finished)")
        elif r.tail_bytes:
            out.append(f"lost:  {r.tail_bytes} bytes after byte {r.good_bytes}: {r.stop_reason}")
        else:
            out.append(f"lost:  nothing at the end ({r.stop_reason})")
        if self.orphans:
            out.append(f"lost:  {self.orphans} messages whose channel record was missing")
        if self.bad_payloads:
            out.append(f"lost:  {self.bad_payloads} messages of damaged chunks whose payload no longer decodes")
        return out

    def problem_line(self) -> str:
        bits = [self.report.damage_text()] if self.report.damaged else []
        if self.orphans:
            bits.append(f"{self.orphans} messages without a channel record")
        return "; ".join(bits)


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
    """Copy every readable record of `source` into a new, indexed `output`."""
    kind, report, records = start_rewrite(source, output, compression)
    first = next(records, None)
    result = RecoverResult(source=source, output=output, report=report)
    schema_ids: dict[int, int] = {}
    schema_names: dict[int, str] = {}
    channel_ids: dict[int, int] = {}
    channel_schema: dict[int, str] = {}  # source channel id -> its schema name
    topics: dict[int, str] = {}  # new channel id -> topic
    try:
        fh = open(output, "wb")
    except OSError as exc:
        raise RecoverError(f"cannot write {output!r}: {exc.strerror}") from None
    with fh:
        writer = Writer(fh, compression=kind, chunk_size=16 * 1024)
        profile, library = "", "antnav-recover"
        if isinstance(first, Header):
            profile = first.profile
            first = None
        writer.start(profile=profile, library=library)

        def take(rec):
            if isinstance(rec, Schema):
                if rec.id not in schema_ids:
                    schema_ids[rec.id] = writer.register_schema(rec.name, rec.encoding, rec.data)
                    schema_names[rec.id] = rec.name
            elif isinstance(rec, Channel):
                if rec.id not in channel_ids:
                    sid = schema_ids.get(rec.schema_id, 0) if rec.schema_id else 0
                    channel_ids[rec.id] = writer.register_channel(rec.topic, rec.message_encoding, sid,
                                                                  dict(rec.metadata))
                    topics[channel_ids[rec.id]] = rec.topic
                    channel_schema[rec.id] = schema_names.get(rec.schema_id, "")
            elif isinstance(rec, Message):
                cid = channel_ids.get(rec.channel_id)
                if cid is None:
                    result.orphans += 1
                    return
                topic = topics[cid]
                if report.salvaging and _payload_damaged(topic, channel_schema[rec.channel_id], rec.data):
                    result.bad_payloads += 1
                    return
                writer.add_message(cid, rec.log_time, rec.data, rec.publish_time, rec.sequence)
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


def _payload_damaged(topic: str, schema: str, data: bytes) -> bool:
    """True when a payload of an antnav channel no longer decodes as the channel's type."""
    if not schema.startswith("antnav.") or schema == UNKNOWN_SCHEMA:
        return False  # recorded raw on purpose (or not antnav's): nothing to check it against
    return decode_recorded(topic, data) is None


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="antnav recover", description=__doc__.splitlines()[0])
    parser.add_argument("source", metavar="IN")
    parser.add_argument("output", metavar="OUT")
    parser.add_argument("--compression", default="zstd", choices=COMPRESSIONS)
    args = parser.parse_args(argv)
    try:
        result = recover(args.source, args.output, args.compression)
    except (RecoverError, McapFileError) as exc:
        print(f"antnav recover: {exc}", file=sys.stderr)
        return 2
    print("\n".join(result.lines()))
    if result.damaged:
        print(f"antnav recover: {args.source} was damaged: {result.problem_line()}; the rest is in {args.output}",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
