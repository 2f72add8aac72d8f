"""`antnav export foxglove IN.mcap OUT.mcap [--keep-raw]`: a recording as Foxglove reads it.

Every antnav message of the recording goes through the live bridge's mapping table
(antnav.foxglove.mapping): the well-known Foxglove channels (protobuf, with the FileDescriptorSet of
each schema stored in the file) and each type's JSON form (with its JSON Schema), written with the
`mcap` package. Each output message keeps the log time and the publish time of the message it came
from, and a sequence number of its own channel. With --keep-raw the original msgpack channels (topic
``antnav/<robot>/<topic>``, their JSON Schemas) are copied alongside, byte for byte. The metadata
records of the input are copied, and one ``antnav.export`` record says where the file came from.

The input is read front to back the way `antnav recover` reads it (mcapfile.scan_records), so an
unfinished or damaged recording exports exactly what recover would keep, and the command says so
in one line. A file holds one robot's Foxglove topics (``/scan``, ``/grid``, ...): the first robot
seen, or the one named with --robot; other robots' messages are counted and left out (kept raw
with --keep-raw).
"""
from __future__ import annotations

import argparse
import os
import sys
from dataclasses import dataclass, field
from typing import Sequence

from mcap.writer import Writer

from antnav.messages import MessageError, decode_any
from antnav.messages.keys import KeyError_, is_data_topic, split_key
from antnav.services.runtime.mcapfile import Attachment, Channel, Message, Metadata, ScanReport, Schema
from antnav.tools.recover import COMPRESSIONS, RecoverError, start_rewrite

from .mapping import TOPICS, SchemaSpec, routes_for

LIBRARY = "antnav export foxglove"


class ExportError(ValueError):
    """The export cannot start: same input and output, a robot name that is not in the file, a bad option."""


@dataclass
class ExportResult:
    source: str
    output: str
    report: ScanReport
    robot: str | None = None
    messages_in: int = 0  # messages of the exported robot read from the input
    messages_out: int = 0  # Foxglove messages written
    raw: int = 0  # original messages copied (--keep-raw)
    per_topic: dict[str, int] = field(default_factory=dict)  # Foxglove topic -> messages
    undecodable: int = 0  # payloads that are not a readable antnav message of their topic's type
    other_robots: dict[str, int] = field(default_factory=dict)
    orphans: int = 0  # messages whose channel record was not in the kept part

    def incomplete_line(self) -> str | None:
        """The one line that says a recording was cut short, or None when it was complete."""
        r = self.report
        if r.complete:
            return None
        return (f"{self.source} is incomplete ({r.stop_reason}): exported the {r.messages} messages that "
                f"`antnav recover` keeps, {r.lost_bytes} bytes after byte {r.good_bytes} lost")

    def lines(self) -> list[str]:
        out = [f"exported {self.output} from {self.source} (robot {self.robot or '-'}): {self.messages_in} antnav "
               f"messages -> {self.messages_out} Foxglove messages on {len(self.per_topic)} channels"
               + (f", {self.raw} raw messages kept" if self.raw else "")]
        for topic, count in sorted(self.per_topic.items()):
            out.append(f"  {topic}: {count}")
        if self.undecodable:
            out.append(f"left out: {self.undecodable} payloads that are not readable antnav messages")
        for robot, count in sorted(self.other_robots.items()):
            out.append(f"left out: {count} messages of robot {robot} (choose it with --robot)")
        if self.orphans:
            out.append(f"left out: {self.orphans} messages whose channel record was lost")
        return out


class _Out:
    """The output file's schemas and channels, registered on first use."""

    def __init__(self, writer: Writer):
        self.writer = writer
        self.schemas: dict[tuple[str, str, bytes], int] = {}
        self.channels: dict[tuple[str, int], int] = {}
        self.sequence: dict[int, int] = {}

    def schema(self, name: str, encoding: str, data: bytes) -> int:
        key = (name, encoding, bytes(data))
        sid = self.schemas.get(key)
        if sid is None:
            sid = self.schemas[key] = self.writer.register_schema(name, encoding, bytes(data))
        return sid

    def channel(self, topic: str, message_encoding: str, schema_id: int, metadata: dict | None = None) -> int:
        key = (topic, schema_id)
        cid = self.channels.get(key)
        if cid is None:
            cid = self.channels[key] = self.writer.register_channel(topic, message_encoding, schema_id,
                                                                    dict(metadata or {}))
        return cid

    def write(self, cid: int, log_time: int, publish_time: int, data: bytes) -> None:
        seq = self.sequence[cid] = self.sequence.get(cid, 0) + 1
        self.writer.add_message(cid, log_time, data, publish_time, seq)


def export_foxglove(source: str, output: str, keep_raw: bool = False, robot: str | None = None,
                    compression: str = "zstd") -> ExportResult:
    """Write every antnav message of `source` (as recover keeps it) to `output` through the mapping table."""
    try:
        kind, report, records = start_rewrite(source, output, compression)
    except RecoverError as exc:
        raise ExportError(str(exc)) from None
    result = ExportResult(source=source, output=output, report=report, robot=robot)
    schemas_in: dict[int, Schema] = {}
    channels_in: dict[int, Channel] = {}
    with open(output, "wb") as fh:
        writer = Writer(fh, compression=kind)
        writer.start(profile="", library=LIBRARY)
        out = _Out(writer)
        writer.add_metadata("antnav.export", {"source": os.path.basename(source), "keep_raw": str(keep_raw).lower(),
                                              "library": LIBRARY})

        for rec in records:
            if isinstance(rec, Schema):
                schemas_in[rec.id] = rec
            elif isinstance(rec, Channel):
                channels_in[rec.id] = rec
            elif isinstance(rec, Message):
                channel = channels_in.get(rec.channel_id)
                if channel is None:
                    result.orphans += 1
                    continue
                if keep_raw:
                    _copy_raw(out, channel, schemas_in.get(channel.schema_id), rec)
                    result.raw += 1
                _export_one(out, result, channel.topic, rec)
            elif isinstance(rec, Metadata):
                writer.add_metadata(rec.name, dict(rec.metadata))
            elif isinstance(rec, Attachment):
                writer.add_attachment(rec.create_time, rec.log_time, rec.name, rec.media_type, rec.data)
        writer.finish()
    if robot is not None and result.messages_in == 0 and result.other_robots:
        os.remove(output)
        raise ExportError(f"--robot {robot}: no messages of that robot; the file has {', '.join(sorted(result.other_robots))}")
    return result


def _copy_raw(out: _Out, channel: Channel, schema: Schema | None, rec: Message) -> None:
    sid = out.schema(schema.name, schema.encoding, schema.data) if schema is not None else 0
    cid = out.channel(channel.topic, channel.message_encoding, sid, channel.metadata)
    out.write(cid, rec.log_time, rec.publish_time, rec.data)


def _export_one(out: _Out, result: ExportResult, key: str, rec: Message) -> None:
    try:
        robot, topic = split_key(key)
    except KeyError_:
        return  # not an antnav key: nothing the mapping knows
    if not is_data_topic(topic):
        return
    if result.robot is None:
        result.robot = robot
    if robot != result.robot:
        result.other_robots[robot] = result.other_robots.get(robot, 0) + 1
        return
    result.messages_in += 1
    try:
        msg = decode_any(rec.data)
    except MessageError:
        result.undecodable += 1
        return
    expected = TOPICS.get(topic)
    if expected is not None and msg.TYPE != expected.TYPE:  # as the recorder files it: antnav.Unknown
        result.undecodable += 1
        return
    for route in routes_for(msg.TYPE):
        fg_topic = route.topic_for(topic)
        spec: SchemaSpec = route.schema
        cid = out.channel(fg_topic, route.encoding, out.schema(spec.name, spec.encoding, spec.data))
        out.write(cid, rec.log_time, rec.publish_time, route.convert(msg))
        result.messages_out += 1
        result.per_topic[fg_topic] = result.per_topic.get(fg_topic, 0) + 1


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print("usage: antnav export foxglove IN.mcap OUT.mcap [--keep-raw] [--robot R] [--compression C]\n\n"
              + __doc__.split("\n\n")[0], file=sys.stdout if argv else sys.stderr)
        return 0 if argv else 2
    if argv[0] != "foxglove":
        print(f"antnav export: unknown format {argv[0]!r}; known: foxglove", file=sys.stderr)
        return 2
    parser = argparse.ArgumentParser(prog="antnav export foxglove", description=__doc__.split("\n\n")[0])
    parser.add_argument("source", metavar="IN")
    parser.add_argument("output", metavar="OUT")
    parser.add_argument("--keep-raw", action="store_true", help="also copy the original msgpack channels")
    parser.add_argument("--robot", default=None, help="the robot to export (default: the first one in the file)")
    parser.add_argument("--compression", default="zstd", choices=COMPRESSIONS)
    args = parser.parse_args(argv[1:])
    try:
        result = export_foxglove(args.source, args.output, args.keep_raw, args.robot, args.compression)
    except (ExportError, OSError) as exc:
        print(f"antnav export foxglove: {exc}", file=sys.stderr)
        return 2
    incomplete = result.incomplete_line()
    if incomplete:
        print(f"antnav export foxglove: {incomplete}", file=sys.stderr)
    print("\n".join(result.lines()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
